"""Random capsule pairs for the distance tests, with every degenerate configuration.

Each generator takes an `np.random.Generator` and returns one pair as plain arrays
``(a1, b1, r1, a2, b2, r2)``: segment end points (3,) [m] and radii [m].
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Pair = tuple[
    NDArray[np.float64], NDArray[np.float64], float, NDArray[np.float64], NDArray[np.float64], float
]


def _unit(rng: np.random.Generator) -> NDArray[np.float64]:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _perp(rng: np.random.Generator, d: NDArray[np.float64]) -> NDArray[np.float64]:
    """A unit vector perpendicular to `d`."""
    v = np.cross(d, _unit(rng))
    return v / np.linalg.norm(v)


def _radii(rng: np.random.Generator) -> tuple[float, float]:
    return float(rng.uniform(0.0, 0.3)), float(rng.uniform(0.0, 0.3))


def general(rng: np.random.Generator) -> Pair:
    a1, b1, a2, b2 = rng.uniform(-1, 1, size=(4, 3))
    r1, r2 = _radii(rng)
    return a1, b1, r1, a2, b2, r2


def parallel(rng: np.random.Generator) -> Pair:
    """Parallel axes, same direction, random offset and overlap along the axis."""
    d = _unit(rng)
    a1 = rng.uniform(-1, 1, 3)
    a2 = a1 + rng.uniform(-1, 1) * d + rng.uniform(0, 0.8) * _perp(rng, d)
    r1, r2 = _radii(rng)
    return a1, a1 + rng.uniform(0.1, 1) * d, r1, a2, a2 + rng.uniform(0.1, 1) * d, r2


def antiparallel(rng: np.random.Generator) -> Pair:
    a1, b1, r1, a2, b2, r2 = parallel(rng)
    return a1, b1, r1, b2, a2, r2


def collinear(rng: np.random.Generator) -> Pair:
    """Both axes on one line: overlapping, touching end to end, or apart."""
    d = _unit(rng)
    o = rng.uniform(-1, 1, 3)
    t = np.sort(rng.uniform(-1, 1, 4)) if rng.random() < 0.5 else rng.uniform(-1, 1, 4)
    r1, r2 = _radii(rng)
    return o + t[0] * d, o + t[1] * d, r1, o + t[2] * d, o + t[3] * d, r2


def crossing(rng: np.random.Generator) -> Pair:
    """Axes that intersect at a point inside both segments (axis distance 0)."""
    x = rng.uniform(-1, 1, 3)
    d1, d2 = _unit(rng), _unit(rng)
    s, t = rng.uniform(0.05, 0.95, 2)
    l1, l2 = rng.uniform(0.1, 1, 2)
    r1, r2 = _radii(rng)
    return x - s * l1 * d1, x + (1 - s) * l1 * d1, r1, x - t * l2 * d2, x + (1 - t) * l2 * d2, r2


def touching(rng: np.random.Generator) -> Pair:
    """Surfaces that just touch: axis distance exactly r1 + r2 between interior points."""
    d1 = _unit(rng)
    n = _perp(rng, d1)
    d2 = np.cross(n, d1) * np.cos(rng.uniform(0, np.pi)) + d1 * np.sin(rng.uniform(0, np.pi))
    d2 = d2 - (d2 @ n) * n
    d2 /= np.linalg.norm(d2)
    r1, r2 = _radii(rng)
    x = rng.uniform(-1, 1, 3)
    y = x + (r1 + r2) * n
    return x - 0.3 * d1, x + 0.4 * d1, r1, y - 0.5 * d2, y + 0.2 * d2, r2


def sphere_segment(rng: np.random.Generator) -> Pair:
    """A zero-length segment (a sphere) against a segment, either way round."""
    a1, b1, a2, _ = rng.uniform(-1, 1, size=(4, 3))
    r1, r2 = _radii(rng)
    if rng.random() < 0.5:
        return a1, b1, r1, a2, a2.copy(), r2
    return a2, a2.copy(), r2, a1, b1, r1


def spheres(rng: np.random.Generator) -> Pair:
    """Two zero-length segments, sometimes at the same centre."""
    a1 = rng.uniform(-1, 1, 3)
    a2 = a1.copy() if rng.random() < 0.2 else rng.uniform(-1, 1, 3)
    r1, r2 = _radii(rng)
    return a1, a1.copy(), r1, a2, a2.copy(), r2


def nested(rng: np.random.Generator) -> Pair:
    """A small capsule entirely inside a large one."""
    a1, b1 = rng.uniform(-1, 1, size=(2, 3))
    r1 = float(rng.uniform(0.3, 0.6))
    c = a1 + rng.uniform(0, 1) * (b1 - a1)
    d = _unit(rng)
    r2 = float(rng.uniform(0.0, 0.1))
    return a1, b1, r1, c, c + rng.uniform(0, 0.15) * d, r2


def near_parallel(rng: np.random.Generator) -> Pair:
    """Axes at a tiny angle (1e-9 to 1e-3 rad): the ill-conditioned case."""
    a1, b1, r1, a2, b2, r2 = parallel(rng)
    d = b2 - a2
    angle = 10.0 ** rng.uniform(-9, -3)
    k = _perp(rng, d)
    # Rotate d by `angle` about k (Rodrigues, k perpendicular to d).
    d_rot = d * np.cos(angle) + np.cross(k, d) * np.sin(angle)
    return a1, b1, r1, a2, a2 + d_rot, r2


def endpoint_t(rng: np.random.Generator) -> Pair:
    """A T configuration: the closest point of one segment is an end point."""
    d1 = _unit(rng)
    a1 = rng.uniform(-1, 1, 3)
    b1 = a1 + rng.uniform(0.2, 1) * d1
    n = _perp(rng, d1)
    foot = a1 + rng.uniform(-0.3, 1.3) * (b1 - a1)
    a2 = foot + rng.uniform(0.0, 0.6) * n
    r1, r2 = _radii(rng)
    return a1, b1, r1, a2, a2 + rng.uniform(0.1, 1) * n, r2


GENERATORS: dict[str, Callable[[np.random.Generator], Pair]] = {
    "general": general,
    "parallel": parallel,
    "antiparallel": antiparallel,
    "collinear": collinear,
    "crossing": crossing,
    "touching": touching,
    "sphere_segment": sphere_segment,
    "spheres": spheres,
    "nested": nested,
    "near_parallel": near_parallel,
    "endpoint_t": endpoint_t,
}


def pairs(kind: str, count: int, seed: int) -> list[Pair]:
    rng = np.random.default_rng(seed)
    return [GENERATORS[kind](rng) for _ in range(count)]
