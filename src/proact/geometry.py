"""Capsules and exact, batched capsule-capsule distances.

A capsule is the set of points within `radius` of the segment [a, b]; a zero-length
segment is a sphere. Robot links and human body parts are both modelled this way
(Liu & Tomizuka, "Algorithmic safety measures for intelligent industrial co-robots").

`capsule_distance(A, B)` returns all n x m surface-to-surface distances (negative when two
capsules overlap) and the witness points on both surfaces, so that
``pa - pb == dist[..., None] * normal`` where `normal` points from B toward A.

The segment-segment closest points follow the classical clamped-parameter solution
(see Ericson, "Real-Time Collision Detection", sec. 5.1.9), vectorised over all pairs; it
is exact for parallel, crossing, touching and zero-length segments. It is proact's one copy
of that solver (`segment_closest_parameters`): the planner's trajectory distances and the
episode logs' distances call it too.

Cost: for the few-capsule sets of a control tick (about 9 x 8) the time goes into NumPy's
per-call overhead, not arithmetic, so the implementation minimises the number of array
operations: all dot products come from (n, 3) x (3, m) matrix products, the clamping needs no
branches (see `segment_closest_parameters`), buffers are reused in place, and the normal of
touching axes is only computed when some pair touches. Tests check it against coal and against
an exact rational-arithmetic reference (tests/geometry).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.errors import GeometryError

__all__ = [
    "CapsuleDistance",
    "Capsules",
    "capsule_distance",
    "capsule_distance_arrays",
    "closest_points_segments",
    "point_segment_distance",
    "segment_closest_parameters",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Capsules:
    """n capsules: segment end points `a`, `b` of shape (n, 3) [m], `radius` (n,) [m].

    `names` (optional) label each capsule, e.g. ``"head"`` or ``"forearm_link"``.
    Arrays are read-only views; build a new `Capsules` to change them.
    """

    a: FloatArray
    b: FloatArray
    radius: FloatArray
    names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=np.float64)
        b = np.asarray(self.b, dtype=np.float64)
        r = np.asarray(self.radius, dtype=np.float64)
        if a.ndim == 1 and a.shape == (3,):
            a, b, r = a[None], b.reshape(1, 3), r.reshape(1)
        if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape:
            raise GeometryError(
                f"Capsules: a and b must both have shape (n, 3); got {a.shape} and {b.shape}"
            )
        if r.shape != (a.shape[0],):
            raise GeometryError(f"Capsules: radius must have shape ({a.shape[0]},); got {r.shape}")
        if not (np.isfinite(a).all() and np.isfinite(b).all() and np.isfinite(r).all()):
            raise GeometryError("Capsules: end points and radii must be finite (no NaN/inf)")
        if r.size and r.min() < 0:
            raise GeometryError(f"Capsules: radii must be >= 0; got {r.tolist()}")
        if self.names is not None and len(self.names) != a.shape[0]:
            raise GeometryError(
                f"Capsules: {len(self.names)} names given for {a.shape[0]} capsules"
            )
        for arr in (a, b, r):
            arr.flags.writeable = False
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "radius", r)
        if self.names is not None:
            object.__setattr__(self, "names", tuple(self.names))

    def __len__(self) -> int:
        return int(self.a.shape[0])

    @classmethod
    def _trusted(
        cls, a: FloatArray, b: FloatArray, radius: FloatArray, names: tuple[str, ...] | None
    ) -> Capsules:
        """Capsules from arrays an internal producer guarantees (float64, a and b (n, 3),
        radius (n,), finite, radii >= 0, names a tuple of n or None), without re-checking them:
        for hot loops whose inputs were validated at the boundary. The arrays are made
        read-only, as by the checked constructor."""
        for arr in (a, b, radius):
            arr.flags.writeable = False
        caps = object.__new__(cls)
        object.__setattr__(caps, "a", a)
        object.__setattr__(caps, "b", b)
        object.__setattr__(caps, "radius", radius)
        object.__setattr__(caps, "names", names)
        return caps

    @classmethod
    def empty(cls) -> Capsules:
        """No capsules (shape (0, 3))."""
        z = np.zeros((0, 3))
        return cls(z, z.copy(), np.zeros(0), ())

    @classmethod
    def concatenate(cls, parts: Iterable[Capsules]) -> Capsules:
        """Join several capsule sets; names are kept when every part has them."""
        parts = list(parts)
        if not parts:
            return cls.empty()
        names: tuple[str, ...] | None = ()
        for p in parts:
            if p.names is None:
                names = None
                break
            names = (*names, *p.names)  # type: ignore[misc]
        return cls(
            np.concatenate([p.a for p in parts]),
            np.concatenate([p.b for p in parts]),
            np.concatenate([p.radius for p in parts]),
            names,
        )

    def subset(self, index: Sequence[int] | NDArray[np.intp] | NDArray[np.bool_]) -> Capsules:
        """The capsules at `index` (integer indices or a boolean mask)."""
        idx = np.asarray(index)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        elif idx.size == 0:  # np.asarray([]) is float64, which numpy refuses as an index
            idx = np.zeros(0, dtype=np.intp)
        names = None if self.names is None else tuple(self.names[i] for i in idx)
        # Rows of checked capsules are checked capsules: no re-validation (a per-tick call).
        return Capsules._trusted(self.a[idx], self.b[idx], self.radius[idx], names)

    def transformed(self, T: ArrayLike) -> Capsules:
        """The same capsules under the rigid transform `T` (4, 4)."""
        T = np.asarray(T, dtype=np.float64)
        R, p = T[:3, :3], T[:3, 3]
        return Capsules(self.a @ R.T + p, self.b @ R.T + p, self.radius, self.names)

    def index(self, name: str) -> int:
        """Position of the capsule called `name`."""
        if self.names is None or name not in self.names:
            raise GeometryError(f"Capsules: no capsule named {name!r}; have {self.names}")
        return self.names.index(name)


class CapsuleDistance(NamedTuple):
    """Result of `capsule_distance`: arrays over all pairs (i in A, j in B)."""

    dist: FloatArray  # (n, m) surface distance [m]; negative on overlap
    pa: FloatArray  # (n, m, 3) witness point on the surface of A[i]
    pb: FloatArray  # (n, m, 3) witness point on the surface of B[j]
    normal: FloatArray  # (n, m, 3) unit vector from B[j] toward A[i]
    sa: FloatArray  # (n, m) segment parameter in [0, 1] of the closest point on A[i]'s axis
    sb: FloatArray  # (n, m) same on B[j]


def closest_points_segments(
    a1: ArrayLike, d1: ArrayLike, a2: ArrayLike, d2: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Parameters (s, t) in [0, 1] of the closest points a1 + s d1 and a2 + t d2.

    All inputs broadcast to (..., 3); the outputs have the broadcast shape without the last
    axis. Degenerate segments (zero length) and parallel segments are handled exactly: for
    parallel segments one of the (many) closest pairs is returned.
    """
    a1, d1, a2, d2 = (np.asarray(x, dtype=np.float64) for x in (a1, d1, a2, d2))
    r = a1 - a2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    b = np.einsum("...i,...i->...", d1, d2)
    c = np.einsum("...i,...i->...", d1, r)
    f = np.einsum("...i,...i->...", d2, r)
    a, e, b, c, f = np.broadcast_arrays(a, e, b, c, f)
    shape = a.shape
    s, t = segment_closest_parameters(*(x.reshape(-1) for x in (a, e, b, c, f)))
    return s.reshape(shape), t.reshape(shape)


