"""The simulated co-assembly world: table, blocks, the robot holding the container, the worker.

Frames and layout (world = robot `base_link`, z up, table top z = 0, the worker across the
table on +x facing -x):

- The robot base sits at the origin on the table. The container (`proact.container`) is held
  on the end effector; the robot model used everywhere carries the container capsule.
- Blocks 1..12 lie in 4 clusters on the worker's side of the table, cluster j holding the
  three blocks of surface j (`proact.layout`: the slots, the worker's stand and viewpoint,
  `block_positions` of a `LayoutConfig`).
- The robot is a joint-space double integrator: the command is a joint acceleration u held
  constant over a control period and integrated exactly at the physics step, with u clipped
  to the Gen3's acceleration limits, the velocity saturating at its limits (exactly: the
  joint accelerates until it reaches the limit and then cruises) and the bounded joints
  stopping at their position limits.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from proact.container import (
    N_BLOCKS,
    ContainerModel,
    facing_surface_of,
    robot_with_container,
    surface_of_block,
)
from proact.geometry import Capsules
from proact.human.scene import SceneView, WorkerEvent
from proact.layout import WORKER_VIEWPOINT, block_positions
from proact.robot import Robot
from proact.sim.scenario import LayoutConfig

__all__ = [
    "AppliedEvents",
    "DoubleIntegrator",
    "EventTarget",
    "World",
    "apply_worker_events",
]

FloatArray = NDArray[np.float64]


@dataclass
class DoubleIntegrator:
    """Joint-space double integrator with the arm's limits, integrated exactly.

    Per physics step h with constant acceleration a (clipped to +-a_max): a joint whose
    velocity reaches +-v_max during the step accelerates until it does and then cruises;
    a bounded joint that would pass a position limit stops at it (velocity set to zero).
    """

    q: FloatArray  # (dof,) [rad]
    dq: FloatArray  # (dof,) [rad/s]
    q_min: FloatArray
    q_max: FloatArray
    v_max: FloatArray
    a_max: FloatArray

    def step(self, u: FloatArray, h: float, n: int = 1) -> None:
        """Advance `n` physics steps of `h` [s] each with joint acceleration `u` (dof,).

        When no joint reaches a velocity or position limit within the n steps, the n steps of
        constant acceleration are one parabola: it is evaluated once (the same motion, exactly,
        without the loop). Otherwise the steps are taken one by one.
        """
        a = np.clip(u, -self.a_max, self.a_max)
        T = h * n
        v1 = self.dq + a * T
        if n > 1 and np.all(np.abs(v1) <= self.v_max):
            q1 = self.q + self.dq * T + 0.5 * a * T * T
            # v is linear in time, so |v| peaks at an end: the limits hold at every step too;
            # the position is checked at every physics step through the parabola's extremes.
            if np.all(q1 >= self.q_min) and np.all(q1 <= self.q_max) and self._inside(a, T):
                self.q, self.dq = q1, v1
                return
        for _ in range(n):
            self._step(a, h)

    def _inside(self, a: FloatArray, T: float) -> bool:
        """The parabola q + dq s + a s^2 / 2 stays within the position limits for s in [0, T]."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            s_star = np.where(a != 0.0, -self.dq / a, -1.0)
        turn = (s_star > 0.0) & (s_star < T)
        if not turn.any():
            return True
        q_ext = self.q + self.dq * s_star + 0.5 * a * s_star * s_star
        return bool(np.all(~turn | ((q_ext >= self.q_min) & (q_ext <= self.q_max))))

    def _step(self, a: FloatArray, h: float) -> None:
        q, v = self.q, self.dq
        v1 = v + a * h
        over = np.abs(v1) > self.v_max
        if not over.any():
            q_new = q + v * h + 0.5 * a * h * h
            v_new = v1
        else:
            v_lim = np.sign(v1) * self.v_max
            # time to reach the limit (a != 0 where over, since |v| <= v_max at the start)
            safe_a = np.where(a == 0.0, 1.0, a)
            t1 = np.clip((v_lim - v) / safe_a, 0.0, h)
            q_sat = q + v * t1 + 0.5 * a * t1 * t1 + v_lim * (h - t1)
            q_new = np.where(over, q_sat, q + v * h + 0.5 * a * h * h)
            v_new = np.where(over, v_lim, v1)
        lo = q_new < self.q_min
        hi = q_new > self.q_max
        if lo.any() or hi.any():
            q_new = np.clip(q_new, self.q_min, self.q_max)
            v_new = np.where(lo | hi, 0.0, v_new)
        self.q = q_new
        self.dq = v_new


