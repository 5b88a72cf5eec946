"""The contract between the simulator and a worker model.

Each tick the simulator gives the worker a `SceneView` (what a person at the table can see)
and the worker returns a `WorkerStep`: its keypoints, its true intention (ground truth for
training, evaluation and the oracle system), its phase, and the events it caused.

Blocks are numbered 1..12; block i belongs to surface ceil(i / 3) (`proact.container`).
Intention labels: 0 = "other" (carrying, inserting, returning, idle, ...), i = reaching block i.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol, get_args, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from proact.errors import ProactError
from proact.geometry import Capsules

__all__ = [
    "OTHER",
    "EventKind",
    "SceneView",
    "Worker",
    "WorkerContractError",
    "WorkerEvent",
    "WorkerStep",
    "check_worker",
]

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


class WorkerContractError(ProactError, AssertionError):
    """A worker implementation breaks the `Worker` contract (raised by `check_worker`)."""


def check_worker(
    make: Callable[[], Worker],
    view_at: Callable[[float], SceneView],
    *,
    dt: float = 1.0 / 30.0,
    steps: int = 300,
    seed: int = 0,
    allow_missing: bool = False,
) -> list[WorkerStep]:
    """Run a fresh worker from `make()` twice for `steps` ticks and check the contract.

    `view_at(t)` gives the scene at time t [s] (it must not depend on the worker's output).
    Checks: every step has (9, 3) float keypoints, finite (or NaN rows only if
    `allow_missing`, never inf), an intention in 0..12 and a string phase; events are
    `WorkerEvent`s of a known kind timed within the tick; two runs with the same seed are
    identical bit for bit. Returns the first run's steps; raises `WorkerContractError`.
    """
    kinds = set(get_args(EventKind))

    def run() -> list[WorkerStep]:
        w = make()
        if not isinstance(w, Worker):
            raise WorkerContractError(f"{type(w).__name__} does not implement Worker")
        out = [w.reset(np.random.default_rng(seed))]
        for i in range(1, steps + 1):
            out.append(w.step(view_at(i * dt), dt))
        return out

    first, second = run(), run()
    name = type(make()).__name__
    for i, st in enumerate(first):
        where = f"{name} step {i}"
        k = np.asarray(st.keypoints)
        if k.shape != (9, 3) or k.dtype != np.float64:
            raise WorkerContractError(
                f"{where}: keypoints {k.shape} {k.dtype}, want (9, 3) float64"
            )
        rows_ok = np.isfinite(k).all(axis=1)
        rows_nan = np.isnan(k).all(axis=1)
        if not (rows_ok | (rows_nan & allow_missing)).all():
            raise WorkerContractError(f"{where}: non-finite keypoints {k.tolist()}")
        if not (isinstance(st.intention, int) and 0 <= st.intention <= 12):
            raise WorkerContractError(f"{where}: intention {st.intention!r} not in 0..12")
        if not isinstance(st.phase, str):
            raise WorkerContractError(f"{where}: phase {st.phase!r} is not a string")
        for e in st.events:
            if not isinstance(e, WorkerEvent) or e.kind not in kinds:
                raise WorkerContractError(f"{where}: bad event {e!r}")
            if not (i - 1) * dt - 1e-9 <= e.t <= i * dt + 1e-9:
                raise WorkerContractError(f"{where}: event {e!r} outside the tick")
    for i, (a, b) in enumerate(zip(first, second, strict=True)):
        same = (
            np.array_equal(a.keypoints, b.keypoints, equal_nan=True)
            and a.intention == b.intention
            and a.phase == b.phase
            and a.events == b.events
            and a.held_block == b.held_block
            and a.done == b.done
        )
        if not same:
            raise WorkerContractError(f"step {i}: the same seed gave a different step")
    return first
