"""Scripted workers and sensor faults for the closed-loop fail-safe tests (tests/sim).

`standing_keypoints()` is the default worker's pose at the start (9, 3) [m]; `sweep_worker`
scripts the free (left) hand sweeping toward a point and back; `FaultySimSensor` is the
simulated sensor with scripted faults on top: a whole-skeleton dropout over a time window
(the frames arrive with every keypoint NaN) and a ghost skeleton (a second, offset copy of
the worker) over another, while the episode log keeps the truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from proact.human.body import KEYPOINTS
from proact.perception.sources import RawFrame
from proact.sim.build import build_worker
from proact.sim.scenario import Scenario, vary
from proact.sim.system import SimSensor

FloatArray = NDArray[np.float64]
FPS = 30.0
L_SHOULDER, L_ELBOW, L_WRIST = (KEYPOINTS.index(k) for k in ("l_shoulder", "l_elbow", "l_wrist"))


def standing_keypoints() -> FloatArray:
    """(9, 3) [m] the default simulated worker's keypoints at the start of an episode."""
    worker, _ = build_worker(Scenario())
    return np.asarray(worker.reset(np.random.default_rng(0)).keypoints, dtype=np.float64)


def sweep_worker(
    rest: FloatArray,
    target: FloatArray,
    t_start: float,
    duration: float,
    total: float,
    step: float = 0.25,
) -> FloatArray:
    """(T, 9, 3) keypoints at `FPS`: `rest` held, then over `duration` [s] from `t_start`, on
    a minimum-jerk path, the whole body moving `step` [m] horizontally toward `target` while
    the left (free) hand reaches toward it (as far as the arm reaches: 98 % of upper arm +
    forearm from the shoulder); held there for 1 s, back over `duration`, then rest until
    `total` [s]. The segment lengths stay those of `rest` (a rigid step, the elbow bent
    toward its rest side), so the body-model gate accepts every frame."""
    n = round(total * FPS) + 1
    t = np.arange(n) / FPS
    sh, el, wr = rest[L_SHOULDER], rest[L_ELBOW], rest[L_WRIST]
    l1, l2 = float(np.linalg.norm(el - sh)), float(np.linalg.norm(wr - el))
    d = target - sh
    end = sh + d / float(np.linalg.norm(d)) * min(0.98 * (l1 + l2), float(np.linalg.norm(d)))

    def s_of(x: FloatArray) -> FloatArray:
        x = np.clip(x, 0.0, 1.0)
        return np.asarray(10 * x**3 - 15 * x**4 + 6 * x**5)

    s = s_of((t - t_start) / duration) - s_of((t - t_start - duration - 1.0) / duration)
    lean = np.array([target[0] - sh[0], target[1] - sh[1], 0.0])
    lean *= step / max(float(np.linalg.norm(lean)), 1e-9)
    out = np.repeat(rest[None], n, axis=0)
    for k in range(n):
        w = wr + s[k] * (end - wr)
        out[k] = rest + s[k] * lean
        out[k, L_WRIST] = w + s[k] * lean
        out[k, L_ELBOW] = _elbow(sh, w, l1, l2, el) + s[k] * lean
    return out


def _elbow(sh: FloatArray, w: FloatArray, l1: float, l2: float, rest_el: FloatArray) -> FloatArray:
    """The elbow (3,) with |elbow - sh| = l1, |w - elbow| = l2, bent toward `rest_el`'s side
    of the shoulder-wrist line (below it for a hanging arm)."""
    u = w - sh
    r = float(np.linalg.norm(u))
    u = u / r
    r = min(r, l1 + l2 - 1e-6)
    a = (l1**2 - l2**2 + r**2) / (2 * r)
    h = np.sqrt(max(l1**2 - a**2, 0.0))
    side = rest_el - sh - np.dot(rest_el - sh, u) * u
    if np.linalg.norm(side) < 1e-6:
        side = np.array([0.0, 0.0, -1.0]) - np.dot([0.0, 0.0, -1.0], u) * u
    side = side / np.linalg.norm(side)
    return np.asarray(sh + a * u + h * side)


def scripted_scenario(keypoints: FloatArray, folder: Path, **changes: object) -> Scenario:
    """A scripted-system scenario (surface 1 shown from t = 0) with `keypoints` as the worker."""
    path = folder / "worker.npy"
    np.save(path, keypoints)
    base = Scenario(
        name="failsafe_test",
        system="scripted",
        robot_script=[(0.0, 1)],
        robot_script_period=1000.0,
        time_limit=float(keypoints.shape[0] / FPS),
    )
    return vary(base, {"worker": {"model": "scripted", "file": path}, **changes})


class FaultySimSensor(SimSensor):
    """`SimSensor` with scripted faults: frames captured in `dropouts` windows [(t0, t1)] [s]
    carry only NaN keypoints; in `ghosts` windows [(t0, t1, offset (3,))] a second skeleton,
    the truth moved by offset, is in the frame too (listed first)."""

    def __init__(
        self,
        inner: SimSensor,
        dropouts: Sequence[tuple[float, float]] = (),
        ghosts: Sequence[tuple[float, float, FloatArray]] = (),
    ) -> None:
        super().__init__(inner.sensor)
        self.dropouts = list(dropouts)
        self.ghosts = list(ghosts)

    def observe(self, t, keypoints, objects, inserted, commands):  # type: ignore[no-untyped-def]
        before = len(self._frames)
        super().observe(t, keypoints, objects, inserted, commands)
        frames = self._frames[before:]
        for i, f in enumerate(frames):
            k = f.keypoints
            if any(a <= f.stamp < b for a, b in self.dropouts):
                k = np.full_like(k, np.nan)
            others: tuple[FloatArray, ...] = ()
            for a, b, off in self.ghosts:
                if a <= f.stamp < b:
                    others = (np.asarray(keypoints) + off,)
            if others:
                frames[i] = RawFrame(f.stamp, others[0], f.arrival, (k,))
            else:
                frames[i] = RawFrame(f.stamp, k, f.arrival)
        self._frames[before:] = frames
