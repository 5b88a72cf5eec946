"""PD tracking of a joint reference: the nominal joint acceleration the safety filter refines.

    u = ddq_ref + Kp (q_ref - q) + Kd (dq_ref - dq)            [rad/s^2]

then clipped into `acceleration_bounds` (|u| <= a_max, |dq + u dt| <= v_max, braking before
the position limits of bounded joints). For continuous joints the position error is wrapped to
(-pi, pi], so the arm turns the short way. The paper runs the tracker at about 30 Hz
(`TrackingConfig.rate` [Hz]); `dt` passed to `PDTracker.control` is the step the command is
held for, which sets the velocity- and position-limit bounds.

Default gains: critically damped per joint, ``Kd = 2 sqrt(Kp)``, with ``Kp = 25 s^-2``
(a 0.2 s time constant), slow enough that the 30 Hz loop stays well inside its stability
limit (``Kd dt < 2``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.control.base import RobotState, acceleration_bounds
from proact.errors import ConfigError
from proact.robot.model import Robot

__all__ = ["PDTracker", "TrackingConfig", "wrap_angle_error"]

FloatArray = NDArray[np.float64]


class TrackingConfig(Config):
    """Gains (scalar for all joints, or one per joint) and the loop rate."""

    kp: float | tuple[float, ...] = 25.0  # [1/s^2]
    kd: float | tuple[float, ...] | None = None  # [1/s]; None: critically damped 2 sqrt(kp)
    rate: float = Field(30.0, gt=0)  # [Hz] control rate of the tracker (the paper: ~30 Hz)
    position_margin: float = Field(0.02, ge=0)  # [rad] kept from bounded position limits

    @model_validator(mode="after")
    def _positive_gains(self) -> TrackingConfig:
        for name in ("kp", "kd"):
            v = getattr(self, name)
            if v is None:
                continue
            arr = np.atleast_1d(np.asarray(v, dtype=np.float64))
            if not (np.isfinite(arr).all() and (arr >= 0).all()):
                raise ValueError(f"{name} must be >= 0 and finite, got {v}")
        return self

    @property
    def dt(self) -> float:
        """Tracker period [s]."""
        return 1.0 / self.rate


def wrap_angle_error(e: ArrayLike, continuous: NDArray[np.bool_]) -> FloatArray:
    """Errors (dof,) with the `continuous` joints wrapped to (-pi, pi]."""
    e = np.array(e, dtype=np.float64)
    c = e[continuous]
    e[continuous] = c - 2 * np.pi * np.ceil((c - np.pi) / (2 * np.pi))
    return e


class PDTracker:
    """PD tracking controller for `robot` (any `Robot`); stateless apart from the gains."""

    def __init__(self, robot: Robot, config: TrackingConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else TrackingConfig()
        dof = robot.dof
        self.kp = self._gain(self.config.kp, dof, "kp")
        self.kd = (
            2.0 * np.sqrt(self.kp)
            if self.config.kd is None
            else self._gain(self.config.kd, dof, "kd")
        )

    @staticmethod
    def _gain(v: float | tuple[float, ...], dof: int, name: str) -> FloatArray:
        arr = np.asarray(v, dtype=np.float64).reshape(-1)
        if arr.size == 1:
            return np.full(dof, float(arr[0]))
        if arr.shape != (dof,):
            raise ConfigError(f"TrackingConfig: {name} needs 1 or {dof} values, got {arr.size}")
        return arr

    def raw(
        self,
        state: RobotState,
        q_ref: ArrayLike,
        dq_ref: ArrayLike | None = None,
        ddq_ref: ArrayLike | None = None,
    ) -> FloatArray:
        """The unclipped PD law (dof,) [rad/s^2]."""
        dof = self.robot.dof
        q_ref = np.asarray(q_ref, dtype=np.float64).reshape(dof)
        dq_ref = np.zeros(dof) if dq_ref is None else np.asarray(dq_ref, float).reshape(dof)
        ddq_ref = np.zeros(dof) if ddq_ref is None else np.asarray(ddq_ref, float).reshape(dof)
        e = wrap_angle_error(q_ref - state.q, self.robot.continuous)
        return ddq_ref + self.kp * e + self.kd * (dq_ref - state.dq)

    def control(
        self,
        state: RobotState,
        q_ref: ArrayLike,
        dq_ref: ArrayLike | None = None,
        ddq_ref: ArrayLike | None = None,
        dt: float | None = None,
    ) -> FloatArray:
        """Nominal joint acceleration (dof,) [rad/s^2] held for `dt` [s] (default 1/rate)."""
        step = self.config.dt if dt is None else float(dt)
        u = self.raw(state, q_ref, dq_ref, ddq_ref)
        lo, hi = acceleration_bounds(
            self.robot, state.q, state.dq, step, position_margin=self.config.position_margin
        )
        return np.clip(u, lo, hi)
