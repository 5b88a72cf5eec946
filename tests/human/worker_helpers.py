"""Shared fixtures for the worker tests: static scenes and small episode helpers."""

from __future__ import annotations

import numpy as np

from proact.container import N_BLOCKS, surface_of_block
from proact.geometry import Capsules
from proact.human.scene import SceneView, WorkerStep
from proact.layout import sample_block_layout
from proact.sim.ideal import IdealRobot

LAYOUT = sample_block_layout(np.random.default_rng(7))
DT = 1.0 / 30.0


def static_view(
    t: float,
    facing: int | None,
    settled: bool,
    *,
    blocks: np.ndarray | None = None,
    inserted: frozenset[int] = frozenset(),
) -> SceneView:
    """The idealised container held still showing `facing` (or turned away when None)."""
    bot = IdealRobot()
    if facing is not None:
        bot.command(-100.0, facing)
    v = bot.view(0.0, LAYOUT if blocks is None else blocks, inserted, np.array([1.5, 0.0, 0.5]))
    return SceneView(
        t=t,
        block_positions=v.block_positions,
        hole_positions=v.hole_positions,
        surface_normals=v.surface_normals,
        facing_surface=facing,
        container_settled=settled,
        robot_capsules=v.robot_capsules,
        inserted=inserted,
        robot_moving=not settled,
    )


def mirror_view(v: SceneView) -> SceneView:
    """The scene reflected in the x-z plane (y -> -y)."""

    def m(p: np.ndarray) -> np.ndarray:
        q = np.array(p, dtype=np.float64, copy=True)
        q[..., 1] *= -1.0
        return q

    c = v.robot_capsules
    return SceneView(
        t=v.t,
        block_positions=m(v.block_positions),
        hole_positions=m(v.hole_positions),
        surface_normals=m(v.surface_normals),
        facing_surface=v.facing_surface,
        container_settled=v.container_settled,
        robot_capsules=Capsules(m(c.a), m(c.b), c.radius, c.names),
        inserted=v.inserted,
        robot_moving=v.robot_moving,
    )


def events(steps: list[WorkerStep]) -> list[tuple[float, str, int | None, int | None]]:
    return [(e.t, e.kind, e.block, e.surface) for s in steps for e in s.events]


def inserted_blocks(steps: list[WorkerStep]) -> list[int]:
    return [b for _, k, b, _ in events(steps) if k == "insert" and b is not None]


def surfaces_contiguous(blocks: list[int]) -> bool:
    """Each surface's blocks form one run (one surface at a time)."""
    seen: list[int] = []
    for b in blocks:
        s = surface_of_block(b)
        if not seen or seen[-1] != s:
            if s in seen:
                return False
            seen.append(s)
    return True


ALL_BLOCKS = tuple(range(1, N_BLOCKS + 1))