@dataclass(frozen=True)
class AppliedEvents:
    """What the worker's events did to a world in one tick.

    `records`: one log record per event (``t``, ``kind``, ``block``, ``surface`` and, for
    grasps and insertions, ``accepted``); `inserted`: the blocks that went in; `commands`:
    the surfaces the worker commanded (the baseline's button), in order.
    """

    records: tuple[dict[str, Any], ...] = ()
    inserted: tuple[int, ...] = ()
    commands: tuple[int, ...] = ()


class EventTarget(Protocol):
    """What a worker's task events act on: a world's blocks (`World`, `sim.ideal.IdealWorld`)."""

    def grasp(self, block: int) -> bool:
        """The worker picks `block` up; whether that was possible."""
        ...

    def drop(self, block: int) -> None:
        """The worker puts `block` back on the table."""
        ...

    def insert(self, block: int) -> bool:
        """The worker inserts `block`; whether it went in."""
        ...


def apply_worker_events(
    target: EventTarget, events: Iterable[WorkerEvent], t: float
) -> AppliedEvents:
    """Let the worker's `events` at time `t` [s] act on `target` (grasp, drop, insert).

    One log record per event (``t``, ``kind``, ``block``, ``surface``; grasps and insertions
    add ``accepted``); `command` events are collected, the others only recorded.
    """
    records: list[dict[str, Any]] = []
    inserted: list[int] = []
    commands: list[int] = []
    for ev in events:
        rec: dict[str, Any] = {
            "t": t,
            "kind": ev.kind,
            "block": ev.block,
            "surface": ev.surface,
        }
        if ev.kind == "grasp" and ev.block is not None:
            rec["accepted"] = target.grasp(ev.block)
        elif ev.kind == "drop" and ev.block is not None:
            target.drop(ev.block)
        elif ev.kind == "insert" and ev.block is not None:
            ok = target.insert(ev.block)
            rec["accepted"] = ok
            if ok:
                inserted.append(ev.block)
        elif ev.kind == "command" and ev.surface is not None:
            commands.append(ev.surface)
        records.append(rec)
    return AppliedEvents(tuple(records), tuple(inserted), tuple(commands))


