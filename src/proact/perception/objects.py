"""Object perception: YOLO-style detections of blocks and the container, and insertion events.

`ObjectDetector(config, rng).detect(t, block_positions, container_position)` returns what a
2-D detector plus depth would give each frame: per visible object a `Detection` (label, noisy
3-D position, confidence), with misses (a visible object not reported), occasional false
positives (a spurious "block" somewhere on the table) and confidences drawn so that true
detections tend to score higher than false ones.

`InsertionDetector(config, rng).observe(t, events, remaining)` turns the true "insert" events
into the detected ones the progress tracker sees (`proact.task.ProgressTracker.update` reads
`.kind == "insert"` and `.block`): each true insertion is missed with probability `p_miss`,
reported after `delay` [s] otherwise, and false alarms (a block that was not inserted) arrive as
a Poisson process of rate `false_rate` [1/s], naming a block uniformly among `remaining`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from proact.config import Config
from proact.errors import PerceptionError
from proact.human.scene import WorkerEvent

__all__ = [
    "Detection",
    "DetectorConfig",
    "InsertionConfig",
    "InsertionDetection",
    "InsertionDetector",
    "ObjectDetector",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Detection:
    """One detected object: `label` ("block_<i>" or "container"), `position` (3,) [m] world."""

    label: str
    position: FloatArray
    confidence: float
    stamp: float  # [s] capture time
    true_positive: bool = True  # ground truth, for evaluation only

    @property
    def block(self) -> int | None:
        """The block number of a block detection, else None."""
        return int(self.label.split("_")[1]) if self.label.startswith("block_") else None


class DetectorConfig(Config):
    """Noise and error rates of the object detector (per frame)."""

    noise_std: float = Field(0.01, ge=0.0)  # [m] per axis
    container_noise_std: float = Field(0.01, ge=0.0)  # [m] per axis
    p_miss: float = Field(0.05, ge=0.0, le=1.0)  # a visible object is not reported
    false_per_frame: float = Field(0.02, ge=0.0)  # mean spurious detections per frame
    table_x: tuple[float, float] = (0.3, 0.7)  # [m] where spurious detections appear
    table_y: tuple[float, float] = (-0.5, 0.5)  # [m]
    n_blocks: int = Field(12, ge=1)


@dataclass
class ObjectDetector:
    """Noisy, imperfect detections of blocks and the container; all draws from `rng`."""

    config: DetectorConfig
    rng: np.random.Generator

    def detect(
        self, t: float, block_positions: ArrayLike, container_position: ArrayLike | None = None
    ) -> list[Detection]:
        """Detections at time `t` [s] of the blocks (n_blocks, 3) [m] (NaN rows: not visible,
        e.g. held or inserted) and of the container (3,) (None: not visible)."""
        c, rng = self.config, self.rng
        blocks = np.asarray(block_positions, dtype=np.float64)
        if blocks.shape != (c.n_blocks, 3):
            raise PerceptionError(
                f"ObjectDetector: block_positions must be ({c.n_blocks}, 3), got {blocks.shape}"
            )
        out: list[Detection] = []
        visible = np.isfinite(blocks).all(axis=1)
        hit = rng.random(c.n_blocks) >= c.p_miss
        noise = rng.normal(0.0, 1.0, (c.n_blocks, 3)) * c.noise_std
        conf = rng.beta(8.0, 2.0, c.n_blocks)
        for i in np.flatnonzero(visible & hit):
            out.append(Detection(f"block_{i + 1}", blocks[i] + noise[i], float(conf[i]), t))
        if container_position is not None:
            p = np.asarray(container_position, dtype=np.float64).reshape(3)
            if np.isfinite(p).all() and rng.random() >= c.p_miss:
                n = rng.normal(0.0, c.container_noise_std, 3)
                out.append(Detection("container", p + n, float(rng.beta(8.0, 2.0)), t))
        for _ in range(int(rng.poisson(c.false_per_frame))):
            pos = np.array([rng.uniform(*c.table_x), rng.uniform(*c.table_y), 0.02])
            label = f"block_{int(rng.integers(1, c.n_blocks + 1))}"
            out.append(Detection(label, pos, float(rng.beta(2.0, 5.0)), t, False))
        return out


@dataclass(frozen=True)
class InsertionDetection:
    """A detected "block inserted" event (duck-types `WorkerEvent` for the progress tracker)."""

    t: float  # [s] when the detection is reported
    block: int
    true_event: bool  # ground truth: False for a false alarm (evaluation only)
    kind: Literal["insert"] = "insert"


class InsertionConfig(Config):
    """Error model of the block-inserted event detector."""

    p_miss: float = Field(0.05, ge=0.0, le=1.0)  # a true insertion is never reported
    false_rate: float = Field(0.005, ge=0.0)  # [1/s] false alarms (Poisson)
    delay: float = Field(0.3, ge=0.0)  # [s] from the insertion to its report


@dataclass
class InsertionDetector:
    """True insert events in, detected insert events (with misses and false alarms) out."""

    config: InsertionConfig
    rng: np.random.Generator
    _pending: list[InsertionDetection] = field(default_factory=list)
    _t_last: float | None = None

    def observe(
        self, t: float, events: Iterable[WorkerEvent], remaining: Sequence[int]
    ) -> list[InsertionDetection]:
        """Detections reported by time `t` [s].

        `events`: the worker's events since the last call (only kind "insert" is used);
        `remaining`: blocks not yet inserted (false alarms name one of them).
        """
        c, rng = self.config, self.rng
        for ev in events:
            if ev.kind != "insert" or ev.block is None:
                continue
            if rng.random() >= c.p_miss:
                self._pending.append(InsertionDetection(ev.t + c.delay, ev.block, True))
        dt = 0.0 if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        n_false = int(rng.poisson(c.false_rate * dt)) if dt > 0 else 0
        if n_false and len(remaining):
            for tf in np.sort(rng.uniform(t - dt, t, n_false)):
                block = int(remaining[int(rng.integers(len(remaining)))])
                self._pending.append(InsertionDetection(float(tf), block, False))
        due = sorted((d for d in self._pending if d.t <= t + 1e-12), key=lambda d: d.t)
        self._pending = [d for d in self._pending if d.t > t + 1e-12]
        return due
