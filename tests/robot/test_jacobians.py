"""Jacobians and distance gradients against central finite differences (Gen3)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from proact.geometry import Capsules, capsule_distance
from proact.human.body import BodyModel
from proact.robot import Robot, gen3, min_distance_and_gradient, pair_distances

H = 1e-6  # finite-difference step [rad]


def _fd_pose_jacobian(robot: Robot, q: np.ndarray, link: str, p_world: np.ndarray) -> np.ndarray:
    """(6, dof): linear velocity of the world point p attached to `link`, and angular velocity."""
    T0 = robot.fk(q)[link]
    p_local = np.linalg.solve(T0, np.append(p_world, 1.0))
    J = np.zeros((6, robot.dof))
    for k in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[k] = H
        Tp, Tm = robot.fk(q + dq)[link], robot.fk(q - dq)[link]
        J[:3, k] = ((Tp @ p_local)[:3] - (Tm @ p_local)[:3]) / (2 * H)
        J[3:, k] = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * H)
    return J


@pytest.fixture(scope="module")
def robot() -> Robot:
    return gen3()


def _worker() -> Capsules:
    """A worker across the table, arms reaching toward the robot."""
    kp = np.array(
        [
            [0.75, 0.0, 0.65],
            [0.75, 0.0, 0.45],
            [0.75, -0.2, 0.42],
            [0.55, -0.25, 0.3],
            [0.35, -0.15, 0.25],
            [0.75, 0.2, 0.42],
            [0.55, 0.3, 0.35],
            [0.4, 0.25, 0.45],
            [0.8, 0.0, -0.05],
        ]
    )
    return BodyModel().capsules(kp)


def test_link_jacobians_match_finite_differences(robot: Robot) -> None:
    """jacobian(q, link) for every link, at the origin and at an offset point, to 1e-7."""
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = robot.random_q(rng)
        fk = robot.fk(q)
        for link in robot.link_names:
            origin = fk[link][:3, 3]
            np.testing.assert_allclose(
                robot.jacobian(q, link), _fd_pose_jacobian(robot, q, link, origin), atol=1e-7
            )
            point = origin + rng.normal(scale=0.2, size=3)
            np.testing.assert_allclose(
                robot.jacobian(q, link, point),
                _fd_pose_jacobian(robot, q, link, point),
                atol=1e-7,
            )


def test_capsules_and_jacobians_match_link_jacobians(robot: Robot) -> None:
    """capsules_and_jacobians: capsules equal capsules(q); J[k] is its link's Jacobian."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = robot.random_q(rng)
        caps, J, origins = robot.capsules_and_jacobians(q)
        ref = robot.capsules(q)
        np.testing.assert_allclose(caps.a, ref.a, atol=1e-14)
        np.testing.assert_allclose(caps.b, ref.b, atol=1e-14)
        fk = robot.fk(q)
        for k, link in enumerate(robot.capsule_links):
            np.testing.assert_allclose(J[k], robot.jacobian(q, link), atol=1e-12)
            np.testing.assert_allclose(origins[k], fk[link][:3, 3], atol=1e-14)


def test_capsule_point_jacobians_match_finite_differences(robot: Robot) -> None:
    """capsule_point_jacobian and the fast-path point_jacobian_world, for a point on each
    capsule, against moving that point with its link."""
    rng = np.random.default_rng(2)
    q = robot.random_q(rng)
    kin = robot.capsule_kinematics(q)
    for k, link in enumerate(robot.capsule_links):
        p = kin.a[k] + 0.4 * (kin.b[k] - kin.a[k]) + np.array([0.0, 0.03, 0.0])
        J_fd = _fd_pose_jacobian(robot, q, link, p)[:3]
        np.testing.assert_allclose(robot.capsule_point_jacobian(q, k, p), J_fd, atol=1e-7)
        np.testing.assert_allclose(Robot.point_jacobian_world(kin, k, p), J_fd, atol=1e-7)


def _clamp_state(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.0, 0, np.where(x >= 1.0, 2, 1))


