"""Inverse kinematics by damped least squares with joint limits.

`solve_ik(robot, T_target, link=...)` drives the pose error (a 6-D twist, log of
T_current^-1 T_target, in the link frame) to zero with steps
``dq = J^T (J J^T + lambda^2 I)^-1 e``, clipped to the joint limits after each step. The
damping shrinks with the error, ``lambda^2 = min(damping^2, |e|^2)``: damped (robust) far from
the target, close to Gauss-Newton near it, so directions where J is ill-conditioned (e.g. an
elbow position, which joint 3 barely moves) still converge in tens of iterations. With
`rng` given, it restarts from random configurations when a start does not converge. A target
that cannot be reached returns `IKResult(success=False, ...)` with the residual errors and
the reason; it never raises for an unreachable pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from proact.errors import RobotModelError
from proact.robot.model import Robot

__all__ = ["IKResult", "solve_ik"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class IKResult:
    """Outcome of `solve_ik`."""

    q: FloatArray  # (dof,) best configuration found
    success: bool
    position_error: float  # [m]
    rotation_error: float  # [rad]
    iterations: int  # total over restarts
    reason: str  # "converged", or why not


def _pose_error(
    robot: Robot, q: FloatArray, link: str, M_target: pin.SE3, position_only: bool
) -> tuple[FloatArray, FloatArray]:
    """Error e (6,) and Jacobian Jd (6, dof) such that the step Jd^+ e reduces e.

    Full pose: e = log6(M^-1 M_target) (local frame), Jd = Jlog6(M_target^-1 M) J_local.
    Position only: e = p_target - p (world), Jd = linear rows of the world Jacobian.
    """
    T, J_world = robot.link_pose_and_jacobian(q, link)  # J: LOCAL_WORLD_ALIGNED at the origin
    M = pin.SE3(T)
    if position_only:
        e = np.concatenate([M_target.translation - M.translation, np.zeros(3)])
        return e, np.vstack([J_world[:3], np.zeros_like(J_world[3:])])
    iMd = M.actInv(M_target)
    e = np.asarray(pin.log6(iMd).vector)
    R = M.rotation
    J_local = np.vstack([R.T @ J_world[:3], R.T @ J_world[3:]])
    return e, np.asarray(pin.Jlog6(iMd.inverse())) @ J_local


def solve_ik(
    robot: Robot,
    T_target: ArrayLike,
    *,
    link: str = "end_effector_link",
    q0: ArrayLike | None = None,
    position_only: bool = False,
    tol_position: float = 1e-5,  # [m]
    tol_rotation: float = 1e-4,  # [rad]
    damping: float = 1e-2,
    max_iterations: int = 200,
    restarts: int = 8,
    rng: np.random.Generator | None = None,
    max_step: float = 0.5,  # [rad] per iteration, per joint
) -> IKResult:
    """Find q with ``fk(q)[link] == T_target`` (4, 4) within tolerance, respecting limits.

    Starts from `q0` (default: zeros, clipped to limits); when that does not converge and
    `rng` is given, retries from up to `restarts` random configurations.
    """
    T_target = np.asarray(T_target, dtype=np.float64)
    if T_target.shape != (4, 4) or not np.isfinite(T_target).all():
        raise RobotModelError(
            f"solve_ik: T_target must be a finite (4, 4) transform, got shape {T_target.shape}"
        )
    R = T_target[:3, :3]
    if (
        np.abs(R.T @ R - np.eye(3)).max() > 1e-6
        or np.linalg.det(R) < 0
        or np.abs(T_target[3] - (0, 0, 0, 1)).max() > 1e-12
    ):
        raise RobotModelError(
            "solve_ik: T_target must be a rigid transform (orthonormal rotation with det +1, "
            f"last row 0 0 0 1), got {T_target.tolist()}"
        )
    robot.link_pose(np.zeros(robot.dof) if q0 is None else q0, link)  # checks link and q0
    M_target = pin.SE3(T_target[:3, :3], T_target[:3, 3])
    starts = [robot.clip(np.zeros(robot.dof) if q0 is None else q0)]
    if rng is not None:
        starts += [robot.random_q(rng, margin=0.05) for _ in range(restarts)]
    best: IKResult | None = None
    total = 0
    for q_start in starts:
        q = q_start.copy()
        for _ in range(max_iterations):
            total += 1
            e, J = _pose_error(robot, q, link, M_target, position_only)
            pe = float(np.linalg.norm(e[:3]))
            re = float(np.linalg.norm(e[3:]))
            if pe < tol_position and re < tol_rotation:
                return IKResult(robot.wrap(q), True, pe, re, total, "converged")
            # Damped least squares step.
            lam2 = min(damping**2, float(e @ e)) + 1e-12
            JJt = J @ J.T + lam2 * np.eye(6)
            dq = J.T @ np.linalg.solve(JJt, e)
            step = np.max(np.abs(dq))
            if step > max_step:
                dq *= max_step / step
            q_new = robot.clip(q + dq)
            if np.max(np.abs(q_new - q)) < 1e-12:
                break  # stuck against limits or at a singular point
            q = q_new
        e, _ = _pose_error(robot, q, link, M_target, position_only)
        pe = float(np.linalg.norm(e[:3]))
        re = float(np.linalg.norm(e[3:]))
        if pe < tol_position and re < tol_rotation:  # converged on the last step
            return IKResult(robot.wrap(q), True, pe, re, total, "converged")
        res = IKResult(robot.wrap(q), False, pe, re, total, "")
        if best is None or res.position_error + 0.1 * res.rotation_error < (
            best.position_error + 0.1 * best.rotation_error
        ):
            best = res
    assert best is not None
    reason = (
        f"did not converge from {len(starts)} start(s): best residual "
        f"{best.position_error:.3g} m, {best.rotation_error:.3g} rad (target out of reach?)"
    )
    return IKResult(best.q, False, best.position_error, best.rotation_error, total, reason)
