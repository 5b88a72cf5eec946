"""The robot's static environment: the table it stands on and the floor, as half-spaces.

World convention (DESIGN.md section 5): the robot's `base_link` is the world frame, on the
table at the origin, z up; the table top is the plane z = `table_top` (0) over the footprint
x in `table_x`, y in `table_y` [m]; the worker stands on +x. Beyond the footprint the floor
z = `floor` (0.95 m below the top: `WorkerParams.table_height`) is the surface below.
Every robot capsule except the `exempt` ones (the base, mounted on the table, and the shoulder
link, which only turns about the vertical, so its height is fixed) must stay `clearance` [m]
above the surface below it.

Distance, exact for a half-space: the lowest point of a capsule (axis a-b, radius r) is its
lower axis end point p moved down by r, so

    D = min(a_z, b_z) - r - z_surface      [m]  (negative: the capsule penetrates),

with the witness p the lower end point (a on a tie) and the surface the table top when the
lowest sphere (p, r) reaches over the footprint (p's x, y within the footprint grown by r),
else the floor. D is continuous in q except at the footprint's edge (the edge is a step; a
capsule swung in over the edge from below would jump onto the top, which the robot's reach
and the generous footprint keep out of the workspace). Its gradient is that of the witness's
height, dD/dq = e_z^T J_p, with J_p the linear Jacobian of p moving rigidly with its link
(exact; where a_z = b_z either end is a witness and the gradient is one of the two one-sided
ones, as for capsule-capsule distances where the closest points jump).

Who uses it: the safety filter (`proact.control.ssa`: one index row per capsule near the
table, built apart from the solve like the human rows), the goal solver (a presentation whose
capsules come closer than `clearance` to the table top is rejected, `proact.planning.goals`)
and, later, the CFS planner (`trajectory_environment_constraints`: the linearised rows in the
planner's ``G x <= h`` convention).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.robot.model import CapsuleKinematics, Robot

__all__ = [
    "DEFAULT_ENVIRONMENT",
    "EnvironmentConfig",
    "EnvironmentDistances",
    "RobotEnvironment",
    "RobotHeights",
    "capsule_surface_distances",
    "environment_capsules",
    "environment_clearance",
    "height_gradients",
    "robot_environment",
    "robot_heights",
    "trajectory_environment_constraints",
]

FloatArray = NDArray[np.float64]


class EnvironmentConfig(Config):
    """The table and the floor in the world frame (lengths [m]; module docstring)."""

    table_top: float = Field(0.0, ge=-2.0, le=2.0)  # [m] z of the table top
    table_x: tuple[float, float] = (-0.40, 1.34)  # [m] footprint; the worker's edge at 1.34 m
    table_y: tuple[float, float] = (-0.80, 0.80)  # [m]
    floor: float = Field(-0.95, ge=-3.0, le=2.0)  # [m] z of the floor
    clearance: float = Field(0.02, ge=0.0, le=0.5)  # [m] gap kept above the surface
    exempt: tuple[str, ...] = ("base_link", "shoulder_link")  # capsule names never constrained

    @model_validator(mode="after")
    def _ordered(self) -> EnvironmentConfig:
        for name, (lo, hi) in (("table_x", self.table_x), ("table_y", self.table_y)):
            if not lo < hi:
                raise ValueError(f"{name} must be (low, high) with low < high, got {(lo, hi)}")
        if not self.floor < self.table_top:
            raise ValueError(f"floor ({self.floor}) must lie below table_top ({self.table_top})")
        return self


DEFAULT_ENVIRONMENT = EnvironmentConfig()  # the study's table and floor


class EnvironmentDistances(NamedTuple):
    """Height of each capsule above the surface below it (`capsule_surface_distances`)."""

    dist: FloatArray  # (n,) [m] D, negative when penetrating
    point: FloatArray  # (n, 3) [m] witness: the lower axis end point
    end: NDArray[np.intp]  # (n,) 0 where the witness is a, 1 where it is b
    surface: FloatArray  # (n,) [m] z of the surface used (table top or floor)
    on_table: NDArray[np.bool_]  # (n,) True where the surface is the table top


def capsule_surface_distances(
    a: ArrayLike, b: ArrayLike, radius: ArrayLike, env: EnvironmentConfig
) -> EnvironmentDistances:
    """D (n,) of capsules a, b (n, 3), radius (n,) [m] above the table top or the floor."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radius, dtype=np.float64).reshape(-1)
    lower_b = b[:, 2] < a[:, 2]
    p = np.where(lower_b[:, None], b, a)
    (x0, x1), (y0, y1) = env.table_x, env.table_y
    # Over the footprint grown by r: |x - centre| <= half width + r (same for y).
    on_table = np.abs(p[:, 0] - 0.5 * (x0 + x1)) <= 0.5 * (x1 - x0) + r
    on_table &= np.abs(p[:, 1] - 0.5 * (y0 + y1)) <= 0.5 * (y1 - y0) + r
    surface = np.where(on_table, env.table_top, env.floor)
    end = lower_b.astype(np.intp)
    return EnvironmentDistances(p[:, 2] - r - surface, p, end, surface, on_table)


