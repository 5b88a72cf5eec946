"""Inverse kinematics: round trips, unreachable targets, position-only mode, determinism."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from proact.errors import RobotModelError
from proact.robot import Robot, gen3, solve_ik

EE = "end_effector_link"


@pytest.fixture(scope="module")
def robot() -> Robot:
    return gen3()


def _rot_err(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(A[:3, :3].T @ B[:3, :3])))


def test_round_trips_on_random_reachable_poses(robot: Robot) -> None:
    """For 60 poses fk(q_true) (q_true random within limits), IK with restarts succeeds on
    >= 95%; every success reproduces the pose (1e-5 m, 1e-4 rad), stays within the limits,
    and returns 7 angles with the continuous ones in (-pi, pi]."""
    rng = np.random.default_rng(0)
    successes = 0
    n = 60
    for i in range(n):
        T = robot.fk(robot.random_q(rng, margin=0.05))[EE]
        res = solve_ik(robot, T, rng=np.random.default_rng(i))
        if not res.success:
            continue
        successes += 1
        T_got = robot.fk(res.q)[EE]
        assert np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < 1e-5
        assert _rot_err(T_got, T) < 1e-4
        assert res.q.shape == (7,) and robot.within_limits(res.q)
        qc = res.q[robot.continuous]
        assert np.all(qc > -np.pi) and np.all(qc <= np.pi)
        assert res.reason == "converged"
        assert res.position_error < 1e-5 and res.rotation_error < 1e-4
    assert successes >= 0.95 * n


def test_out_of_reach_target_fails_with_a_reason(robot: Robot) -> None:
    """A target 3 m away: success=False, a reason naming the residual, a finite best q."""
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.5]
    res = solve_ik(robot, T, rng=np.random.default_rng(0), restarts=3, max_iterations=100)
    assert not res.success
    assert "did not converge" in res.reason and "out of reach" in res.reason
    assert res.position_error > 1.5
    assert res.q.shape == (7,) and np.isfinite(res.q).all() and robot.within_limits(res.q)
    assert res.iterations <= 4 * 100


def test_position_only_reaches_the_point_whatever_the_orientation(robot: Robot) -> None:
    """position_only=True: the end effector reaches the point; the rotation is free."""
    T = np.eye(4)
    T[:3, 3] = [0.45, -0.2, 0.3]
    res = solve_ik(robot, T, position_only=True, rng=np.random.default_rng(1))
    assert res.success
    np.testing.assert_allclose(robot.fk(res.q)[EE][:3, 3], T[:3, 3], atol=1e-5)
    # The same target as a full pose (identity rotation, pointing up) is a different problem.
    full = solve_ik(robot, T, rng=np.random.default_rng(1))
    if full.success:
        assert _rot_err(robot.fk(full.q)[EE], T) < 1e-4


def test_same_seed_same_solution(robot: Robot) -> None:
    """IK is deterministic given its rng seed."""
    T = robot.fk(robot.random_q(np.random.default_rng(9)))[EE]
    a = solve_ik(robot, T, q0=np.full(7, 2.0), rng=np.random.default_rng(4))
    b = solve_ik(robot, T, q0=np.full(7, 2.0), rng=np.random.default_rng(4))
    np.testing.assert_array_equal(a.q, b.q)
    assert a.iterations == b.iterations


def test_start_near_the_solution_converges_fast_without_restarts(robot: Robot) -> None:
    """From q0 close to the answer, no rng needed, few iterations."""
    q_true = robot.random_q(np.random.default_rng(5), margin=0.2)
    T = robot.fk(q_true)[EE]
    res = solve_ik(robot, T, q0=q_true + 0.05)
    assert res.success and res.iterations < 30


def test_other_links_can_be_targets(robot: Robot) -> None:
    """Any link can be the IK target, e.g. the forearm's position."""
    q_true = robot.random_q(np.random.default_rng(6), margin=0.2)
    T = robot.fk(q_true)["forearm_link"]
    res = solve_ik(robot, T, link="forearm_link", position_only=True, rng=np.random.default_rng(0))
    assert res.success
    np.testing.assert_allclose(robot.fk(res.q)["forearm_link"][:3, 3], T[:3, 3], atol=1e-5)


@pytest.mark.parametrize(
    "T",
    [np.eye(3), np.full((4, 4), np.nan), np.diag([1.0, 1.0, -1.0, 1.0]), 2 * np.eye(4)],
    ids=["shape", "nan", "reflection", "scaled"],
)
def test_bad_targets_raise(robot: Robot, T: np.ndarray) -> None:
    """A target that is not a finite rigid (4, 4) transform is a RobotModelError."""
    with pytest.raises(RobotModelError, match="T_target"):
        solve_ik(robot, T)


def test_unknown_link_and_bad_q0_raise(robot: Robot) -> None:
    with pytest.raises(RobotModelError, match="unknown link 'hand'"):
        solve_ik(robot, np.eye(4), link="hand")
    with pytest.raises(RobotModelError, match=r"shape \(7,\)"):
        solve_ik(robot, np.eye(4), q0=np.zeros(6))
