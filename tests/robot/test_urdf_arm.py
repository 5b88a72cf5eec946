"""Any URDF works: a 3-DOF arm (revolute, prismatic, revolute) written here, with closed-form
kinematics; and the errors for bad URDFs, unknown links, bad capsules and bad q."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.errors import RobotModelError
from proact.geometry import capsule_distance
from proact.robot import CapsuleSpec, Robot, pair_distances, solve_ik

ARM = """<?xml version="1.0"?>
<robot name="planar_rpr">
  <link name="base"/><link name="upper"/><link name="slider"/><link name="fore"/><link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="extend" type="prismatic">
    <parent link="upper"/><child link="slider"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.3" effort="10" velocity="0.25"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="slider"/><child link="fore"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="3"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="fore"/><child link="tool"/><origin xyz="0.25 0 0"/>
  </joint>
</robot>
"""

CAPSULES = (
    CapsuleSpec("upper", (0.0, 0.0, 0.0), (0.5, 0.0, 0.0), 0.05),
    CapsuleSpec("fore", (0.0, 0.0, 0.0), (0.25, 0.0, 0.0), 0.04, name="forearm"),
)


def _closed_form_tool(q: np.ndarray) -> np.ndarray:
    """T_base_tool of the arm above: planar, z = 0.1 m."""
    th1, d, th3 = q
    c1, s1 = np.cos(th1), np.sin(th1)
    c13, s13 = np.cos(th1 + th3), np.sin(th1 + th3)
    T = np.eye(4)
    T[:2, :2] = [[c13, -s13], [s13, c13]]
    T[:3, 3] = [(0.7 + d) * c1 + 0.25 * c13, (0.7 + d) * s1 + 0.25 * s13, 0.1]
    return T


@pytest.fixture
def arm(tmp_path: Path) -> Robot:
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    return Robot.from_urdf(path, CAPSULES)


def test_limits_names_and_dof_come_from_the_urdf(arm: Robot) -> None:
    assert arm.dof == 3 and arm.joint_names == ("shoulder", "extend", "elbow")
    assert arm.link_names == ("base", "upper", "slider", "fore", "tool")
    np.testing.assert_array_equal(arm.q_min, [-3, 0, -2])
    np.testing.assert_array_equal(arm.q_max, [3, 0.3, 2])
    np.testing.assert_array_equal(arm.v_max, [2, 0.25, 3])
    assert arm.bounded.all() and not arm.continuous.any() and np.isinf(arm.a_max).all()
    assert arm.capsule_names == ("upper", "forearm")


def test_fk_matches_the_closed_form(arm: Robot) -> None:
    """Tool pose and link origins from fk equal the planar closed form."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = arm.random_q(rng)
        fk = arm.fk(q)
        np.testing.assert_allclose(fk["tool"], _closed_form_tool(q), atol=1e-12)
        np.testing.assert_allclose(
            fk["slider"][:3, 3], [(0.5 + q[1]) * np.cos(q[0]), (0.5 + q[1]) * np.sin(q[0]), 0.1]
        )


def test_jacobian_matches_the_closed_form(arm: Robot) -> None:
    """Tool Jacobian: d/dq of the closed-form position; angular part e_z for both revolutes."""
    q = np.array([0.4, 0.1, -0.7])
    th1, d, th3 = q
    J = arm.jacobian(q, "tool")
    l1 = 0.7 + d
    expected_v = np.array(
        [
            [-l1 * np.sin(th1) - 0.25 * np.sin(th1 + th3), np.cos(th1), -0.25 * np.sin(th1 + th3)],
            [l1 * np.cos(th1) + 0.25 * np.cos(th1 + th3), np.sin(th1), 0.25 * np.cos(th1 + th3)],
            [0.0, 0.0, 0.0],
        ]
    )
    np.testing.assert_allclose(J[:3], expected_v, atol=1e-12)
    np.testing.assert_allclose(J[3:], [[0, 0, 0], [0, 0, 0], [1, 0, 1]], atol=1e-12)


def test_capsules_follow_their_links(arm: Robot) -> None:
    """The forearm capsule runs from the elbow along the forearm for 0.25 m."""
    q = np.array([0.3, 0.2, 0.5])
    caps = arm.capsules(q)
    elbow = np.array([0.9 * np.cos(0.3), 0.9 * np.sin(0.3), 0.1])
    np.testing.assert_allclose(caps.a[1], elbow, atol=1e-12)
    np.testing.assert_allclose(caps.b[1], _closed_form_tool(q)[:3, 3], atol=1e-12)


def test_distance_gradient_includes_the_prismatic_joint(arm: Robot) -> None:
    """pair_distances gradients, prismatic joint included, against finite differences."""
    from proact.geometry import Capsules

    obstacle = Capsules(np.array([[0.6, 0.9, 0.0]]), np.array([[0.6, 0.9, 0.4]]), np.array([0.1]))
    q = np.array([0.9, 0.15, 0.6])
    pd = pair_distances(arm, q, obstacle)
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = 1e-6
        fd = (
            capsule_distance(arm.capsules(q + dq), obstacle).dist
            - capsule_distance(arm.capsules(q - dq), obstacle).dist
        ) / 2e-6
        np.testing.assert_allclose(pd.grad[..., k], fd, atol=1e-7)
    # Only the shoulder moves the upper capsule; the slider moves the forearm capsule.
    assert pd.grad[0, 0, 1] == 0.0 and pd.grad[0, 0, 2] == 0.0
    assert abs(pd.grad[1, 0, 1]) > 0.1


