"""capsule_distance against coal and an exact rational reference, on every degenerate case."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from proact.geometry import (
    Capsules,
    capsule_distance,
    closest_points_segments,
    segment_closest_parameters,
)
from proact.geometry import point_segment_distance as psd
from tests.geometry.cases import GENERATORS, Pair, pairs

coal = pytest.importorskip("coal", reason="coal ships with pinocchio (pin); needed as reference")

KINDS = sorted(GENERATORS)
N_PER_KIND = 400  # 11 kinds -> 4400 pairs against coal


def _coal_capsule(a: np.ndarray, b: np.ndarray, r: float) -> tuple[object, object]:
    """coal.Capsule(radius, length) lies along its local z, centred on the origin."""
    d = b - a
    length = float(np.linalg.norm(d))
    z = d / length if length > 0 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return coal.Capsule(r, length), coal.Transform3s(R, (a + b) / 2)


def _coal_distance(pair: Pair) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    a1, b1, r1, a2, b2, r2 = pair
    s1, T1 = _coal_capsule(a1, b1, r1)
    s2, T2 = _coal_capsule(a2, b2, r2)
    res = coal.DistanceResult()
    d = coal.distance(s1, T1, s2, T2, coal.DistanceRequest(), res)
    return float(d), res.getNearestPoint1(), res.getNearestPoint2(), np.asarray(res.normal)


def _ours(pair: Pair):  # type: ignore[no-untyped-def]
    a1, b1, r1, a2, b2, r2 = pair
    A = Capsules(a1[None], b1[None], np.array([r1]))
    B = Capsules(a2[None], b2[None], np.array([r2]))
    return capsule_distance(A, B)


def test_coal_capsule_convention() -> None:
    """coal.Capsule(radius, length) is centred, along z, with full length `length`; coal's
    capsule-capsule distance is signed (negative on overlap), as ours is."""
    cap = coal.Capsule(0.1, 1.0)
    assert cap.halfLength == pytest.approx(0.5)
    I = coal.Transform3s()
    up = coal.Transform3s(np.eye(3), np.array([0.0, 0.0, 1.5]))
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    # End caps: 0.5 + 0.1 below z=1.5-0.6 ... the gap between caps is 1.5 - 1.0 - 0.2 = 0.3.
    assert coal.distance(cap, I, cap, up, req, res) == pytest.approx(0.3)
    side = coal.Transform3s(np.eye(3), np.array([0.15, 0.0, 0.0]))
    assert coal.distance(cap, I, cap, side, req, coal.DistanceResult()) == pytest.approx(-0.05)


@pytest.mark.parametrize("kind", KINDS)
def test_distance_matches_coal(kind: str) -> None:
    """On 400 pairs of each kind (parallel, anti-parallel, collinear, crossing, touching,
    spheres, nested, near-parallel, T, general) the distance equals coal's to 1e-9, signed
    on overlap; where the axes are apart, the witness points match coal's to 1e-7 unless the
    closest pair is not unique (parallel overlap).

    Exception: at axis angles of 1e-9..1e-3 rad coal itself is off by up to ~2e-7 m (its
    capsule-capsule routine is ill-conditioned there; ours matches the exact rational
    reference to 1e-15 on the same pairs, see the next test), so there the bound is 1e-6.
    """
    tol = 1e-6 if kind == "near_parallel" else 1e-9
    for pair in pairs(kind, N_PER_KIND, seed=KINDS.index(kind)):
        res = _ours(pair)
        d_coal, p1, p2, _ = _coal_distance(pair)
        assert res.dist[0, 0] == pytest.approx(d_coal, abs=tol), pair
        unique = kind in ("general", "endpoint_t", "sphere_segment", "spheres")
        if unique and res.dist[0, 0] > 1e-6:
            np.testing.assert_allclose(res.pa[0, 0], p1, atol=1e-7)
            np.testing.assert_allclose(res.pb[0, 0], p2, atol=1e-7)


def _exact_sq_axis_distance(pair: Pair) -> Fraction:
    """min over [0,1]^2 of |a1 + s d1 - a2 - t d2|^2 in exact rational arithmetic.

    Candidates: the interior stationary point (when inside) and the optimum on each of the four
    edges of the parameter square; the minimum of a convex quadratic is among them.
    """
    a1, b1, _, a2, b2, _ = pair
    A1 = [Fraction(float(x)) for x in a1]
    A2 = [Fraction(float(x)) for x in a2]
    D1 = [Fraction(float(y)) - x for x, y in zip(A1, [Fraction(float(v)) for v in b1], strict=True)]
    D2 = [Fraction(float(y)) - x for x, y in zip(A2, [Fraction(float(v)) for v in b2], strict=True)]
    R = [x - y for x, y in zip(A1, A2, strict=True)]

    def dot(u: list[Fraction], v: list[Fraction]) -> Fraction:
        return sum((x * y for x, y in zip(u, v, strict=True)), Fraction(0))

    a, e, b, c, f = dot(D1, D1), dot(D2, D2), dot(D1, D2), dot(D1, R), dot(D2, R)

    def clamp(x: Fraction) -> Fraction:
        return min(max(x, Fraction(0)), Fraction(1))

    def F(s: Fraction, t: Fraction) -> Fraction:
        v = [r + s * u - t * w for r, u, w in zip(R, D1, D2, strict=True)]
        return dot(v, v)

    cands = []
    for s in (Fraction(0), Fraction(1)):
        cands.append((s, clamp((b * s + f) / e) if e else Fraction(0)))
    for t in (Fraction(0), Fraction(1)):
        cands.append((clamp((b * t - c) / a) if a else Fraction(0), t))
    den = a * e - b * b
    if den > 0:
        s, t = (b * f - c * e) / den, (a * f - b * c) / den
        if 0 <= s <= 1 and 0 <= t <= 1:
            cands.append((s, t))
    return min(F(s, t) for s, t in cands)


@pytest.mark.parametrize("kind", KINDS)
def test_distance_matches_exact_rational_reference(kind: str) -> None:
    """Against the exact minimum (rational arithmetic, then one rounding), to 1e-12 m."""
    count = 400 if kind == "near_parallel" else 40
    for pair in pairs(kind, count, seed=100 + KINDS.index(kind)):
        exact = float(np.sqrt(float(_exact_sq_axis_distance(pair)))) - pair[2] - pair[5]
        assert _ours(pair).dist[0, 0] == pytest.approx(exact, abs=1e-12), pair


@pytest.mark.parametrize("kind", KINDS)
def test_witness_points_lie_on_the_surfaces(kind: str) -> None:
    """pa is at distance r1 from A's axis, pb at r2 from B's axis, pa - pb = dist * normal,
    the normal is a unit vector, and |pa - pb| = |dist|."""
    for pair in pairs(kind, 200, seed=200 + KINDS.index(kind)):
        a1, b1, r1, a2, b2, r2 = pair
        res = _ours(pair)
        pa, pb, n, d = res.pa[0, 0], res.pb[0, 0], res.normal[0, 0], res.dist[0, 0]
        assert psd(pa, a1, b1) == pytest.approx(r1, abs=1e-9)
        assert psd(pb, a2, b2) == pytest.approx(r2, abs=1e-9)
        np.testing.assert_allclose(pa - pb, d * n, atol=1e-12)
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        assert np.linalg.norm(pa - pb) == pytest.approx(abs(d), abs=1e-12)
        assert 0.0 <= res.sa[0, 0] <= 1.0 and 0.0 <= res.sb[0, 0] <= 1.0


def test_crossing_axes_give_minus_the_radii_and_a_normal_to_both_axes() -> None:
    """Axes that cross: dist = -(r1 + r2) and the normal is perpendicular to both axes."""
    A = Capsules(np.array([[-1.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([0.1]))
    B = Capsules(np.array([[0.0, -1, 0]]), np.array([[0.0, 1, 0]]), np.array([0.2]))
    res = capsule_distance(A, B)
    assert res.dist[0, 0] == pytest.approx(-0.3, abs=1e-15)
    assert abs(res.normal[0, 0, 2]) == pytest.approx(1.0)
    np.testing.assert_allclose(res.pa[0, 0] - res.pb[0, 0], -0.3 * res.normal[0, 0], atol=1e-15)


def test_coincident_spheres_and_collinear_overlap_have_a_unit_normal() -> None:
    """Touching axes with no defined direction (same centre; collinear overlap) still give a
    finite unit normal perpendicular to the axis, never NaN."""
    z = np.zeros((1, 3))
    A = Capsules(np.vstack([z, [[0.0, 0, 0]]]), np.vstack([z, [[1.0, 0, 0]]]), np.array([0.1, 0.1]))
    B = Capsules(np.vstack([z, [[0.5, 0, 0]]]), np.vstack([z, [[2.0, 0, 0]]]), np.array([0.2, 0.2]))
    res = capsule_distance(A, B)
    assert np.isfinite(res.normal).all() and np.isfinite(res.pa).all()
    np.testing.assert_allclose(np.linalg.norm(res.normal, axis=-1), 1.0)
    assert res.normal[1, 1] @ np.array([1.0, 0, 0]) == pytest.approx(0.0)
    np.testing.assert_allclose(res.dist, [[-0.3, 0.5 - 0.3], [-0.3 + 0.0, -0.3]], atol=1e-15)


def test_batched_result_equals_pairwise_results() -> None:
    """The (n, m) batch equals n * m single-pair calls, bit for bit (touching pairs included)."""
    rng = np.random.default_rng(7)
    items = [GENERATORS[k](rng) for k in KINDS for _ in range(3)]
    A = Capsules(
        np.array([p[0] for p in items]), np.array([p[1] for p in items]), [p[2] for p in items]
    )
    B = Capsules(
        np.array([p[3] for p in items]), np.array([p[4] for p in items]), [p[5] for p in items]
    )
    res = capsule_distance(A, B)
    assert res.dist.shape == (len(items), len(items)) and res.pa.shape == (*res.dist.shape, 3)
    for i in range(len(items)):
        for j in range(len(items)):
            one = capsule_distance(A.subset([i]), B.subset([j]))
            assert one.dist[0, 0] == pytest.approx(res.dist[i, j], abs=1e-14)
            np.testing.assert_allclose(one.pa[0, 0], res.pa[i, j], atol=1e-12)
            np.testing.assert_allclose(one.pb[0, 0], res.pb[i, j], atol=1e-12)


def test_empty_sets_give_empty_results() -> None:
    """Zero capsules on either side: arrays of shape (0, m) / (n, 0), no error."""
    B = Capsules(np.zeros((2, 3)), np.ones((2, 3)), np.ones(2))
    res = capsule_distance(Capsules.empty(), B)
    assert res.dist.shape == (0, 2) and res.pa.shape == (0, 2, 3)
    res = capsule_distance(B, Capsules.empty())
    assert res.dist.shape == (2, 0) and res.normal.shape == (2, 0, 3)


def test_closest_points_segments_broadcasts_and_handles_points() -> None:
    """The public segment helper: a point against a segment, parallel segments, broadcasting."""
    s, t = closest_points_segments(
        np.zeros(3), np.zeros(3), np.array([-1.0, 1, 0]), np.array([2.0, 0, 0])
    )
    assert (float(s), float(t)) == (0.0, 0.5)
    # Parallel, overlapping in [0.5, 1]: any closest pair is fine; its distance must be 1.
    a1, d1 = np.zeros(3), np.array([1.0, 0, 0])
    a2, d2 = np.array([0.5, 1, 0]), np.array([1.0, 0, 0])
    s, t = closest_points_segments(a1, d1, a2, d2)
    assert np.linalg.norm(a1 + s * d1 - a2 - t * d2) == pytest.approx(1.0)
    S, T = closest_points_segments(np.zeros((4, 1, 3)), d1, np.zeros((1, 5, 3)), d2)
    assert S.shape == T.shape == (4, 5)


def test_segment_parameters_from_batched_dot_products_equal_the_end_point_form() -> None:
    """`segment_closest_parameters` on dot products broadcast from (n, 1) and (m,) (the
    batched form the capsule distance and the planner use) gives, bit for bit, the
    parameters `closest_points_segments` finds from the end points; a NaN segment gives NaN."""
    rng = np.random.default_rng(11)
    a1, a2 = rng.normal(size=(6, 3)), rng.normal(size=(5, 3))
    d1, d2 = rng.normal(size=(6, 3)), rng.normal(size=(5, 3))
    d1[0] = 0.0  # a point
    d2[1] = 3.0 * d1[2]  # parallel
    r = a1[:, None, :] - a2[None, :, :]
    s, t = segment_closest_parameters(
        np.einsum("ni,ni->n", d1, d1)[:, None],
        np.einsum("mi,mi->m", d2, d2),
        np.einsum("ni,mi->nm", d1, d2),
        np.einsum("ni,nmi->nm", d1, r),
        np.einsum("mi,nmi->nm", d2, r),
    )
    S, T = closest_points_segments(a1[:, None], d1[:, None], a2[None], d2[None])
    assert s.shape == t.shape == (6, 5)
    assert ((s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)).all()
    np.testing.assert_allclose(s, S, atol=1e-12)
    np.testing.assert_allclose(t, T, atol=1e-12)
    d2[3] = np.nan
    S, T = closest_points_segments(a1[:, None], d1[:, None], a2[None], d2[None])
    assert np.isnan(S[:, 3]).all() and np.isnan(T[:, 3]).all()
    assert np.isfinite(np.delete(S, 3, axis=1)).all()


def test_sphere_centred_on_a_segment_axis_gets_a_normal_across_that_axis() -> None:
    """Regression: a sphere whose centre lies on the other capsule's axis. The normal must be
    perpendicular to that axis, or the witness point lands on the axis instead of the surface."""
    A = Capsules(np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.0]))
    B = Capsules(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.array([0.5]))
    for X, Y, r in ((A, B, B), (B, A, B)):
        res = capsule_distance(X, Y)
        assert res.dist[0, 0] == pytest.approx(-0.5)
        assert res.normal[0, 0] @ np.array([0.0, 0.0, 1.0]) == pytest.approx(0.0)
        w = res.pb[0, 0] if Y is B else res.pa[0, 0]
        assert psd(w, r.a[0], r.b[0]) == pytest.approx(0.5)
