"""Stand-ins for modules that other parts of proact provide, used only until those land.

Each class here is the simplest thing that fits the wiring in `proact.sim.system`; each is
named `Standin*` and `proact.sim.system.STANDINS` lists the ones an episode used, so a log
always says what was real and what was not.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from proact.container import N_SURFACES, ContainerModel, surface_of_block
from proact.robot import Robot, solve_ik
from proact.sim.world import robot_with_container

__all__ = [
    "PRESENT_POINT",
    "StandinGoals",
    "StandinPD",
    "StandinPlanner",
    "StandinProgress",
    "presentation_pose",
]

FloatArray = NDArray[np.float64]

PRESENT_POINT = np.array([0.62, 0.0, 0.30])  # [m] container centre when displaying a surface
HOME_POINT = np.array([0.45, 0.0, 0.45])  # [m] container centre at the start


def presentation_pose(surface: int | None, point: FloatArray, yaw_extra: float = 0.0) -> FloatArray:
    """T_world_container (4, 4): tool axis down, `surface`'s normal toward the worker (+x).

    With `surface` None the container is turned 45 degrees so no surface faces the worker.
    """
    a = (np.pi / 4 if surface is None else (surface - 1) * np.pi / 2) + yaw_extra
    x_c = np.array([np.cos(a), np.sin(a), 0.0])
    z_c = np.array([0.0, 0.0, -1.0])
    y_c = np.cross(z_c, x_c)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x_c, y_c, z_c
    T[:3, 3] = point
    return T


@lru_cache(maxsize=4)
def _goal_table(present: tuple[float, ...], home: tuple[float, ...]) -> tuple[FloatArray, ...]:
    """(q_home, q_surface1..4): one arm configuration, the wrist turned per surface.

    The container's axis is the last joint's axis, so showing another surface is a turn of
    joint 7 by a multiple of 90 degrees; IK is seeded with that turn so that all four goals
    share the arm's posture (a joint-space move between them only turns the wrist).
    """
    robot = robot_with_container()
    c = ContainerModel()
    T_container_ee = np.linalg.inv(c.T_ee_container)
    q_seed = np.array([0.0, 0.5, 0.0, 1.6, 0.0, 1.0, 0.0])
    res1 = solve_ik(robot, presentation_pose(1, np.asarray(present)) @ T_container_ee, q0=q_seed)
    q1 = res1.q
    out = []
    for s in range(1, N_SURFACES + 1):
        best = None
        for sign in (1.0, -1.0):
            seed = q1.copy()
            seed[6] += sign * (s - 1) * np.pi / 2
            T = presentation_pose(s, np.asarray(present)) @ T_container_ee
            res = solve_ik(robot, T, q0=seed)
            err = float(np.linalg.norm(robot.wrap(res.q - seed)[:6]))
            if res.success and (best is None or err < best[0]):
                best = (err, res.q)
        assert best is not None, f"no presentation pose for surface {s}"
        out.append(robot.wrap(best[1]))
    q_home_seed = out[0].copy()
    q_home_seed[6] += np.pi / 4
    res_h = solve_ik(
        robot, presentation_pose(None, np.asarray(home)) @ T_container_ee, q0=q_home_seed
    )
    return (robot.wrap(res_h.q), *out)


@dataclass
class StandinGoals:
    """Stand-in for `proact.planning.goals`: IK of a fixed presentation pose per surface."""

    present: FloatArray = field(default_factory=lambda: PRESENT_POINT.copy())
    home: FloatArray = field(default_factory=lambda: HOME_POINT.copy())

    def __post_init__(self) -> None:
        self._table = _goal_table(tuple(self.present.tolist()), tuple(self.home.tolist()))

    @property
    def q_home(self) -> FloatArray:
        return self._table[0].copy()

    def surface_goal(self, surface: int, q_now: FloatArray) -> FloatArray:
        """Joint goal (dof,) that displays `surface`; continuous joints unwrapped near q_now."""
        g = self._table[surface].copy()
        return _unwrap_near(g, q_now)


def _unwrap_near(goal: FloatArray, q_now: FloatArray) -> FloatArray:
    """Continuous Gen3 joints (1, 3, 5, 7) take the shorter way round."""
    out = goal.copy()
    for j in (0, 2, 4, 6):
        out[j] = q_now[j] + (goal[j] - q_now[j] + np.pi) % (2 * np.pi) - np.pi
    return out


@dataclass
class StandinPlanner:
    """Stand-in for `proact.planning.replan`: a quintic in joint space, no obstacles.

    Starts from the current position and velocity and reaches the goal at rest within the
    velocity and acceleration limits (scaled by `speed`). `reference(t)` gives
    (q_ref, dq_ref, ddq_ref).
    """

    v_max: FloatArray
    a_max: FloatArray
    speed: float = 0.6
    _t0: float = 0.0
    _T: float = 0.0
    _coef: FloatArray | None = None
    _goal: FloatArray | None = None

    def request(self, t: float, q: FloatArray, dq: FloatArray, goal: FloatArray) -> None:
        delta = goal - q
        T_v = np.max(1.875 * np.abs(delta) / (self.speed * self.v_max))
        T_a = np.sqrt(np.max(5.78 * np.abs(delta) / (self.speed * self.a_max)))
        T = max(float(T_v), float(T_a), 0.2)
        # quintic q(s) with q(0)=q, q'(0)=dq, q''(0)=0, q(T)=goal, q'(T)=q''(T)=0
        c0, c1, c2 = q, dq, np.zeros_like(q)
        A = np.array(
            [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
        )
        rhs = np.stack([goal - (c0 + c1 * T), -c1, np.zeros_like(q)])
        c345 = np.linalg.solve(A, rhs)
        self._coef = np.vstack([c0, c1, c2, c345])
        self._t0, self._T, self._goal = t, T, goal.copy()

    @property
    def active(self) -> bool:
        return self._coef is not None

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        assert self._coef is not None and self._goal is not None
        s = min(max(t - self._t0, 0.0), self._T)
        if s >= self._T:
            z = np.zeros_like(self._goal)
            return self._goal.copy(), z, z.copy()
        c = self._coef
        p = np.array([1, s, s**2, s**3, s**4, s**5])
        v = np.array([0, 1, 2 * s, 3 * s**2, 4 * s**3, 5 * s**4])
        a = np.array([0, 0, 2, 6 * s, 12 * s**2, 20 * s**3])
        return p @ c, v @ c, a @ c


@dataclass(frozen=True)
class StandinPD:
    """Stand-in for `proact.control.tracking`: PD on the joint reference, output clipped."""

    kp: float = 100.0  # [1/s^2]
    kd: float = 20.0  # [1/s]

    def __call__(
        self,
        q: FloatArray,
        dq: FloatArray,
        ref: tuple[FloatArray, FloatArray, FloatArray],
        a_max: FloatArray,
    ) -> FloatArray:
        q_ref, dq_ref, ddq_ref = ref
        u = ddq_ref + self.kp * (q_ref - q) + self.kd * (dq_ref - dq)
        return np.clip(u, -a_max, a_max)


@dataclass
class StandinProgress:
    """Stand-in for `proact.task.ProgressTracker`: counts inserted blocks, one surface at a time."""

    inserted: set[int] = field(default_factory=set)
    task_blocks: set[int] = field(default_factory=lambda: set(range(1, 13)))

    def update_insert(self, block: int) -> None:
        self.inserted.add(block)

    def _count(self, s: int) -> int:
        return sum(1 for b in self.inserted if surface_of_block(b) == s)

    def _size(self, s: int) -> int:
        return sum(1 for b in self.task_blocks if surface_of_block(b) == s)

    @property
    def current_surface(self) -> int | None:
        """The surface begun but not finished, if any."""
        for s in range(1, N_SURFACES + 1):
            if 0 < self._count(s) < self._size(s):
                return s
        return None

    def allowed_surfaces(self) -> frozenset[int]:
        cur = self.current_surface
        if cur is not None:
            return frozenset({cur})
        return frozenset(s for s in range(1, N_SURFACES + 1) if self._count(s) < self._size(s))


def standin_robot() -> Robot:
    return robot_with_container()