# Smallest positive divisor used in place of an exact zero (see `segment_closest_parameters`).
_TINY = 1e-300


def segment_closest_parameters(
    a: FloatArray, e: FloatArray, b: FloatArray, c: FloatArray, f: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Closest-point parameters (s, t) in [0, 1] of segments a1 + s d1 and a2 + t d2 from
    their dot products (Ericson, 5.1.9): the one segment-segment solver of proact.

    With r = a1 - a2: a = d1.d1, e = d2.d2, b = d1.d2, c = d1.r, f = d2.r. `b`, `c` and `f`
    have the pairs' shape (any, e.g. (n, m) or (n, nc, m)); `a` and `e` broadcast to it with
    ``a * e`` of that shape (e.g. (n, 1) and (m,)). Callers form the dot products in the
    batched way that suits their shapes (`closest_points_segments` from end points,
    `capsule_distance_arrays` by matrix products, `proact.planning.kinematics` per trajectory
    step, `proact.sim.distances` per tick) and share this.

    The squared axis distance |r + s d1 - t d2|^2 is a convex quadratic on [0, 1]^2. Its
    minimiser: s0 = the unconstrained optimum clamped to [0, 1]; t = the optimum for s0,
    clamped; s = the optimum for that t, clamped. (When t needs no clamping the last step
    returns s0 again.) This holds for any s0 when the segments are parallel, so a parallel or
    degenerate pair needs no branch: where a divisor is exactly zero, its numerator is exactly
    zero too (a = 0 means d1 = 0, hence b = c = 0; likewise for e), and dividing by `_TINY`
    gives 0. Zero-length segments (points) are thus exact, and near-parallel ones are stable.
    NaN inputs give NaN parameters.
    """
    denom = a * e
    denom -= b * b
    np.maximum(denom, _TINY, out=denom)
    s = b * f
    s -= c * e
    s /= denom
    np.maximum(s, 0.0, out=s)
    np.minimum(s, 1.0, out=s)
    t = b * s
    t += f
    t /= np.maximum(e, _TINY)
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    s = b * t
    s -= c
    s /= np.maximum(a, _TINY)
    np.maximum(s, 0.0, out=s)
    np.minimum(s, 1.0, out=s)
    return s, t


def _fallback_normal(d1: FloatArray, d2: FloatArray) -> FloatArray:
    """Unit vectors (k, 3) for pairs whose axes touch, perpendicular to both axes.

    `d1`, `d2` (k, 3) are the axis directions (either may be zero: a sphere). The vector is
    d1 x d2 when the axes are not parallel; otherwise it is perpendicular to whichever axis
    is a segment (d1 first); for two spheres it is +z. A witness point moved along it by the
    radius from a point of its axis therefore stays on that capsule's surface.
    """
    l1 = np.linalg.norm(d1, axis=-1, keepdims=True)
    l2 = np.linalg.norm(d2, axis=-1, keepdims=True)
    u1 = d1 / np.maximum(l1, _TINY)
    u2 = d2 / np.maximum(l2, _TINY)
    n = np.cross(u1, u2)
    n_len = np.linalg.norm(n, axis=-1, keepdims=True)
    ref = np.where(l1 > 0, u1, u2)  # unit, or zero for two spheres
    alt = np.cross(ref, np.array([0.0, 0.0, 1.0]))
    alt_len = np.linalg.norm(alt, axis=-1, keepdims=True)
    alt = np.where(alt_len > 0.5, alt, np.cross(ref, np.array([1.0, 0.0, 0.0])))
    alt_len = np.linalg.norm(alt, axis=-1, keepdims=True)
    z = np.broadcast_to(np.array([0.0, 0.0, 1.0]), n.shape)
    alt = np.where(alt_len > 0.5, alt / np.maximum(alt_len, _TINY), z)
    return np.where(n_len > 1e-9, n / np.maximum(n_len, _TINY), alt)


# Axis distances [m] at or below this count as touching axes: their normal is `_fallback_normal`.
_TOUCH = 1e-12


def capsule_distance_arrays(
    a1: FloatArray,
    b1: FloatArray,
    r1: FloatArray,
    a2: FloatArray,
    b2: FloatArray,
    r2: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """`capsule_distance` on raw arrays, for per-tick callers that skip building `Capsules`.

    The inputs are not validated (finite values, shapes): pass arrays that already are.

    a1, b1 (n, 3), r1 (n,); a2, b2 (m, 3), r2 (m,). Returns (dist, pa, pb, normal, s, t, p):
    `p` (n, m, 3) is the closest point on A's axis (``pa = p - r1 * normal``).
    All scalar products come from (n, 3) x (3, m) matrix products, so the only (n, m, 3)
    arrays formed are the points themselves.
    """
    d1 = b1 - a1
    d2 = b2 - a2
    a = np.vecdot(d1, d1)[:, None]  # (n, 1)
    e = np.vecdot(d2, d2)  # (m,)
    b = d1 @ d2.T  # (n, m)
    # c = d1.(a1 - a2), f = d2.(a1 - a2)
    c = d1 @ a2.T
    np.subtract(np.vecdot(d1, a1)[:, None], c, out=c)
    f = a1 @ d2.T
    f -= np.vecdot(d2, a2)
    s, t = segment_closest_parameters(a, e, b, c, f)
    p = s[:, :, None] * d1[:, None, :]
    p += a1[:, None, :]
    q = t[:, :, None] * d2
    q += a2
    diff = p - q
    axis_dist = np.sqrt(np.vecdot(diff, diff))
    touching = axis_dist <= _TOUCH
    if touching.any():
        normal = diff / np.where(touching, 1.0, axis_dist)[:, :, None]
        ii, jj = np.nonzero(touching)
        normal[ii, jj] = _fallback_normal(d1[ii], d2[jj])
    else:
        normal = diff
        normal /= axis_dist[:, :, None]
    ra = r1[:, None]
    dist = axis_dist - ra
    dist -= r2
    pa = ra[:, :, None] * normal
    np.subtract(p, pa, out=pa)
    pb = r2[:, None] * normal
    pb += q
    return dist, pa, pb, normal, s, t, p


def capsule_distance(A: Capsules, B: Capsules) -> CapsuleDistance:
    """All pairwise surface distances between capsules A (n) and B (m), with witness points.

    Returns a `CapsuleDistance` with ``dist`` (n, m) [m], negative on overlap; witness
    points ``pa``, ``pb`` (n, m, 3) on the two surfaces; the unit ``normal`` (n, m, 3) from
    B toward A, so that ``pa - pb == dist[..., None] * normal``; and the axis parameters
    ``sa``, ``sb`` (n, m). Where the two axes touch (distance 0) the normal is perpendicular
    to both axes (or to A's axis when they are parallel).
    """
    dist, pa, pb, normal, s, t, _ = capsule_distance_arrays(A.a, A.b, A.radius, B.a, B.b, B.radius)
    return CapsuleDistance(dist, pa, pb, normal, s, t)


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance from points p (..., 3) to segments [a, b] (..., 3), broadcast."""
    p = np.asarray(p, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    d = np.asarray(b, dtype=np.float64) - a
    dd = np.einsum("...i,...i->...", d, d)
    # Exact for any length: a zero-length segment has d = 0, so the numerator is 0 too.
    t = np.clip(np.einsum("...i,...i->...", p - a, d) / np.maximum(dd, _TINY), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * d), axis=-1)
