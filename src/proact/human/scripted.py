"""A worker that plays back keypoints: recorded or synthetic motion as a `Worker`.

`ScriptedWorker(keypoints, dt)` replays a (T, 9, 3) array [m] (world frame, order
`proact.human.body.KEYPOINTS`) sampled every `dt` [s], linearly interpolated between samples;
it causes no events (it does not do the task: scenarios with a scripted worker drive the robot
from a scripted surface sequence). `ScriptedWorker.from_file` reads `.npy` or 27-column text.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from proact.errors import BodyModelError, ConfigError
from proact.human.body import KEYPOINTS
from proact.human.scene import SceneView, WorkerStep

__all__ = ["ScriptedWorker"]


class ScriptedWorker:
    """Plays back a keypoint array (T, 9, 3) [m] sampled every `dt` [s]; no events, intention 0.

    Between samples the keypoints are interpolated linearly; after the last sample the last
    frame is held and `done` is True. NaN keypoints (missing) are passed through as they are.
    `intention` (T,) optionally gives ground-truth labels per sample.
    """

    def __init__(self, keypoints: ArrayLike, dt: float, intention: ArrayLike | None = None) -> None:
        k = np.asarray(keypoints, dtype=np.float64)
        if k.ndim != 3 or k.shape[1:] != (len(KEYPOINTS), 3) or k.shape[0] < 1:
            raise BodyModelError(
                f"ScriptedWorker: keypoints must have shape (T, {len(KEYPOINTS)}, 3), got {k.shape}"
            )
        if not (dt > 0 and math.isfinite(dt)):
            raise ConfigError(f"ScriptedWorker: dt must be positive, got {dt}")
        self._k = k
        self._dt = float(dt)
        lab = np.zeros(k.shape[0], dtype=np.int64) if intention is None else np.asarray(intention)
        if lab.shape != (k.shape[0],):
            raise BodyModelError(f"ScriptedWorker: intention must have shape ({k.shape[0]},)")
        self._lab = lab.astype(np.int64)
        self._t = 0.0

    @classmethod
    def from_file(cls, path: str, dt: float) -> ScriptedWorker:
        """Load a `.npy` array (T, 9, 3) or a text file with 27 columns per row."""

        p = Path(path)
        try:
            arr = np.load(p) if p.suffix == ".npy" else np.loadtxt(p, ndmin=2)
        except (OSError, ValueError) as exc:
            raise BodyModelError(f"{p}: cannot read keypoints ({exc})") from None
        if arr.ndim == 2:
            if arr.shape[1] != 3 * len(KEYPOINTS):
                raise BodyModelError(
                    f"{p}: expected {3 * len(KEYPOINTS)} columns, got {arr.shape[1]}"
                )
            arr = arr.reshape(-1, len(KEYPOINTS), 3)
        return cls(arr, dt)

    @property
    def duration(self) -> float:
        """Time [s] of the last sample."""
        return (self._k.shape[0] - 1) * self._dt

    def _at(self, t: float) -> WorkerStep:
        x = t / self._dt
        n = self._k.shape[0]
        if x >= n - 1:
            return WorkerStep(self._k[-1].copy(), int(self._lab[-1]), "scripted", done=True)
        i = math.floor(x)
        f = x - i
        k = self._k[i] if f == 0.0 else (1.0 - f) * self._k[i] + f * self._k[i + 1]
        lab = int(self._lab[i] if f < 0.5 else self._lab[i + 1])
        return WorkerStep(np.array(k, dtype=np.float64), lab, "scripted")

    def reset(self, rng: np.random.Generator) -> WorkerStep:
        self._t = 0.0
        return self._at(0.0)

    def step(self, view: SceneView, dt: float) -> WorkerStep:
        self._t += dt
        return self._at(self._t)