def test_ik_on_the_second_arm(arm: Robot) -> None:
    """position_only IK reaches a point in the plane; a point off the plane is unreachable."""
    T = np.eye(4)
    T[:3, 3] = _closed_form_tool(np.array([1.0, 0.2, 0.8]))[:3, 3]
    res = solve_ik(arm, T, link="tool", position_only=True, rng=np.random.default_rng(0))
    assert res.success
    np.testing.assert_allclose(arm.fk(res.q)["tool"][:3, 3], T[:3, 3], atol=1e-5)
    T[2, 3] = 0.5
    res = solve_ik(arm, T, link="tool", position_only=True, rng=np.random.default_rng(0))
    assert not res.success and res.position_error == pytest.approx(0.4, abs=1e-6)


# ---------------------------------------------------------------------------- errors


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RobotModelError, match="URDF file not found"):
        Robot.from_urdf(tmp_path / "nope.urdf")


@pytest.mark.parametrize(
    "text",
    [
        "not xml at all",
        '<robot name="x"><link name="a"/',
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/></joint></robot>',  # revolute without limits
    ],
    ids=["text", "truncated", "no_limits"],
)
def test_bad_urdf_text(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(RobotModelError, match=r"bad\.urdf: not a valid URDF"):
        Robot.from_urdf(path)


def test_urdf_without_movable_joints_or_with_multi_dof_joints(tmp_path: Path) -> None:
    path = tmp_path / "fixed.urdf"
    path.write_text(
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="fixed">'
        '<parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.raises(RobotModelError, match="no movable joints"):
        Robot.from_urdf(path)
    path.write_text(
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="floating">'
        '<parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.raises(RobotModelError, match="only 1-DOF joints"):
        Robot.from_urdf(path)


def test_continuous_joint_without_velocity_limit_loads(tmp_path: Path) -> None:
    """A continuous joint may omit <limit>: its velocity limit is unknown (inf), not an error."""
    path = tmp_path / "c.urdf"
    path.write_text(
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="continuous">'
        '<parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>'
    )
    r = Robot.from_urdf(path)
    assert r.dof == 1 and r.continuous.all() and np.isinf(r.v_max).all()
    np.testing.assert_allclose(r.fk([4.0])["b"], r.fk([4.0 - 2 * np.pi])["b"], atol=1e-12)


def test_unknown_link(arm: Robot) -> None:
    with pytest.raises(RobotModelError, match=r"unknown link 'hand'.*links are"):
        arm.jacobian(np.zeros(3), "hand")
    with pytest.raises(RobotModelError, match="unknown link 'hand'"):
        arm.link_pose(np.zeros(3), "hand")


def test_bad_capsules(arm: Robot) -> None:
    with pytest.raises(RobotModelError, match="attached to unknown link 'wrist'"):
        arm.with_capsules([CapsuleSpec("wrist", (0, 0, 0), (1, 0, 0), 0.1)])
    with pytest.raises(RobotModelError, match="end point a must be 3 finite"):
        arm.with_capsules([CapsuleSpec("fore", (0, 0), (1, 0, 0), 0.1)])  # type: ignore[arg-type]
    with pytest.raises(RobotModelError, match="radius must be finite and >= 0"):
        arm.with_capsules([CapsuleSpec("fore", (0, 0, 0), (1, 0, 0), -0.1)])
    with pytest.raises(RobotModelError, match="no capsule 5"):
        arm.capsule_point_jacobian(np.zeros(3), 5, np.zeros(3))


@pytest.mark.parametrize(
    "q", [np.zeros(2), np.zeros(4), np.zeros((3, 1)), np.array([0.0, np.nan, 0.0])]
)
def test_bad_q(arm: Robot, q: np.ndarray) -> None:
    """q must be exactly (dof,) and finite: anything else is a RobotModelError, everywhere."""
    for call in (arm.fk, arm.capsules, arm.capsule_kinematics, arm.to_pinocchio):
        with pytest.raises(RobotModelError, match=r"q must"):
            call(q)


def test_bad_limits(tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    with pytest.raises(RobotModelError, match="v_max needs 3 values"):
        Robot.from_urdf(path, v_max=[1.0, 1.0])
    with pytest.raises(RobotModelError, match="a_max must be positive"):
        Robot.from_urdf(path, a_max=[1.0, 0.0, 1.0])


def test_link_named_like_a_joint_is_the_link(tmp_path: Path) -> None:
    """URDF joint and link names live apart: a joint called 'fore' next to a link 'fore' loads
    (pinocchio keeps both as frames, and an untyped lookup of 'fore' fails), and 'fore' means
    the link everywhere."""
    path = tmp_path / "names.urdf"
    path.write_text(
        '<robot name="x"><link name="base"/><link name="upper"/><link name="fore"/>'
        '<joint name="fore" type="revolute"><parent link="base"/><child link="upper"/>'
        '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        '<joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>'
        '<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>'
    )
    r = Robot.from_urdf(path, [CapsuleSpec("fore", (0, 0, 0), (0.2, 0, 0), 0.05)])
    q = np.array([np.pi / 2, 0.0])
    np.testing.assert_allclose(r.fk(q)["fore"][:3, 3], [0.0, 0.5, 0.1], atol=1e-12)
    np.testing.assert_allclose(r.capsules(q).a[0], [0.0, 0.5, 0.1], atol=1e-12)
    np.testing.assert_allclose(r.jacobian(q, "fore")[:3, 0], [-0.5, 0.0, 0.0], atol=1e-12)
