"""A planner that ignores the human: a joint-space quintic to the goal.

`InterpolationPlanner` has the `update` / `reference` shape of `proact.planning.Replanner`,
so a scenario can swap it in (`planning.planner: interpolate`) to see what the safety
controller does alone, without obstacle-aware planning. From the current position and
velocity it reaches the goal at rest, slowed so that the quintic's peak speed and
acceleration stay within `speed` times the arm's limits; continuous joints take the short way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from proact.human.estimate import HumanEstimate
from proact.robot import Robot

__all__ = ["InterpolationPlanner"]

FloatArray = NDArray[np.float64]


@dataclass
class InterpolationPlanner:
    """Joint-space quintic to the latest goal (no obstacles)."""

    robot: Robot
    speed: float = 0.6  # fraction of v_max / a_max used at the peak
    _t0: float = 0.0
    _T: float = 0.0
    _coef: FloatArray | None = None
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
        del human
        if self._hold is None:
            self._hold = np.array(q, dtype=np.float64)
        if goal is None:
            return
        g = np.array(goal, dtype=np.float64)
        cont = self.robot.continuous
        g[cont] = q[cont] + (g[cont] - q[cont] + np.pi) % (2 * np.pi) - np.pi
        delta = g - q
        T_v = np.max(1.875 * np.abs(delta) / (self.speed * self.robot.v_max))
        T_a = np.sqrt(np.max(5.78 * np.abs(delta) / (self.speed * self.robot.a_max)))
        T = max(float(T_v), float(T_a), 0.2)
        # q(s) = c0 + c1 s + c2 s^2 + c3 s^3 + c4 s^4 + c5 s^5 with q(0) = q, q'(0) = dq,
        # q''(0) = 0, q(T) = goal, q'(T) = q''(T) = 0.
        A = np.array(
            [
                [T**3, T**4, T**5],
                [3 * T**2, 4 * T**3, 5 * T**4],
                [6 * T, 12 * T**2, 20 * T**3],
            ]
        )
        rhs = np.stack([g - (q + dq * T), -dq, np.zeros_like(q)])
        self._coef = np.vstack([q, dq, np.zeros_like(q), np.linalg.solve(A, rhs)])
        self._t0, self._T, self._goal = t, T, g

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        if self._coef is None or self._goal is None:
            assert self._hold is not None, "call update() first"
            z = np.zeros_like(self._hold)
            return self._hold.copy(), z, z.copy()
        s = min(max(t - self._t0, 0.0), self._T)
        if s >= self._T:
            z = np.zeros_like(self._goal)
            return self._goal.copy(), z, z.copy()
        c = self._coef
        p = np.array([1, s, s**2, s**3, s**4, s**5])
        v = np.array([0, 1, 2 * s, 3 * s**2, 4 * s**3, 5 * s**4])
        a = np.array([0, 0, 2, 6 * s, 12 * s**2, 20 * s**3])
        return p @ c, v @ c, a @ c
