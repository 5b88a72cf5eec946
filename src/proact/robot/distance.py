"""Robot-to-obstacle capsule distances and their gradients with respect to the joints.

For a pair (robot capsule i, obstacle capsule j) with witness point p on the robot and unit
normal n pointing from the obstacle toward the robot, the derivative of the surface distance
is ``dd/dq = n^T J_p(q)``, where J_p is the linear Jacobian of p moving with link i (the
terms from the witness point sliding along the axes vanish at the optimum). This is the
piece that both the CFS planner and the SSA safety filter linearise.

Note: the gradient is that of a non-smooth function where two pairs tie for the minimum or a
witness point sits at a segment end; it is exact everywhere else.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.geometry import Capsules, capsule_distance_arrays
from proact.robot.model import Robot

__all__ = ["PairDistances", "min_distance_and_gradient", "pair_distances"]

FloatArray = NDArray[np.float64]


class PairDistances(NamedTuple):
    """All robot x obstacle distances at one configuration, with joint gradients."""

    dist: FloatArray  # (n, m) surface distance [m]
    grad: FloatArray  # (n, m, dof) d dist / d q
    pa: FloatArray  # (n, m, 3) witness point on the robot capsule
    pb: FloatArray  # (n, m, 3) witness point on the obstacle capsule
    normal: FloatArray  # (n, m, 3) unit normal, obstacle -> robot
    J_points: FloatArray  # (n, m, 3, dof) linear Jacobian of each robot witness point


# (w x p)_a = sum_b skew(w)[a, b] p_b. With Q[b, a] = skew(w)[a, b]: Q[b, a] = sign * w[comp].
_CROSS_COMP = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_CROSS_SIGN = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])[:, :, None]


def _joint_cross_matrix(Jw: FloatArray) -> FloatArray:
    """(3, 3 * dof) matrix Q with ``(p @ Q).reshape(3, dof)[:, k] == Jw[:, k] x p``."""
    return (_CROSS_SIGN * Jw[_CROSS_COMP]).reshape(3, 3 * Jw.shape[1])


def pair_distances(robot: Robot, q: ArrayLike, obstacles: Capsules) -> PairDistances:
    """Distances and gradients between every robot capsule and every obstacle capsule.

    One kinematics pass (`Robot.capsule_kinematics`) and one batched distance query; the
    witness-point Jacobians come from the joints' world Jacobian: the velocity of a world point
    p moving with link i is ``sum_k support[i, k] (v_k + w_k x p) qdot_k``.
    """
    kin = robot.capsule_kinematics(q)
    dist, pa, pb, normal, _, _, _ = capsule_distance_arrays(
        kin.a, kin.b, kin.radius, obstacles.a, obstacles.b, obstacles.radius
    )
    n, m = dist.shape
    dof = robot.dof
    Q = _joint_cross_matrix(kin.J[3:])
    J_points = (pa.reshape(n * m, 3) @ Q).reshape(n, m, 3, dof)
    J_points += kin.J[:3]
    J_points *= kin.support[:, None, None, :]
    grad = np.matmul(normal[:, :, None, :], J_points).reshape(n, m, dof)
    return PairDistances(dist, grad, pa, pb, normal, J_points)


def min_distance_and_gradient(
    robot: Robot, q: ArrayLike, obstacles: Capsules
) -> tuple[float, FloatArray, tuple[int, int]]:
    """The minimum distance over all pairs, its joint gradient (dof,), and the pair (i, j).

    With no robot or obstacle capsules the distance is +inf, the gradient zero and the pair
    (-1, -1). Only the minimising pair's gradient is formed.
    """
    if len(obstacles) == 0 or robot.n_capsules == 0:
        return float("inf"), np.zeros(robot.dof), (-1, -1)
    kin = robot.capsule_kinematics(q)
    dist, pa, _, normal, _, _, _ = capsule_distance_arrays(
        kin.a, kin.b, kin.radius, obstacles.a, obstacles.b, obstacles.radius
    )
    i, j = divmod(int(dist.argmin()), dist.shape[1])
    n0, n1, n2 = normal[i, j].tolist()
    p0, p1, p2 = pa[i, j].tolist()
    # d dist / dq_k = n . (v_k + w_k x p) = n . v_k + w_k . (p x n)
    row = np.array([n0, n1, n2, p1 * n2 - p2 * n1, p2 * n0 - p0 * n2, p0 * n1 - p1 * n0])
    grad = row @ kin.J
    grad *= kin.support[i]
    return float(dist[i, j]), grad, (i, j)
