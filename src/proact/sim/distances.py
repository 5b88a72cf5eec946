"""Robot-to-body-part distances over a whole episode at once (for logs and metrics).

The control loop needs distances at one instant (the safety filter computes its own); logs
need them at every tick. Rather than calling `proact.geometry.capsule_distance` once per tick,
`part_distances_batch` evaluates all ticks in one vectorised pass: the segment-segment closest
points by the clamped-parameter method (minimise |r + s d1 - t d2|^2 over [0, 1]^2: clamp the
unconstrained s, then the best t for it, then the best s for that t; Ericson, "Real-Time
Collision Detection", 5.1.9), surface distance = axis distance - r1 - r2. Tests check it
against `capsule_distance`.

`body_segments_batch` is `proact.human.body.BodyModel.segments` over many frames.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from proact.human.body import PARTS, BodyModel, keypoint_index

__all__ = ["body_segments_batch", "part_distances_batch"]

FloatArray = NDArray[np.float64]
_TINY = 1e-300


def body_segments_batch(
    body: BodyModel, keypoints: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Axis end points a, b (T, 8, 3) and radii (8,) of every part, for keypoints (T, 9, 3).

    Rows of parts that cannot be built (a keypoint missing) are NaN, as in `BodyModel.segments`.
    """
    k = np.asarray(keypoints, dtype=np.float64)
    T = k.shape[0]
    a = np.full((T, len(PARTS), 3), np.nan)
    b = np.full((T, len(PARTS), 3), np.nan)

    def kp(name: str) -> FloatArray:
        return k[:, keypoint_index(name)]

    nose, neck = kp("nose"), kp("neck")
    a[:, 0] = neck + body.head_axis_start * (nose - neck)
    b[:, 0] = nose
    a[:, 1], b[:, 1] = neck, kp("mid_hip")
    for row, side in ((2, "r"), (5, "l")):
        sh, el, wr = kp(f"{side}_shoulder"), kp(f"{side}_elbow"), kp(f"{side}_wrist")
        a[:, row], b[:, row] = sh, el
        a[:, row + 1], b[:, row + 1] = el, wr
        fore = wr - el
        n = np.linalg.norm(fore, axis=1, keepdims=True)
        ok = np.isfinite(n) & (n > 1e-9)
        direction = np.where(ok, fore / np.where(ok, n, 1.0), np.nan)
        a[:, row + 2] = wr
        b[:, row + 2] = wr + body.hand_length * body.scale * direction
    bad = ~(np.isfinite(a).all(axis=2) & np.isfinite(b).all(axis=2))
    a[bad] = np.nan
    b[bad] = np.nan
    r = np.array([body.radius(p) for p in PARTS])
    return a, b, r


def part_distances_batch(
    robot_ab: FloatArray, robot_r: FloatArray, a2: FloatArray, b2: FloatArray, r2: FloatArray
) -> FloatArray:
    """(T, m) smallest surface distance [m] from any robot capsule to each body capsule.

    robot_ab (T, n, 2, 3): robot capsule axes per tick, robot_r (n,); a2, b2 (T, m, 3) body
    capsule axes (NaN rows: absent, giving NaN), r2 (m,).
    """
    a1 = robot_ab[:, :, None, 0, :]  # (T, n, 1, 3)
    d1 = robot_ab[:, :, None, 1, :] - a1
    A2 = a2[:, None, :, :]  # (T, 1, m, 3)
    d2 = b2[:, None, :, :] - A2
    r = a1 - A2  # (T, n, m, 3)
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    bb = np.einsum("...i,...i->...", d1, d2)
    c = np.einsum("...i,...i->...", d1, r)
    f = np.einsum("...i,...i->...", d2, r)
    with np.errstate(invalid="ignore"):
        denom = np.maximum(a * e - bb * bb, _TINY)
        s = np.clip((bb * f - c * e) / denom, 0.0, 1.0)
        t = np.clip((bb * s + f) / np.maximum(e, _TINY), 0.0, 1.0)
        s = np.clip((bb * t - c) / np.maximum(a, _TINY), 0.0, 1.0)
        gap = r + s[..., None] * d1 - t[..., None] * d2
        axis = np.sqrt(np.einsum("...i,...i->...", gap, gap))
        dist = axis - robot_r[None, :, None] - r2[None, None, :]
        out = np.min(dist, axis=1)  # NaN propagates for absent parts
    return np.asarray(out)
