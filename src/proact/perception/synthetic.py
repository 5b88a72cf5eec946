"""Synthetic ground-truth upper-body motion for testing and benchmarking perception.

Not a worker model (that is `proact.human.worker`): just plausible keypoint tracks with known
truth. Each wrist makes minimum-jerk reaches between random targets on the table in front of the
worker, with random durations and pauses; the elbow hangs between shoulder and wrist (upper arm
0.30 m, forearm 0.27 m, elbow dropped below the chord); the trunk sways slowly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from proact.human.body import KEYPOINTS, keypoint_index
from proact.trajectory import minimum_jerk

__all__ = ["synthetic_motion"]

FloatArray = NDArray[np.float64]
_K = {n: keypoint_index(n) for n in KEYPOINTS}


def _elbow(shoulder: FloatArray, wrist: FloatArray, side: float) -> FloatArray:
    """Elbow (T, 3) on the circle of the two-link arm, dropped down and out to the side."""
    l1, l2 = 0.30, 0.27
    d = wrist - shoulder
    dist = np.clip(np.linalg.norm(d, axis=1, keepdims=True), 1e-6, l1 + l2 - 1e-6)
    u = d / dist
    along = (dist**2 + l1**2 - l2**2) / (2 * dist)
    h = np.sqrt(np.maximum(l1**2 - along**2, 0.0))
    hint = np.array([0.0, 0.4 * side, -1.0])
    perp = hint - (u @ hint)[:, None] * u
    perp /= np.maximum(np.linalg.norm(perp, axis=1, keepdims=True), 1e-9)
    return np.asarray(shoulder + along * u + h * perp)


def synthetic_motion(
    rng: np.random.Generator,
    duration: float = 20.0,
    dt: float = 1.0 / 30.0,
    *,
    peak_speed: tuple[float, float] = (0.4, 1.6),
) -> tuple[FloatArray, FloatArray]:
    """Times (T,) [s] and true keypoints (T, 9, 3) [m] (world frame, worker on +x facing -x).

    Reaches of both wrists have peak speeds drawn uniformly in `peak_speed` [m/s].
    """
    t = np.arange(0.0, duration + 1e-9, dt)
    T = t.size
    kp = np.zeros((T, len(KEYPOINTS), 3))
    sway = 0.02 * np.sin(2 * np.pi * 0.2 * t + rng.uniform(0, 2 * np.pi))
    lean = 0.015 * np.sin(2 * np.pi * 0.13 * t + rng.uniform(0, 2 * np.pi))
    neck = np.column_stack([0.75 + lean, sway, np.full(T, 0.55)])
    kp[:, _K["neck"]] = neck
    kp[:, _K["nose"]] = neck + np.array([-0.08, 0.0, 0.16])
    kp[:, _K["mid_hip"]] = neck + np.array([0.02, 0.0, -0.50])
    for side, sign in (("r", 1.0), ("l", -1.0)):
        shoulder = neck + np.array([0.0, 0.18 * sign, -0.02])
        kp[:, _K[f"{side}_shoulder"]] = shoulder
        home = np.array([0.55, 0.22 * sign, 0.10])
        wrist = np.zeros((T, 3))
        i, pos = 0, home.copy()
        while i < T:
            pause = int(rng.uniform(0.1, 0.8) / dt)
            wrist[i : i + pause] = pos
            i += pause
            if i >= T:
                break
            target = np.array(
                [rng.uniform(0.40, 0.70), sign * rng.uniform(0.0, 0.40), rng.uniform(0.03, 0.30)]
            )
            dist = float(np.linalg.norm(target - pos))
            v_peak = rng.uniform(*peak_speed)
            dur = max(1.875 * dist / v_peak, 0.15)  # min-jerk peak speed = 1.875 D / T
            n = max(int(np.ceil(dur / dt)), 1)
            s = minimum_jerk(np.arange(1, n + 1, dtype=np.float64) * (dt / dur))[0]
            seg = pos + s[:, None] * (target - pos)
            m = min(n, T - i)
            wrist[i : i + m] = seg[:m]
            i += m
            pos = target
        kp[:, _K[f"{side}_wrist"]] = wrist
        kp[:, _K[f"{side}_elbow"]] = _elbow(shoulder, wrist, sign)
    return t, kp
