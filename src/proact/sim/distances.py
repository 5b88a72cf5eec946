"""Robot-to-body-part distances over a whole episode at once (for logs and metrics).

The control loop needs distances at one instant (the safety filter computes its own); logs
need them at every tick. Rather than calling `proact.geometry.capsule_distance` once per tick,
`part_distances_batch` evaluates all ticks in one vectorised pass: the segment-segment closest
points by `proact.geometry.closest_points_segments` over (tick, robot capsule, body capsule),
surface distance = axis distance - r1 - r2. Tests check it against `capsule_distance`.

`body_segments_batch` is `proact.human.body.BodyModel.segments` over many frames.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from proact.geometry import closest_points_segments
from proact.human.body import PARTS, BodyModel, keypoint_index

__all__ = ["body_segments_batch", "part_distances_batch"]

FloatArray = NDArray[np.float64]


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
    with np.errstate(invalid="ignore"):
        s, t = closest_points_segments(a1, d1, A2, d2)  # (T, n, m)
        gap = (a1 - A2) + s[..., None] * d1 - t[..., None] * d2
        axis = np.sqrt(np.einsum("...i,...i->...", gap, gap))
        dist = axis - robot_r[None, :, None] - r2[None, None, :]
        out = np.min(dist, axis=1)  # NaN propagates for absent parts
    return np.asarray(out)