@lru_cache(maxsize=32)
def _capsule_indices(names: tuple[str, ...], exempt: tuple[str, ...]) -> NDArray[np.intp]:
    idx = np.asarray([i for i, n in enumerate(names) if n not in exempt], dtype=np.intp)
    idx.flags.writeable = False
    return idx


def environment_capsules(robot: Robot, env: EnvironmentConfig) -> NDArray[np.intp]:
    """Indices (k,) of the robot capsules the environment constrains (all but `exempt`;
    exempt names the robot does not have are ignored)."""
    return _capsule_indices(robot.capsule_names, env.exempt)


class RobotHeights(NamedTuple):
    """The constrained capsules' heights at one configuration (no gradients)."""

    capsules: NDArray[np.intp]  # (k,) robot capsule indices (`environment_capsules`)
    dist: FloatArray  # (k,) [m] D above the surface below
    point: FloatArray  # (k, 3) [m] witness points
    on_table: NDArray[np.bool_]  # (k,) table top (True) or floor (False)


def robot_heights(robot: Robot, q: ArrayLike, env: EnvironmentConfig) -> RobotHeights:
    """`RobotHeights` of `robot` at q (dof,) from its (cached) capsule kinematics."""
    kin = robot.capsule_kinematics(q)
    idx = environment_capsules(robot, env)
    ed = capsule_surface_distances(kin.a[idx], kin.b[idx], kin.radius[idx], env)
    return RobotHeights(idx, ed.dist, ed.point, ed.on_table)


def height_gradients(
    kin: CapsuleKinematics, capsules: NDArray[np.intp], points: FloatArray
) -> FloatArray:
    """dD/dq (k, dof) [m/rad] of the witness `points` (k, 3) on robot `capsules` (k,): the z
    row of the point Jacobian J_v + w x p, masked by the capsule's joints;
    (w x p)_z = w_x p_y - w_y p_x."""
    C = np.empty((points.shape[0], 3))  # (1, p_y, -p_x) times the rows (v_z, w_x, w_y)
    C[:, 0] = 1.0
    C[:, 1] = points[:, 1]
    C[:, 2] = -points[:, 0]
    gz = C @ kin.J[2:5]
    gz *= kin.support[capsules]
    return gz


class RobotEnvironment(NamedTuple):
    """The constrained capsules' heights at one configuration, with gradients."""

    capsules: NDArray[np.intp]  # (k,) robot capsule indices (`environment_capsules`)
    dist: FloatArray  # (k,) [m] D above the surface below
    grad: FloatArray  # (k, dof) [m/rad] dD/dq
    point: FloatArray  # (k, 3) [m] witness points
    on_table: NDArray[np.bool_]  # (k,) table top (True) or floor (False)
    support: FloatArray  # (k, dof) 1.0 where joint j moves the capsule
    J: FloatArray  # (6, dof) world-frame joint twists (`Robot.capsule_kinematics`)


def robot_environment(robot: Robot, q: ArrayLike, env: EnvironmentConfig) -> RobotEnvironment:
    """`RobotEnvironment` of `robot` at q (dof,): one (cached) kinematics pass."""
    kin = robot.capsule_kinematics(q)
    h = robot_heights(robot, q, env)
    grad = height_gradients(kin, h.capsules, h.point)
    return RobotEnvironment(
        h.capsules, h.dist, grad, h.point, h.on_table, kin.support[h.capsules], kin.J
    )


def environment_clearance(robot: Robot, q: ArrayLike, env: EnvironmentConfig) -> float:
    """min over the constrained capsules of D - clearance [m] at q (+inf if none)."""
    e = robot_environment(robot, q, env)
    return float(np.min(e.dist - env.clearance)) if e.dist.size else float("inf")


def trajectory_environment_constraints(
    robot: Robot, Q_ref: ArrayLike, env: EnvironmentConfig
) -> tuple[FloatArray, FloatArray]:
    """(G, h) of the linearised table/floor constraints of a trajectory, ``G x <= h``.

    For the CFS planner (`proact.planning.cfs`, same convention as its `distance_constraints`):
    x = [q_1; ...; q_n] step-major for the reference Q_ref (n, dof); one row per (step k,
    constrained capsule i), in that order: ``D + g (q_k - q_ref_k) >= clearance``, i.e.
    ``-g q_k <= D - clearance - g q_ref_k``.
    """
    Q = np.asarray(Q_ref, dtype=np.float64)
    n, dof = Q.shape
    per_step = [robot_environment(robot, Q[k], env) for k in range(n)]
    nc = per_step[0].capsules.size if per_step else 0
    G = np.zeros((n, nc, n, dof))
    h = np.empty((n, nc))
    for k, e in enumerate(per_step):
        G[k, :, k, :] = -e.grad
        h[k] = e.dist - env.clearance - e.grad @ Q[k]
    return G.reshape(n * nc, n * dof), h.reshape(-1)
