"""The contract between the simulator and a worker model.

Each tick the simulator gives the worker a `SceneView` (what a person at the table can see)
and the worker returns a `WorkerStep`: its keypoints, its true intention (ground truth for
training, evaluation and the oracle system), its phase, and the events it caused.

Blocks are numbered 1..12; block i belongs to surface ceil(i / 3) (`proact.container`).
Intention labels: 0 = "other" (carrying, inserting, returning, idle, ...), i = reaching block i.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from proact.geometry import Capsules

__all__ = ["OTHER", "EventKind", "SceneView", "Worker", "WorkerEvent", "WorkerStep"]

FloatArray = NDArray[np.float64]
OTHER = 0  # intention label of anything that is not a reach toward a block

EventKind = Literal[
    "grasp",  # picked up `block`
    "insert",  # inserted `block` into its hole (the simulator checks it is allowed)
    "drop",  # put `block` back on the table (after a wrong pick or change of mind)
    "command",  # baseline only: asks the robot to show `surface`
    "reach_start",  # began reaching for `block`
    "change_mind",  # switched target mid-reach to `block`
    "touch_start",  # began reaching toward the robot with the free hand
    "touch_end",
]


@dataclass(frozen=True)
class WorkerEvent:
    kind: EventKind
    t: float  # [s]
    block: int | None = None
    surface: int | None = None


@dataclass(frozen=True)
class SceneView:
    """What the worker can see at time `t` [s] (world frame)."""

    t: float
    block_positions: FloatArray  # (12, 3) [m] blocks on the table; NaN rows: held or inserted
    hole_positions: FloatArray  # (12, 3) [m] each block's hole on the container, now
    surface_normals: FloatArray  # (4, 3) outward normals of surfaces 1..4, now
    facing_surface: int | None  # surface turned toward the worker, or None
    container_settled: bool  # the container has been still long enough to insert into
    robot_capsules: Capsules  # the robot (and container) as capsules, now
    inserted: frozenset[int] = frozenset()  # blocks already in the container
    robot_moving: bool = False


@dataclass(frozen=True)
class WorkerStep:
    """The worker's output for one tick."""

    keypoints: FloatArray  # (9, 3) [m] true keypoints, order `proact.human.body.KEYPOINTS`
    intention: int  # 0 = other, i = reaching block i (ground truth)
    phase: str  # "idle", "reach", "grasp", "carry", "wait", "insert", "return", "touch", ...
    events: tuple[WorkerEvent, ...] = field(default_factory=tuple)
    held_block: int | None = None
    done: bool = False  # all blocks inserted and the worker is back at rest


@runtime_checkable
class Worker(Protocol):
    """A generative model of a worker (simulated, scripted or recorded)."""

    def reset(self, rng: np.random.Generator) -> WorkerStep:
        """Start an episode; returns the first step (at rest)."""
        ...

    def step(self, view: SceneView, dt: float) -> WorkerStep:
        """Advance by `dt` [s] given what the worker sees now."""
        ...
