"""A planner that ignores the human: a joint-space quintic to the goal.

`InterpolationPlanner` has the `update` / `reference` shape of `proact.planning.Replanner`,
so a scenario can swap it in (`planning.planner: interpolate`) to see what the safety
controller does alone, without obstacle-aware planning. From the current position and
velocity it reaches the goal at rest along `proact.trajectory.Quintic`, over the minimum-jerk
duration for `speed` times the arm's limits (`minimum_jerk_duration`, at least 0.2 s);
continuous joints take the short way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from proact.human.estimate import HumanEstimate
from proact.robot import Robot
from proact.trajectory import Quintic, minimum_jerk_duration

__all__ = ["InterpolationPlanner"]

FloatArray = NDArray[np.float64]


@dataclass
class InterpolationPlanner:
    """Joint-space quintic to the latest goal (no obstacles)."""

    robot: Robot
    speed: float = 0.6  # fraction of v_max / a_max used at the peak
    _t0: float = 0.0
    _quintic: Quintic | None = None
    _goal: FloatArray | None = None
    _hold: FloatArray | None = field(default=None)

    def update(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        goal: FloatArray | None,
        human: HumanEstimate,
    ) -> None:
        """Start a quintic from (q, dq) (dof,) to `goal` (dof,) at time t [s]; a None goal keeps
        the current reference. The human estimate is ignored."""
        del human
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        if self._hold is None:
            self._hold = np.array(q, dtype=np.float64)
        if goal is None:
            return
        g = np.array(goal, dtype=np.float64)
        cont = self.robot.continuous
        g[cont] = q[cont] + (g[cont] - q[cont] + np.pi) % (2 * np.pi) - np.pi
        v_lim, a_lim = self.speed * self.robot.v_max, self.speed * self.robot.a_max
        T = max(minimum_jerk_duration(g - q, v_lim, a_lim), 0.2)
        self._quintic = Quintic.to_rest(q, dq, g, T)
        self._t0, self._goal = t, g

    def restart(self, t: float, q: FloatArray, dq: FloatArray) -> None:
        """Hold q (dof,) from `t` [s] until the next goal (after the fail-safe drove the arm)."""
        del t, dq
        self._hold, self._quintic, self._goal = np.array(q, dtype=np.float64), None, None

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, dq, ddq) (dof,) at time t [s]: the hold before the first goal, the quintic
        toward the goal, the goal at rest after it."""
        if self._quintic is None or self._goal is None:
            if self._hold is None:
                raise RuntimeError(
                    "InterpolationPlanner.reference: call update() with the robot state first"
                )
            z = np.zeros_like(self._hold)
            return self._hold.copy(), z, z.copy()
        tau = max(t - self._t0, 0.0)
        if tau >= self._quintic.T:
            z = np.zeros_like(self._goal)
            return self._goal.copy(), z, z.copy()
        return self._quintic.evaluate(tau)