@dataclass
class World:
    """The physical state of one episode (robot, container, blocks) and the scene views."""

    robot: Robot  # the Gen3 with the container capsule
    container: ContainerModel
    blocks_home: FloatArray  # (12, 3) [m] initial block positions
    arm: DoubleIntegrator
    task_blocks: frozenset[int]
    settle_time: float = 0.3  # [s]
    t: float = 0.0  # [s]
    inserted: set[int] = field(default_factory=set)
    held: int | None = None
    still_for: float = 0.0  # [s] how long the robot has been still
    _T_world_container: FloatArray = field(default_factory=lambda: np.eye(4))
    _capsules: Capsules | None = None
    _holes_C: FloatArray = field(default_factory=lambda: np.zeros((N_BLOCKS, 3)))
    _normals_C: FloatArray = field(default_factory=lambda: np.zeros((4, 3)))
    _normals_W: FloatArray = field(default_factory=lambda: np.zeros((4, 3)))  # at the last refresh
    _T_ee_C: FloatArray | None = None  # the container's constant pose on the end effector
    _facing: int | None = None

    @classmethod
    def create(
        cls,
        *,
        layout: LayoutConfig,
        q0: FloatArray,
        task_blocks: frozenset[int],
        settle_time: float = 0.3,
        container: ContainerModel | None = None,
    ) -> World:
        c = ContainerModel() if container is None else container
        robot = robot_with_container(c)
        arm = DoubleIntegrator(
            np.array(q0, dtype=np.float64),
            np.zeros(robot.dof),
            np.asarray(robot.q_min),
            np.asarray(robot.q_max),
            np.asarray(robot.v_max),
            np.asarray(robot.a_max),
        )
        w = cls(robot, c, block_positions(layout), arm, task_blocks, settle_time)
        w._holes_C = c.hole_positions()
        w._normals_C = np.stack([c.surface_normal(j) for j in range(1, 5)])
        w._refresh()
        return w

    # ------------------------------------------------------------------ dynamics
    def step_robot(self, u: FloatArray, control_dt: float, substeps: int) -> None:
        """Hold acceleration `u` (dof,) for one control period, integrated at the physics step.

        The clock is not advanced here: `advance_to` is the one place it is set.
        """
        self.arm.step(u, control_dt / substeps, substeps)
        moving = bool(np.max(np.abs(self.arm.dq)) > 0.02)  # [rad/s]
        self.still_for = 0.0 if moving else self.still_for + control_dt
        self._refresh()

    def _refresh(self) -> None:
        self._capsules, T_ee = self.robot.capsules_and_link_pose(self.arm.q, "end_effector_link")
        if self._T_ee_C is None:
            self._T_ee_C = self.container.T_ee_container  # a frozen container's: built once
        T = T_ee @ self._T_ee_C
        self._T_world_container = T
        # the facing test, on the cached container-frame normals, seen horizontally (as the
        # idealised robot's): the container is held level, so its height (0.24-0.75 m for
        # workers of 1.50-2.00 m at 0.75-1.05 m tables) does not turn a surface away
        to_viewer = WORKER_VIEWPOINT - T[:3, 3]
        to_viewer[2] = 0.0
        normals = self._normals_C @ T[:3, :3].T
        normals.flags.writeable = False  # shared by the scene views until the next refresh
        self._normals_W = normals
        self._facing = facing_surface_of(normals, to_viewer)

    def advance_to(self, t: float) -> None:
        """Set the clock to `t` [s] (the episode sets exact tick times: no accumulated rounding)."""
        self.t = t

    # ------------------------------------------------------------------ queries
    @property
    def robot_capsules(self) -> Capsules:
        assert self._capsules is not None
        return self._capsules

    @property
    def T_world_container(self) -> FloatArray:
        return self._T_world_container

    @property
    def settled(self) -> bool:
        return self.still_for >= self.settle_time

    @property
    def robot_moving(self) -> bool:
        return self.still_for == 0.0

    def facing_surface(self) -> int | None:
        """The surface turned toward the worker (`ContainerModel.facing_surface`), or None."""
        return self._facing

    def block_positions_now(self) -> FloatArray:
        """(12, 3) blocks on the table; NaN rows: held, inserted or not part of the task."""
        pos = self.blocks_home.copy()
        gone = [i - 1 for i in range(1, N_BLOCKS + 1) if i not in self.task_blocks]
        gone += [i - 1 for i in self.inserted]
        if self.held is not None:
            gone.append(self.held - 1)
        pos[gone] = np.nan
        return pos

    def view(self) -> SceneView:
        """What the worker sees now."""
        T = self._T_world_container
        return SceneView(
            t=self.t,
            block_positions=self.block_positions_now(),
            hole_positions=self._holes_C @ T[:3, :3].T + T[:3, 3],
            surface_normals=self._normals_W,  # the refresh's (the same product of T)
            facing_surface=self.facing_surface(),
            container_settled=self.settled,
            robot_capsules=self.robot_capsules,
            inserted=frozenset(self.inserted),
            robot_moving=self.robot_moving,
        )

    # ------------------------------------------------------------------ task events
    def grasp(self, block: int) -> bool:
        """The worker picks `block` up; False if it is not on the table (inserted / not in task)."""
        if block in self.inserted or block not in self.task_blocks:
            return False
        self.held = block
        return True

    def drop(self, block: int) -> None:
        if self.held == block:
            self.held = None

    def insert_allowed(self, block: int) -> bool:
        """Physically possible: the block's surface faces the worker (within the facing angle).

        Whether the container was still enough is the worker's judgement (it waits for
        `SceneView.container_settled` before it starts pushing); the task rule (one surface at
        a time) is the progress model's business, not physics.
        """
        return self.facing_surface() == surface_of_block(block)

    def insert(self, block: int) -> bool:
        """Insert `block`; returns whether it went in (physically possible now)."""
        if block in self.inserted or block not in self.task_blocks:
            return False
        if not self.insert_allowed(block):
            return False
        self.inserted.add(block)
        if self.held == block:
            self.held = None
        return True

    def apply(self, events: Iterable[WorkerEvent], t: float) -> AppliedEvents:
        """Let the worker's `events` at time `t` [s] act on the world (grasp, drop, insert)."""
        return apply_worker_events(self, events, t)

    @property
    def complete(self) -> bool:
        return self.task_blocks <= self.inserted
