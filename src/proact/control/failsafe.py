"""The fail-safe: when the person is lost, retreat away from where they may be, hold, resume.

Stopping in place is not a safe state against a person who keeps moving: a worker whose
skeleton drops out for a second while the free hand sweeps across the container runs into an
arm that braked where it was. So when the estimate says the worker is lost
(`HumanEstimate.lost`: no accepted data for `lost_after`; or no usable estimate at all after
a sighting) the `FailSafe` takes the arm's reference over:

- the estimate keeps the last known region occupied and grows it at the human speed and
  acceleration envelope (`proact.perception.KeypointFilter`), and every safety filter keeps
  clear of that grown region (`proact.control.SafetyFilter.safety_view`);
- the arm moves to a **retreat pose**: the home configuration (`home_q`, the container
  tool-down above the table) turned about the base's vertical joint so that the arm points
  away from where the worker was last seen (the bearing of the worker's torso, opposite).
  Turning the base from the worker's side to the far side moves every point of the arm
  monotonically away from a person standing on that bearing, so the path increases the
  clearance; it is a joint-space quintic at the arm's limits
  (`proact.planning.replan.FallbackReference`), filtered by the safety filter like any
  reference (which also keeps the table clearance);
- it **holds** there;
- it **resumes** the task only after a confirmed re-acquisition: the estimate not lost for
  `confirm_time` [s] without a break. Then `update` returns to `NORMAL` and the system hands
  the task goal back to its planner (re-planned from where the arm is).

Before the first sighting (nothing was ever seen) there is nothing to retreat from: the mode is
`UNSEEN` and the safety filter brakes on the invalid estimate as before (the arm holds home).

Modes (`FailSafeMode`, logged per tick as their integer values): NORMAL 0, RETREAT 1 (moving
to the retreat pose), HOLD 2 (at it), CONFIRM 3 (re-acquired, waiting for the confirmation;
still holding), UNSEEN 4 (never seen).
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from proact.config import Config
from proact.control.base import RobotState
from proact.human.estimate import HumanEstimate
from proact.planning.replan import FallbackReference
from proact.robot.model import Robot

__all__ = ["FailSafe", "FailSafeConfig", "FailSafeMode", "retreat_pose"]

FloatArray = NDArray[np.float64]


class FailSafeMode(IntEnum):
    """What the fail-safe is doing (module docstring)."""

    NORMAL = 0
    RETREAT = 1
    HOLD = 2
    CONFIRM = 3
    UNSEEN = 4


class FailSafeConfig(Config):
    """Settings of the fail-safe (module docstring)."""

    enabled: bool = True  # False: no retreat (the filter alone acts on the grown region)
    confirm_time: float = Field(0.5, ge=0.0)  # [s] re-acquired this long -> resume the task
    base_joint: int = Field(0, ge=0)  # the vertical joint turned to point away


def retreat_pose(
    robot: Robot, home_q: ArrayLike, bearing: float, base_joint: int = 0
) -> FloatArray:
    """(dof,) [rad] `home_q` turned about `base_joint` (a vertical axis through the base) so
    that the arm's horizontal direction (of its farthest capsule end from the base axis)
    points opposite `bearing` [rad] (the worker's direction seen from the base, in the world
    x-y plane)."""
    q = np.array(home_q, dtype=np.float64).reshape(robot.dof)
    arm = _arm_bearing(robot, q)
    q1 = q.copy()
    q1[base_joint] += 0.1
    sign = 1.0 if _wrap(_arm_bearing(robot, q1) - arm) > 0.0 else -1.0  # the axis' sense
    q[base_joint] += sign * _wrap(bearing + math.pi - arm)
    if not robot.continuous[base_joint]:
        lo, hi = robot.q_min[base_joint], robot.q_max[base_joint]
        q[base_joint] = float(np.clip(q[base_joint], lo, hi))
    return q


def _wrap(a: float) -> float:
    """`a` [rad] in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _arm_bearing(robot: Robot, q: FloatArray) -> float:
    """[rad] horizontal direction of the arm's farthest capsule end from the base axis."""
    kin = robot.capsule_kinematics(q)
    pts = np.concatenate([kin.a, kin.b])
    far = pts[int(np.argmax(np.hypot(pts[:, 0], pts[:, 1])))]
    return math.atan2(float(far[1]), float(far[0]))


