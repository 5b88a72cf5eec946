"""Gen3 forward kinematics against Kinova's URDF evaluated independently (tests/data)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from proact.robot import gen3

DATA = Path(__file__).parents[1] / "data" / "fk_reference.json"
REF_URDF = (
    Path(__file__).parents[2]
    / ".."
    / "shared"
    / "reference"
    / "kinova_gen3"
    / "GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf"
)


def _cases() -> list[dict]:  # type: ignore[type-arg]
    return json.loads(DATA.read_text())["cases"]  # type: ignore[no-any-return]


def test_reference_file_has_200_cases_with_every_link() -> None:
    """The copied reference: 200 configurations, the first all zeros, every link of the Gen3."""
    cases = _cases()
    robot = gen3()
    assert len(cases) == 200 and cases[0]["q"] == [0.0] * 7
    assert set(cases[0]["frames"]) == set(robot.link_names)


def test_fk_matches_reference_for_all_cases_and_frames() -> None:
    """Every link pose of all 200 cases: position to 1e-6 m, rotation matrix to 1e-6."""
    robot = gen3()
    worst_p = worst_R = 0.0
    for case in _cases():
        fk = robot.fk(np.asarray(case["q"]))
        for link, T_ref in case["frames"].items():
            T_ref = np.asarray(T_ref)
            worst_p = max(worst_p, float(np.abs(fk[link][:3, 3] - T_ref[:3, 3]).max()))
            worst_R = max(worst_R, float(np.abs(fk[link][:3, :3] - T_ref[:3, :3]).max()))
            np.testing.assert_array_equal(fk[link][3], [0, 0, 0, 1])
    assert worst_p < 1e-6 and worst_R < 1e-6, (worst_p, worst_R)


def test_link_pose_equals_fk_entry() -> None:
    """link_pose(q, link) is fk(q)[link]."""
    robot = gen3()
    q = np.asarray(_cases()[17]["q"])
    np.testing.assert_array_equal(robot.link_pose(q, "forearm_link"), robot.fk(q)["forearm_link"])


@pytest.mark.skipif(not REF_URDF.is_file(), reason="../shared/reference (Kinova's URDF) absent")
def test_kinovas_own_urdf_loads_and_agrees_with_ours() -> None:
    """Robot.from_urdf loads Kinova's published URDF (meshes ignored) and gives the same FK."""
    from proact.robot import Robot

    theirs = Robot.from_urdf(REF_URDF)
    ours = gen3()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = ours.random_q(rng)
        a, b = ours.fk(q), theirs.fk(q)
        for link in ours.link_names:
            np.testing.assert_allclose(a[link], b[link], atol=1e-9)
