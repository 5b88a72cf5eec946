"""The Gen3 model: Kinova's limits, continuous joints as single angles, the capsule model."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from proact.geometry import point_segment_distance
from proact.robot import CapsuleSpec, Robot, gen3
from proact.robot.gen3 import GEN3_A_MAX, GEN3_V_MAX

CHAIN = (
    "base_link",
    "shoulder_link",
    "half_arm_1_link",
    "half_arm_2_link",
    "forearm_link",
    "spherical_wrist_1_link",
    "spherical_wrist_2_link",
    "bracelet_link",
    "end_effector_link",
)


@pytest.fixture(scope="module")
def robot() -> Robot:
    return gen3()


def test_dof_limits_and_joint_types(robot: Robot) -> None:
    """7 joints; 1, 3, 5, 7 continuous (infinite limits); 2, 4, 6 at Kinova's figures."""
    assert robot.dof == 7 and robot.link_names == CHAIN
    np.testing.assert_array_equal(robot.continuous, [1, 0, 1, 0, 1, 0, 1])
    np.testing.assert_array_equal(robot.bounded, ~robot.continuous)
    np.testing.assert_allclose(robot.q_max[robot.bounded], [2.24, 2.57, 2.09])
    np.testing.assert_allclose(robot.q_min[robot.bounded], [-2.24, -2.57, -2.09])
    assert np.isinf(robot.q_max[robot.continuous]).all()
    np.testing.assert_array_equal(robot.v_max, GEN3_V_MAX)
    np.testing.assert_array_equal(robot.a_max, GEN3_A_MAX)
    with pytest.raises(ValueError, match="read-only"):
        robot.q_min[0] = 0.0


def test_zero_configuration_points_straight_up(robot: Robot) -> None:
    """All zeros: end effector at about (0, -0.0249, 1.1874) m (Kinova's figure)."""
    p = robot.fk(np.zeros(7))["end_effector_link"][:3, 3]
    np.testing.assert_allclose(p, [0.0, -0.0249, 1.1874], atol=5e-4)


def test_continuous_joints_are_single_angles_that_wrap(robot: Robot) -> None:
    """q is always 7 angles; adding 2 pi to a continuous joint changes nothing; wrap and the
    pinocchio round trip give angles in (-pi, pi]."""
    rng = np.random.default_rng(0)
    q = robot.random_q(rng)
    assert robot.to_pinocchio(q).shape == (11,)
    for k in np.flatnonzero(robot.continuous):
        q2 = q.copy()
        q2[k] += 2 * np.pi * rng.integers(-3, 4)
        np.testing.assert_allclose(
            robot.fk(q2)["end_effector_link"], robot.fk(q)["end_effector_link"], atol=1e-12
        )
    big = q + np.where(robot.continuous, 7 * np.pi + 0.1, 0.0)
    w = robot.wrap(big)
    assert np.all(w[robot.continuous] > -np.pi) and np.all(w[robot.continuous] <= np.pi)
    np.testing.assert_allclose(robot.from_pinocchio(robot.to_pinocchio(big)), w, atol=1e-12)
    np.testing.assert_array_equal(w[robot.bounded], big[robot.bounded])
    assert robot.wrap(np.full(7, np.pi))[0] == np.pi


def test_random_q_is_seeded_and_within_limits(robot: Robot) -> None:
    a = robot.random_q(np.random.default_rng(5), margin=0.1)
    b = robot.random_q(np.random.default_rng(5), margin=0.1)
    np.testing.assert_array_equal(a, b)
    assert robot.within_limits(a)
    assert not robot.within_limits(np.where(robot.bounded, 3.0, 0.0))
    np.testing.assert_array_equal(robot.clip(np.full(7, 9.0))[robot.bounded], robot.q_max[1::2])


def test_capsules_cover_the_kinematic_chain(robot: Robot) -> None:
    """Every point of the polyline through the link origins (base to tool flange) lies inside
    some capsule, with at least 4 cm of material around it, in 50 random configurations."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = robot.random_q(rng)
        fk = robot.fk(q)
        caps = robot.capsules(q)
        origins = np.array([fk[link][:3, 3] for link in CHAIN])
        origins[0, 2] = 0.03  # the base capsule starts above the mounting plate
        s = np.linspace(0, 1, 25)[:, None]
        pts = np.concatenate([o1 + s * (o2 - o1) for o1, o2 in itertools.pairwise(origins)])
        depth = np.max(
            caps.radius[None, :]
            - point_segment_distance(pts[:, None, :], caps.a[None], caps.b[None]),
            axis=1,
        )
        assert depth.min() >= 0.04


def test_capsule_radii_are_the_documented_figures(robot: Robot) -> None:
    """Radii 60 mm (base, shoulder, half arms), 55 mm (forearm), 50 mm (wrists, bracelet)."""
    assert robot.capsule_links == CHAIN[:-1]
    np.testing.assert_array_equal(
        [s.radius for s in robot.capsule_specs], [0.06] * 4 + [0.055] + [0.05] * 3
    )


def test_gen3_returns_independent_robots(robot: Robot) -> None:
    """gen3() gives a fresh robot; with_capsules adds a payload without changing the original."""
    payload = CapsuleSpec("end_effector_link", (0, 0, 0.05), (0, 0, 0.25), 0.12, name="box")
    held = gen3().with_capsules([payload])
    assert held.n_capsules == robot.n_capsules + 1 and held.capsule_names[-1] == "box"
    assert gen3().n_capsules == 8
    q = np.zeros(7)
    ee = held.fk(q)["end_effector_link"]
    np.testing.assert_allclose(held.capsules(q).a[-1], ee[:3, :3] @ [0, 0, 0.05] + ee[:3, 3])
    only = held.with_capsules([payload], replace=True)
    assert only.capsule_names == ("box",)