def test_pair_distance_gradients_match_finite_differences(robot: Robot) -> None:
    """d dist / dq for every robot x worker pair, to 1e-6, where the distance is smooth: the
    axes apart and no closest-point parameter switching between clamped and free within the
    step. (At those switches and where pairs tie, the gradient is one-sided.)"""
    worker = _worker()
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(6):
        q = robot.random_q(rng)
        pd = pair_distances(robot, q, worker)
        fd = np.zeros_like(pd.grad)
        smooth = np.ones(pd.dist.shape, dtype=bool)
        base = capsule_distance(robot.capsules(q), worker)
        for k in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[k] = 1e-6
            rp = capsule_distance(robot.capsules(q + dq), worker)
            rm = capsule_distance(robot.capsules(q - dq), worker)
            fd[..., k] = (rp.dist - rm.dist) / 2e-6
            for r in (rp, rm):
                smooth &= _clamp_state(r.sa) == _clamp_state(base.sa)
                smooth &= _clamp_state(r.sb) == _clamp_state(base.sb)
        smooth &= base.dist + robot.capsules(q).radius[:, None] + worker.radius[None] > 1e-3
        np.testing.assert_allclose(pd.grad[smooth], fd[smooth], atol=1e-6)
        checked += int(smooth.sum())
    assert checked > 200


def test_pair_distances_fields_are_consistent(robot: Robot) -> None:
    """dist/pa/pb/normal equal capsule_distance on the world capsules; J_points is the
    Jacobian of pa moving with its link; grad = normal . J_points."""
    worker = _worker()
    q = robot.random_q(np.random.default_rng(4))
    pd = pair_distances(robot, q, worker)
    ref = capsule_distance(robot.capsules(q), worker)
    np.testing.assert_allclose(pd.dist, ref.dist, atol=1e-14)
    np.testing.assert_allclose(pd.pa, ref.pa, atol=1e-14)
    np.testing.assert_allclose(pd.pb, ref.pb, atol=1e-14)
    np.testing.assert_allclose(pd.normal, ref.normal, atol=1e-14)
    assert pd.grad.shape == (robot.n_capsules, len(worker), robot.dof)
    assert pd.J_points.shape == (robot.n_capsules, len(worker), 3, robot.dof)
    for i, link in enumerate(robot.capsule_links):
        for j in range(len(worker)):
            np.testing.assert_allclose(
                pd.J_points[i, j], robot.jacobian(q, link, pd.pa[i, j])[:3], atol=1e-12
            )
    np.testing.assert_allclose(
        pd.grad, np.einsum("nmi,nmid->nmd", pd.normal, pd.J_points), atol=1e-14
    )


def test_min_distance_and_gradient_is_the_minimum_pair(robot: Robot) -> None:
    """min_distance_and_gradient returns the smallest pair distance, that pair, its gradient,
    and a gradient matching finite differences of the minimum distance."""
    worker = _worker()
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = robot.random_q(rng)
        d, g, (i, j) = min_distance_and_gradient(robot, q, worker)
        pd = pair_distances(robot, q, worker)
        assert d == pd.dist.min() == pd.dist[i, j]
        np.testing.assert_allclose(g, pd.grad[i, j], atol=1e-14)
        fd = np.zeros(robot.dof)
        for k in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[k] = 1e-7
            fd[k] = (
                min_distance_and_gradient(robot, q + dq, worker)[0]
                - min_distance_and_gradient(robot, q - dq, worker)[0]
            ) / 2e-7
        sorted_d = np.sort(pd.dist.ravel())
        if sorted_d[1] - sorted_d[0] > 1e-4:  # no tie for the minimum
            np.testing.assert_allclose(g, fd, atol=1e-5)


def test_min_distance_with_nothing_to_avoid_is_infinite(robot: Robot) -> None:
    """No obstacle capsules: distance +inf, zero gradient, pair (-1, -1)."""
    d, g, ij = min_distance_and_gradient(robot, np.zeros(7), Capsules.empty())
    assert d == np.inf and ij == (-1, -1) and not g.any() and g.shape == (7,)


def test_no_capsules_on_either_side_gives_empty_arrays(robot: Robot) -> None:
    """A robot without capsules, or no obstacles: empty (n, m) results, no error."""
    bare = robot.with_capsules([], replace=True)
    q = np.zeros(7)
    worker = _worker()
    pd = pair_distances(bare, q, worker)
    assert pd.dist.shape == (0, len(worker)) and pd.J_points.shape == (0, len(worker), 3, 7)
    assert len(bare.capsules(q)) == 0
    pd = pair_distances(robot, q, Capsules.empty())
    assert pd.dist.shape == (8, 0) and pd.grad.shape == (8, 0, 7)
    d, _, ij = min_distance_and_gradient(bare, q, worker)
    assert d == np.inf and ij == (-1, -1)
