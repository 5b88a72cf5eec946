"""Property tests of capsule_distance (hypothesis): symmetry, rigid invariance, minimality."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from proact.geometry import Capsules, capsule_distance
from proact.geometry import point_segment_distance as psd

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
point = arrays(np.float64, 3, elements=coord)
radius = st.floats(0.0, 0.5, allow_nan=False)


@st.composite
def capsule_sets(draw: st.DrawFn, max_size: int = 4) -> Capsules:
    """1..max_size capsules; some are points, some parallel to or sharing an end with others."""
    n = draw(st.integers(1, max_size))
    a, b, r = [], [], []
    for _ in range(n):
        p = draw(point)
        kind = draw(st.sampled_from(["segment", "point", "parallel", "shared_end"]))
        if kind == "point" or not a:
            q = p.copy() if kind == "point" else draw(point)
        elif kind == "parallel":
            q = p + draw(st.floats(-1.5, 1.5)) * (b[-1] - a[-1])
        else:
            p = a[-1].copy()
            q = draw(point)
        a.append(p)
        b.append(q)
        r.append(draw(radius))
    return Capsules(np.array(a), np.array(b), np.array(r))


@st.composite
def rigid_transforms(draw: st.DrawFn) -> np.ndarray:
    quat = draw(arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda v: v @ v > 0.1))
    w, x, y, z = quat / np.linalg.norm(quat)
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = draw(point)
    return T


@settings(max_examples=200, deadline=None, derandomize=True)
@given(capsule_sets(), capsule_sets())
def test_distance_is_symmetric(A: Capsules, B: Capsules) -> None:
    """d(A, B) == d(B, A)^T, and the witness points swap roles."""
    ab, ba = capsule_distance(A, B), capsule_distance(B, A)
    np.testing.assert_allclose(ab.dist, ba.dist.T, atol=1e-12)
    # Witness points are unique unless the closest pair is not (parallel overlap); compare
    # their separation, which is unique.
    np.testing.assert_allclose(
        np.linalg.norm(ab.pa - ab.pb, axis=-1),
        np.linalg.norm(ba.pb - ba.pa, axis=-1).T,
        atol=1e-12,
    )


@settings(max_examples=200, deadline=None, derandomize=True)
@given(capsule_sets(), capsule_sets(), rigid_transforms())
def test_distance_is_invariant_under_rigid_motion(A: Capsules, B: Capsules, T: np.ndarray) -> None:
    """Moving both sets by the same rigid transform leaves every distance unchanged (1e-9)."""
    d0 = capsule_distance(A, B).dist
    d1 = capsule_distance(A.transformed(T), B.transformed(T)).dist
    np.testing.assert_allclose(d1, d0, atol=1e-9)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(capsule_sets(), capsule_sets())
def test_witness_points_are_on_the_surfaces(A: Capsules, B: Capsules) -> None:
    """Each witness point is exactly one radius from its own axis; pa - pb = dist * normal."""
    res = capsule_distance(A, B)
    for i in range(len(A)):
        for j in range(len(B)):
            assert abs(psd(res.pa[i, j], A.a[i], A.b[i]) - A.radius[i]) < 1e-9
            assert abs(psd(res.pb[i, j], B.a[j], B.b[j]) - B.radius[j]) < 1e-9
    np.testing.assert_allclose(res.pa - res.pb, res.dist[..., None] * res.normal, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(res.normal, axis=-1), 1.0, atol=1e-12)


def _sample_in(C: Capsules, i: int, rng: np.random.Generator, k: int) -> np.ndarray:
    """k points (k, 3) inside capsule i: an axis point plus up to one radius in any direction."""
    s = rng.uniform(0, 1, (k, 1))
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rad = C.radius[i] * rng.uniform(0, 1, (k, 1)) ** (1 / 3)
    return C.a[i] + s * (C.b[i] - C.a[i]) + rad * u


@settings(max_examples=100, deadline=None, derandomize=True)
@given(capsule_sets(3), capsule_sets(3), st.integers(0, 2**32 - 1))
def test_distance_is_a_lower_bound_over_sampled_points(A: Capsules, B: Capsules, seed: int) -> None:
    """dist <= |x - y| for any x in A[i], y in B[j] (it is the minimum), and where the capsules
    are apart the witness points realise it: |pa - pb| == dist."""
    rng = np.random.default_rng(seed)
    res = capsule_distance(A, B)
    for i in range(len(A)):
        X = _sample_in(A, i, rng, 60)
        for j in range(len(B)):
            Y = _sample_in(B, j, rng, 60)
            sampled = np.linalg.norm(X[:, None] - Y[None], axis=-1).min()
            assert res.dist[i, j] <= sampled + 1e-12
            if res.dist[i, j] > 0:
                assert (
                    np.linalg.norm(res.pa[i, j] - res.pb[i, j]) == np.float64(res.dist[i, j])
                    or abs(np.linalg.norm(res.pa[i, j] - res.pb[i, j]) - res.dist[i, j]) < 1e-12
                )
