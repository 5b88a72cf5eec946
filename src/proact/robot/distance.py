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

from proact.geometry import Capsules, capsule_distance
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


def pair_distances(robot: Robot, q: ArrayLike, obstacles: Capsules) -> PairDistances:
    """Distances and gradients between every robot capsule and every obstacle capsule."""
    caps, J, origins = robot.capsules_and_jacobians(q)
    res = capsule_distance(caps, obstacles)
    r = res.pa - origins[:, None, :]  # (n, m, 3) lever arm from link origin to witness
    Jv = J[:, None, :3, :]  # (n, 1, 3, dof)
    Jw = J[:, None, 3:, :]
    # v_p = v_o + w x r  =>  J_p = Jv - [r]x Jw
    cross = np.stack(
        [
            r[..., 1, None] * Jw[..., 2, :] - r[..., 2, None] * Jw[..., 1, :],
            r[..., 2, None] * Jw[..., 0, :] - r[..., 0, None] * Jw[..., 2, :],
            r[..., 0, None] * Jw[..., 1, :] - r[..., 1, None] * Jw[..., 0, :],
        ],
        axis=-2,
    )  # r x (Jw qdot) as a matrix acting on qdot
    J_points = Jv - cross  # w x r = -(r x w)
    grad = np.einsum("nmi,nmid->nmd", res.normal, J_points)
    return PairDistances(res.dist, grad, res.pa, res.pb, res.normal, J_points)


def min_distance_and_gradient(
    robot: Robot, q: ArrayLike, obstacles: Capsules
) -> tuple[float, FloatArray, tuple[int, int]]:
    """The minimum distance over all pairs, its joint gradient (dof,), and the pair (i, j)."""
    if len(obstacles) == 0 or robot.n_capsules == 0:
        return float("inf"), np.zeros(robot.dof), (-1, -1)
    pd = pair_distances(robot, q, obstacles)
    i, j = np.unravel_index(int(np.argmin(pd.dist)), pd.dist.shape)
    return float(pd.dist[i, j]), pd.grad[i, j].copy(), (int(i), int(j))
