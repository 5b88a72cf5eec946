"""The scene layout: where the worker stands, where the blocks lie, where the container is shown.

World frame (= the robot's `base_link`): z up, table top at z = 0, the robot base at the
origin, the worker across the table on +x facing -x. Every module that places something in
the scene takes its numbers from here: the simulated world (`proact.sim.world`), the
simulated worker (`proact.human.worker`), the idealised robot (`proact.sim.ideal`) and the
goal solver's nominal worker (`proact.planning.goals`).

- The worker stands with its mid-hip at (`STAND_X`, `STAND_Y`) [m]; a nominal 1.75 m worker
  at the 0.95 m bench has the mid-hip `NOMINAL_HIP_HEIGHT` and the shoulder joints
  `NOMINAL_SHOULDER_HEIGHT` above the table top, and looks at the container from
  `WORKER_VIEWPOINT` (the facing test of `proact.container`).
- Blocks 1..12 lie in 4 clusters on the worker's side of the table; cluster j holds the three
  blocks of surface j. The four cluster slots are at x = `SLOT_X`, y = `SLOT_Y`; the default
  layout puts cluster j in slot j (blocks at `BLOCK_OFFSETS` around the cluster centre, their
  centres `BLOCK_HEIGHT` above the table), a seeded one (`sample_block_layout`) permutes the
  clusters over the slots, jitters and turns them.
- The idealised robot shows the container with its centre at `PRESENTATION_CENTRE` [m].

`cluster_centres(source)` and `block_positions(source)` turn a configured layout (anything
shaped like `LayoutSource`, e.g. `proact.sim.scenario.LayoutConfig`) into positions.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from pydantic import field_validator

from proact.config import Config, config_from_mapping, read_yaml
from proact.container import N_BLOCKS, N_SURFACES, surface_of_block
from proact.errors import ScenarioError

__all__ = [
    "BLOCK_HEIGHT",
    "BLOCK_OFFSETS",
    "BLOCK_SIZE",
    "NOMINAL_HIP_HEIGHT",
    "NOMINAL_SHOULDER_HEIGHT",
    "PRESENTATION_CENTRE",
    "SLOT_X",
    "SLOT_Y",
    "STAND_X",
    "STAND_Y",
    "WORKER_VIEWPOINT",
    "LayoutSource",
    "block_positions",
    "cluster_centres",
    "sample_block_layout",
]

FloatArray = NDArray[np.float64]

# The worker.
STAND_X = 1.50  # [m] x of the worker's mid-hip (the population stands 0-0.1 m farther)
STAND_Y = 0.0  # [m] y of the worker's mid-hip
NOMINAL_HIP_HEIGHT = -0.02  # [m] mid-hip above the table top (1.75 m tall, 0.95 m bench)
NOMINAL_SHOULDER_HEIGHT = 0.47  # [m] shoulder joints above the table top (same worker)
WORKER_VIEWPOINT = np.array([STAND_X, STAND_Y, 0.45])  # [m] (3,) where the worker looks from
WORKER_VIEWPOINT.flags.writeable = False

# The blocks.
SLOT_X = 1.14  # [m] x of the cluster slots (on the worker's side of the table)
SLOT_Y = (-0.30, -0.10, 0.10, 0.30)  # [m] y of the four cluster slots
BLOCK_SIZE = 0.05  # [m] edge of a block
BLOCK_HEIGHT = 0.025  # [m] block centres lie this high above the table (half a block)
# [m] (3, 3) block k of a cluster (k = (i - 1) % 3) relative to the cluster centre (default layout)
BLOCK_OFFSETS = np.array([[0.0, -0.03, 0.0], [0.0, 0.03, 0.0], [-0.051, 0.0, 0.0]])
BLOCK_OFFSETS.flags.writeable = False

# The container as the idealised robot shows it (front face 0.1 m nearer the worker).
PRESENTATION_CENTRE = (0.65, 0.0, 0.35)  # [m]


class LayoutSource(Protocol):
    """A configured block layout: at most one of `seed`, `file`, `clusters` is given.

    `clusters`: 4 (x, y) cluster centres [m] (cluster j holds the blocks of surface j);
    `file`: a YAML file with a `clusters` key; `seed`: a `sample_block_layout` draw; none:
    the default layout (cluster j in slot j).
    """

    @property
    def seed(self) -> int | None: ...

    @property
    def file(self) -> Path | None: ...

    @property
    def clusters(self) -> Sequence[tuple[float, float]] | None: ...


class _ClusterFile(Config):
    """Schema of a layout file: just `clusters` (4 (x, y) centres [m])."""

    clusters: list[tuple[float, float]] | None = None

    @field_validator("clusters")
    @classmethod
    def _four(cls, v: list[tuple[float, float]] | None) -> list[tuple[float, float]] | None:
        if v is not None and len(v) != 4:
            raise ValueError(f"clusters needs 4 (x, y) centres, got {len(v)}")
        return v


def sample_block_layout(
    rng: np.random.Generator,
    *,
    x: float = SLOT_X,
    spacing: float = 0.06,
    block_height: float = BLOCK_SIZE,
) -> FloatArray:
    """(12, 3) block centres [m] on the table in 4 clusters; block i in cluster ceil(i / 3).

    The clusters are permuted over the slots (x = `x`, y = `SLOT_Y`), their centres jittered
    (sd 1.5 cm) and each turned at random; a cluster's 3 blocks lie on a triangle of side
    ~`spacing` [m] (jitter 5 mm), centres `block_height` / 2 above the table.
    """
    slots = np.array(SLOT_Y)
    order = rng.permutation(N_SURFACES)
    pos = np.empty((N_BLOCKS, 3))
    tri = spacing * np.array([[0.0, -0.5], [0.0, 0.5], [-0.85, 0.0]])
    for s in range(N_SURFACES):
        cx = x + rng.normal(0.0, 0.015)
        cy = slots[order[s]] + rng.normal(0.0, 0.015)
        rot = rng.uniform(0.0, 2 * np.pi)
        c, si = np.cos(rot), np.sin(rot)
        R = np.array([[c, -si], [si, c]])
        perm = rng.permutation(3)
        for k in range(3):
            dxy = R @ tri[perm[k]] + rng.normal(0.0, 0.005, 2)
            pos[3 * s + k] = (cx + dxy[0], cy + dxy[1], 0.5 * block_height)
    return pos


def cluster_centres(source: LayoutSource) -> FloatArray:
    """(4, 2) [m] centre (x, y) of the cluster of surface j (row j - 1)."""
    if source.clusters is not None:
        return np.asarray(source.clusters, dtype=np.float64)
    if source.file is not None:
        data = read_yaml(source.file)
        layout = config_from_mapping(data, _ClusterFile, source=str(source.file))
        if layout.clusters is None:
            raise ScenarioError(f"{source.file}: key 'clusters': required key is missing")
        return np.asarray(layout.clusters, dtype=np.float64)
    if source.seed is not None:
        pos = sample_block_layout(np.random.default_rng(source.seed))
        return np.stack([pos[3 * j : 3 * j + 3, :2].mean(axis=0) for j in range(4)])
    return np.array([[SLOT_X, y] for y in SLOT_Y])


def block_positions(source: LayoutSource) -> FloatArray:
    """(12, 3) [m] positions of blocks 1..12 on the table for a layout."""
    if source.seed is not None:
        return sample_block_layout(np.random.default_rng(source.seed))
    c = cluster_centres(source)
    pos = np.empty((N_BLOCKS, 3))
    for i in range(1, N_BLOCKS + 1):
        j = surface_of_block(i)
        pos[i - 1] = np.array([c[j - 1, 0], c[j - 1, 1], BLOCK_HEIGHT]) + BLOCK_OFFSETS[(i - 1) % 3]
    return pos