def _bearing(est: HumanEstimate) -> float | None:
    """[rad] direction of the worker's torso (else of all their parts) from the base axis."""
    if not est.valid or len(est.capsules) == 0:
        return None
    names = est.capsules.names or ()
    assert est.safe_a is not None and est.safe_b is not None
    rows = [names.index("torso")] if "torso" in names else list(range(len(names)))
    c = 0.5 * (est.safe_a[rows] + est.safe_b[rows]).mean(axis=0)
    if not np.isfinite(c).all() or math.hypot(float(c[0]), float(c[1])) < 1e-6:
        return None
    return math.atan2(float(c[1]), float(c[0]))


class FailSafe:
    """The fail-safe stage: ``update(t, estimate, state) -> retreat goal | None`` each tick,
    and ``reference(t)`` for the retreat path while it is active (module docstring)."""

    def __init__(
        self, robot: Robot, home_q: ArrayLike, config: FailSafeConfig | None = None
    ) -> None:
        self.robot = robot
        self.home_q = np.array(home_q, dtype=np.float64).reshape(robot.dof)
        self.config = config or FailSafeConfig()
        self.mode = FailSafeMode.UNSEEN
        self.counts: dict[str, int] = {m.name.lower(): 0 for m in FailSafeMode}
        self.retreats = 0  # times the fail-safe took over
        self._seen = False
        self._bearing = 0.0  # [rad] the worker's last known direction (nominal: +x)
        self._goal: FloatArray | None = None
        self._ref: FallbackReference | None = None
        self._found_since: float | None = None

    @property
    def active(self) -> bool:
        """The fail-safe drives the reference (retreat, hold or confirming)."""
        return self.mode in (FailSafeMode.RETREAT, FailSafeMode.HOLD, FailSafeMode.CONFIRM)

    def update(self, t: float, estimate: HumanEstimate, state: RobotState) -> FloatArray | None:
        """The mode for this tick; returns the retreat goal (dof,) while active, else None."""
        self.mode = self._next_mode(t, estimate, state)
        self.counts[self.mode.name.lower()] += 1
        return self._goal if self.active else None

    def _next_mode(self, t: float, est: HumanEstimate, state: RobotState) -> FailSafeMode:
        lost = bool(est.lost) or not est.valid
        if not self._seen:
            if lost:
                return FailSafeMode.UNSEEN
            self._seen = True
        if not lost:
            b = _bearing(est)
            if b is not None and not self.active:
                self._bearing = b
        if not self.config.enabled:
            return FailSafeMode.NORMAL
        if not self.active:
            if not lost:
                return FailSafeMode.NORMAL
            self._start(t, state)
            return FailSafeMode.RETREAT
        if lost:
            self._found_since = None
        elif self._found_since is None:
            self._found_since = t
        if self._found_since is not None and t - self._found_since >= self.config.confirm_time:
            self._goal, self._ref, self._found_since = None, None, None
            return FailSafeMode.NORMAL
        assert self._ref is not None
        at_pose = t >= self._ref.end_time
        if self._found_since is not None:
            return FailSafeMode.CONFIRM
        return FailSafeMode.HOLD if at_pose else FailSafeMode.RETREAT

    def _start(self, t: float, state: RobotState) -> None:
        """Take over: the retreat pose away from the last known bearing, the path to it."""
        self.retreats += 1
        self._goal = retreat_pose(self.robot, self.home_q, self._bearing, self.config.base_joint)
        self._ref = FallbackReference(self.robot, t, state.q, state.dq, self._goal)
        self._found_since = None

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q_ref, dq_ref, ddq_ref) (dof,) of the retreat path at `t` [s] (held at its end)."""
        if self._ref is None:
            raise RuntimeError("FailSafe.reference: the fail-safe is not active")
        return self._ref.evaluate(t)
