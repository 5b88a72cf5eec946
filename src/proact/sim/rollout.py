"""The one loop that steps a worker in a world: advance time, look, act, apply the events.

Both the full simulation (`proact.sim.episode.run_episode`, a `World` with the robot system
in it) and the worker-only rollout against an idealised robot (`standalone_rollout`) step
their worker through `rollout`; the caller does its robot side in the loop body and breaks
when it is done::

    for tick in rollout(world, worker, dt, range(n_steps)):
        ...  # the robot acts on tick.step, tick.applied

Tick k happens at time k * dt exactly (no accumulated rounding).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Protocol

from proact.human.scene import SceneView, Worker, WorkerEvent, WorkerStep
from proact.sim.world import AppliedEvents

__all__ = ["RolloutTick", "WorldLike", "rollout"]


class WorldLike(Protocol):
    """What a worker's world offers the loop (`proact.sim.world.World` has this shape)."""

    def advance_to(self, t: float) -> None:
        """Make `t` [s] the world's present (the one place where a world's clock is set)."""
        ...

    def view(self) -> SceneView: ...

    def apply(self, events: Iterable[WorkerEvent], t: float) -> AppliedEvents: ...


@dataclass(frozen=True)
class RolloutTick:
    """One tick of the loop: index `k`, time `t` [s], the worker's view, step and its effects."""

    k: int
    t: float  # [s]
    view: SceneView
    step: WorkerStep
    applied: AppliedEvents


def rollout(
    world: WorldLike, worker: Worker, dt: float, ticks: Iterable[int]
) -> Iterator[RolloutTick]:
    """Step `worker` in `world` at ticks `k` of `ticks` (time k * dt [s]); yields each tick."""
    for k in ticks:
        t = k * dt
        world.advance_to(t)
        view = world.view()
        step = worker.step(view, dt)
        yield RolloutTick(k, t, view, step, world.apply(step.events, t))
