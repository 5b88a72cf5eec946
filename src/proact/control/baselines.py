"""Baseline safety filters with the `SafetyFilter` interface: none, stop-in-zone, ISO/TS 15066 SSM.

- `NoFilter`: no safety filter; the nominal control clipped to the actuators' |u| <= a_max.
  It does not brake on a missing human estimate (it knows nothing about humans).
- `StopInZone`: brakes at full deceleration while any avoided part is within `radius` [m]
  (distance minus the estimate's position bound); passes the nominal otherwise.
- `SpeedSeparationMonitoring`: ISO/TS 15066:2016 clause 5.5.4 speed and separation monitoring.
  The protective separation distance (ISO/TS 15066 eq. 1, with the human speed of ISO 13855)

      S_p = S_h + S_r + S_s + C + Z_d + Z_r
      S_h = v_h (T_r + T_s)         human travel during reaction and stopping, v_h = 1.6 m/s
      S_r = v_r T_r                 robot travel during the reaction time
      S_s = v_r T_s / 2             robot travel while braking at constant deceleration
      C  intrusion distance, Z_d human position uncertainty (+ the estimate's pos_bound),
      Z_r robot position uncertainty

  with v_r the robot's largest speed toward an avoided part (over all robot capsule x avoided
  part pairs, the witness point's speed along the normal) and T_s the time to stop all joints
  at a_max. The separation is the capsule distance minus the part's d_min when
  `include_d_min` (so the baseline honours the same specification as SSA). If the separation is
  below S_p at the nominal next velocity, the joint velocity is scaled by the largest k in
  [0, 1] with S_p(k) <= separation (S_p is quadratic in k since v_r and T_s scale with k);
  if even a stopped robot is too close (S_p(0) = v_h T_r + C + Z > separation), it brakes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.control.base import (
    FilterInfo,
    RobotState,
    SafetyFilter,
    acceleration_bounds,
    braking_control,
    human_columns,
)
from proact.control.safety_index import PairState, evaluate_pairs
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.robot.model import Robot

__all__ = [
    "NoFilter",
    "NoFilterConfig",
    "SSMConfig",
    "SpeedSeparationMonitoring",
    "StopInZone",
    "StopInZoneConfig",
    "protective_separation_distance",
]

FloatArray = NDArray[np.float64]


class NoFilterConfig(Config):
    """`NoFilter` has no settings."""


class StopInZoneConfig(Config):
    radius: float = Field(0.5, gt=0.0)  # [m] brake while an avoided part is this close


class SSMConfig(Config):
    """ISO/TS 15066 speed and separation monitoring parameters (module docstring)."""

    human_speed: float = Field(1.6, gt=0.0)  # [m/s] v_h, ISO 13855 walking speed
    reaction_time: float = Field(0.1, ge=0.0)  # [s] T_r, sensing + controller latency
    intrusion: float = Field(0.0, ge=0.0)  # [m] C; 0: tracked capsules already enclose the body
    human_uncertainty: float = Field(0.0, ge=0.0)  # [m] Z_d, added to the estimate's pos_bound
    robot_uncertainty: float = Field(0.01, ge=0.0)  # [m] Z_r
    include_d_min: bool = True  # separation = D - d_min (the spec's margin) instead of D


def protective_separation_distance(
    v_r: float, T_s: float, cfg: SSMConfig, z_d: float = 0.0
) -> float:
    """S_p [m] for robot approach speed v_r [m/s] and stopping time T_s [s] (module docstring)."""
    S_h = cfg.human_speed * (cfg.reaction_time + T_s)
    S_r = v_r * cfg.reaction_time
    S_s = 0.5 * v_r * T_s
    return S_h + S_r + S_s + cfg.intrusion + cfg.human_uncertainty + z_d + cfg.robot_uncertainty


def _nearest(
    robot: Robot, pairs: PairState, names: tuple[str, ...] | None, avoid: NDArray[np.intp]
) -> tuple[float, tuple[str, str] | None]:
    if pairs.D.size == 0:
        return float("inf"), None
    i, j = np.unravel_index(int(np.argmin(pairs.D)), pairs.D.shape)
    jh = int(avoid[j])
    return float(pairs.D[i, j]), (robot.capsule_names[i], names[jh] if names else str(jh))


class NoFilter(SafetyFilter):
    """No safety filter: the nominal clipped to |u| <= a_max."""

    brakes_without_human = False

    def __init__(
        self, robot: Robot, spec: SafetySpec, config: NoFilterConfig | None = None
    ) -> None:
        super().__init__(robot, spec, config if config is not None else NoFilterConfig())

    def _filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: FloatArray, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        u = np.clip(u_nominal, -self.robot.a_max, self.robot.a_max)
        return u, FilterInfo("idle", modified=not np.array_equal(u, u_nominal))


class _DistanceBaseline(SafetyFilter):
    """Shared part: the avoided pairs of the estimate."""

    def _avoided_pairs(
        self, state: RobotState, human: HumanEstimate
    ) -> tuple[PairState | None, NDArray[np.intp], FloatArray]:
        cols = human_columns(self.spec, human.capsules.names, len(human.capsules))
        if cols.avoid.size == 0:
            return None, cols.avoid, cols.d_min
        av = cols.avoid
        caps = human.capsules.subset(av)
        pairs = evaluate_pairs(
            self.robot, state.q, state.dq, caps, human.vel_a[av], human.vel_b[av]
        )
        return pairs, av, cols.d_min


class StopInZone(_DistanceBaseline):
    """Brake while any avoided part is within `radius` (module docstring)."""

    config: StopInZoneConfig

    def __init__(
        self, robot: Robot, spec: SafetySpec, config: StopInZoneConfig | None = None
    ) -> None:
        super().__init__(robot, spec, config if config is not None else StopInZoneConfig())

    def _filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: FloatArray, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        pairs, av, _ = self._avoided_pairs(state, human)
        lo, hi = acceleration_bounds(self.robot, state.q, state.dq, dt)
        u_pass = np.clip(u_nominal, lo, hi)
        if pairs is None:
            return u_pass, FilterInfo("idle", modified=not np.array_equal(u_pass, u_nominal))
        d, nearest = _nearest(self.robot, pairs, human.capsules.names, av)
        inside = (pairs.D - human.pos_bound[av][None, :]) < self.config.radius
        if inside.any():
            u = braking_control(self.robot, state.dq, dt)
            info = FilterInfo(
                "braking",
                min_distance=d,
                n_active=int(inside.sum()),
                nearest_pair=nearest,
                modified=True,
                solver="brake",
            )
            return u, info
        info = FilterInfo(
            "idle",
            min_distance=d,
            nearest_pair=nearest,
            modified=not np.array_equal(u_pass, u_nominal),
        )
        return u_pass, info


class SpeedSeparationMonitoring(_DistanceBaseline):
    """ISO/TS 15066 speed and separation monitoring (module docstring)."""

    config: SSMConfig

    def __init__(self, robot: Robot, spec: SafetySpec, config: SSMConfig | None = None) -> None:
        super().__init__(robot, spec, config if config is not None else SSMConfig())

    def _filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: FloatArray, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        cfg = self.config
        pairs, av, d_min = self._avoided_pairs(state, human)
        lo, hi = acceleration_bounds(self.robot, state.q, state.dq, dt)
        u_pass = np.clip(u_nominal, lo, hi)
        if pairs is None:
            return u_pass, FilterInfo("idle", modified=not np.array_equal(u_pass, u_nominal))
        d, nearest = _nearest(self.robot, pairs, human.capsules.names, av)
        z_d = human.pos_bound[av][None, :]
        sep_pairs = pairs.D - z_d - (d_min[None, :] if cfg.include_d_min else 0.0)
        # Next velocity under the nominal, its approach speeds and stopping time.
        v0 = state.dq + u_pass * dt
        a = np.where(np.isfinite(self.robot.a_max), self.robot.a_max, 1e6)
        T_s0 = float(np.max(np.abs(v0) / a))
        v_r_pairs = np.maximum(-(pairs.grad @ v0), 0.0)  # (n, m) robot speed toward the part
        # Per pair, S_p(k) = A + B k + Q k^2 with the velocities scaled by k.
        A = cfg.human_speed * cfg.reaction_time + cfg.intrusion + cfg.human_uncertainty
        A = A + cfg.robot_uncertainty
        B = cfg.human_speed * T_s0 + v_r_pairs * cfg.reaction_time
        Q = 0.5 * v_r_pairs * T_s0
        S_p = A + B + Q
        if (sep_pairs >= S_p).all():
            return u_pass, FilterInfo(
                "idle",
                min_distance=d,
                nearest_pair=nearest,
                modified=not np.array_equal(u_pass, u_nominal),
            )
        n_viol = int((sep_pairs < S_p).sum())
        if (sep_pairs < A).any():
            u = braking_control(self.robot, state.dq, dt)
            return u, FilterInfo(
                "braking",
                min_distance=d,
                n_active=n_viol,
                nearest_pair=nearest,
                modified=True,
                solver="brake",
            )
        # Largest k in [0, 1] with A + B k + Q k^2 <= sep for every pair.
        rhs = sep_pairs - A
        disc = B**2 + 4.0 * Q * rhs
        with np.errstate(divide="ignore", invalid="ignore"):
            k_quad = np.where(Q > 1e-12, (-B + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * Q), np.inf)
            k_lin = np.where(B > 1e-12, rhs / B, np.inf)
        k_pair = np.where(Q > 1e-12, k_quad, k_lin)
        k = float(np.clip(np.min(k_pair), 0.0, 1.0))
        u = np.clip((k * v0 - state.dq) / dt, lo, hi)
        return u, FilterInfo(
            "active",
            min_distance=d,
            n_active=n_viol,
            nearest_pair=nearest,
            modified=True,
            solver="scale",
        )
