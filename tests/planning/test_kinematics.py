"""Batched trajectory distances vs the one-configuration reference and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from proact.container import robot_with_container as container_robot
from proact.errors import PlanningError
from proact.geometry import Capsules
from proact.planning.kinematics import TrajectoryKinematics
from proact.robot import pair_distances


@pytest.fixture(scope="module")
def robot():
    return container_robot()


def _obstacles(rng: np.random.Generator, n: int, m: int):
    a = rng.uniform([-0.6, -0.6, -0.1], [0.9, 0.6, 0.9], (n, m, 3))
    b = a + rng.normal(0.0, 0.2, (n, m, 3))
    r = rng.uniform(0.02, 0.15, (n, m))
    return a, b, r


def test_matches_pair_distances_per_step(robot):
    """Distances and joint gradients equal proact.robot.pair_distances at every step."""
    rng = np.random.default_rng(1)
    tk = TrajectoryKinematics(robot)
    n, m = 12, 7
    Q = np.stack([robot.random_q(rng) for _ in range(n)])
    a, b, r = _obstacles(rng, n, m)
    res = tk.distances(Q, a, b, r)
    for k in range(n):
        ref = pair_distances(robot, Q[k], Capsules(a[k], b[k], r[k]))
        np.testing.assert_allclose(res.dist[k], ref.dist, atol=1e-12)
        np.testing.assert_allclose(res.grad[k], ref.grad, atol=1e-10)


def test_segments_match_robot_capsules(robot):
    """The vectorised forward kinematics puts every capsule where Robot.capsules does."""
    rng = np.random.default_rng(2)
    tk = TrajectoryKinematics(robot)
    Q = np.stack([robot.random_q(rng) for _ in range(5)])
    a, b, _ = tk.capsule_segments(Q)
    for k in range(5):
        caps = robot.capsules(Q[k])
        np.testing.assert_allclose(a[k], caps.a, atol=1e-12)
        np.testing.assert_allclose(b[k], caps.b, atol=1e-12)


def test_gradient_matches_finite_differences(robot):
    """d dist / dq equals central differences where the closest points are unique."""
    rng = np.random.default_rng(3)
    tk = TrajectoryKinematics(robot)
    q = robot.random_q(rng)
    a, b, r = _obstacles(rng, 1, 5)
    res = tk.distances(q[None], a, b, r)
    eps = 1e-6
    fd = np.zeros_like(res.grad[0])
    for i in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[i] = eps
        up = tk.distances((q + dq)[None], a, b, r, gradients=False).dist[0]
        dn = tk.distances((q - dq)[None], a, b, r, gradients=False).dist[0]
        fd[..., i] = (up - dn) / (2 * eps)
    np.testing.assert_allclose(res.grad[0], fd, atol=1e-6)


def test_wrong_shape_is_an_error(robot):
    tk = TrajectoryKinematics(robot)
    with pytest.raises(PlanningError, match="shape"):
        tk.capsule_segments(np.zeros((3, 5)))
