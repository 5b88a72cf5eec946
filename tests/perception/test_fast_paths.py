"""The perception fast paths equal the general forms they stand in for, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.perception.bodyprior import (
    ANTHRO_PATH,
    TEMPLATE,
    gather_rows,
    reach_balls,
    template_centres,
)


def _reach_general(centres: np.ndarray, radii: np.ndarray, P: np.ndarray):
    cand = radii[..., :, None] + P
    ref = np.argmin(cand, axis=-2)
    radius = np.take_along_axis(cand, ref[..., None, :], axis=-2)[..., 0, :]
    return np.take_along_axis(centres, ref[..., None], axis=-2), radius, ref


@pytest.mark.parametrize("lead", [(), (1,), (4,), (2, 3)])
def test_reach_balls_and_gathers_equal_take_along_axis(lead: tuple[int, ...]) -> None:
    """`reach_balls`, `gather_rows` and `template_centres` give `np.take_along_axis`'s
    values for any leading shape (plain indexing for (H, 9), the general form otherwise),
    with inf radii (keypoints without a ball) among them."""
    rng = np.random.default_rng(len(lead) + sum(lead))
    centres = rng.normal(size=(*lead, 9, 3))
    radii = rng.uniform(0.0, 0.5, size=(*lead, 9))
    radii[..., ::3] = np.inf
    c, r, ref = reach_balls(centres, radii, ANTHRO_PATH)
    c0, r0, ref0 = _reach_general(centres, radii, ANTHRO_PATH)
    assert np.array_equal(ref, ref0) and np.array_equal(r, r0) and np.array_equal(c, c0)
    want = np.take_along_axis(centres, ref[..., None], axis=-2)
    assert np.array_equal(gather_rows(centres, ref), want)
    assert np.array_equal(template_centres(centres, ref), want + (TEMPLATE - TEMPLATE[ref]))


def test_cached_frame_balls_follow_every_update() -> None:
    """The own balls of a frame's time, kept for association and plausibility, are dropped
    when the tracks change: `match_balls` at each stamp equals a fresh computation, through
    first sightings, a glitch (rejected, then a contested re-acquisition) and gaps; and the
    trusted estimates pass the estimate contract."""
    from proact.human.estimate import check_estimate
    from proact.perception.filter import KeypointFilter
    from proact.perception.sources import RawFrame

    rng = np.random.default_rng(3)
    pose = TEMPLATE + np.array([0.7, 0.0, 1.0])
    f = KeypointFilter()
    t = 0.0
    for k in range(60):
        t += 1 / 30 if k % 7 else 0.2  # gaps now and then
        z = pose + 0.003 * rng.normal(size=(9, 3)) + np.array([0.002 * k, 0.0, 0.0])
        if k in (30, 31):
            z[4] += 0.4  # a glitch on one keypoint
        if k % 11 == 5:
            z[2] = np.nan
        f.match_balls(t)  # fills the cache for this stamp
        f.update(RawFrame(t, z))
        own = f._own_balls(np.array([t]))  # fresh, after the update
        got_c, got_r = f.match_balls(t)
        conf = f._conf
        assert np.array_equal(got_c[conf], own.safe[0][conf])
        assert np.array_equal(got_r[conf], own.radius[0][conf])
        if f.tracked:
            check_estimate(f.estimate(t + 0.03))
    assert f.stats.rejected.sum() > 0  # the glitch was seen


def test_small_median_equals_numpy() -> None:
    """The filter's plain-float median equals `np.median` bit for bit for 1..9 values, ties,
    infinities and NaN included."""
    from proact.perception.filter import _median

    rng = np.random.default_rng(0)
    for _ in range(3000):
        n = int(rng.integers(1, 10))
        x = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        if rng.random() < 0.2:
            x[rng.integers(0, n)] = x[0]  # ties
        if rng.random() < 0.1:
            x[rng.integers(0, n)] = rng.choice([np.inf, -np.inf])
        want = float(np.median(x))
        got = _median(x)
        assert got == want or (np.isnan(got) and np.isnan(want)), (x, got, want)
    assert np.isnan(_median(np.array([1.0, np.nan, 2.0])))


# ---------------------------------------------------------------------- part geometry
# The reference: `part_geometry` and `part_end_bounds` as they were before the fused pass
# (one gather per input, einsum without Python dispatch), kept verbatim here.
def _part_geometry_reference(kp, body, v_max, radius=None):  # type: ignore[no-untyped-def]
    from proact.human.body import PARTS
    from proact.perception.filter import (
        _A_KP,
        _B_KP,
        _HAND_EL,
        _HAND_WR,
        _HANDS,
        _direction_error,
    )

    def norm(x):  # type: ignore[no-untyped-def]
        return np.asarray(np.sqrt(np.einsum("...i,...i->...", x, x)))

    p, r, v, rv = kp.safe, kp.pos_bound, kp.velocity, kp.vel_bound
    a, b = p[..., _A_KP, :], p[..., _B_KP, :]
    ra, rb = r[..., _A_KP], r[..., _B_KP]
    va, vb = v[..., _A_KP, :], v[..., _B_KP, :]
    rva, rvb = rv[..., _A_KP], rv[..., _B_KP]
    s = body.head_axis_start
    a[..., 0, :] = (1 - s) * a[..., 0, :] + s * b[..., 0, :]
    ra[..., 0] = (1 - s) * ra[..., 0] + s * rb[..., 0]
    va[..., 0, :] = (1 - s) * va[..., 0, :] + s * vb[..., 0, :]
    rva[..., 0] = (1 - s) * rva[..., 0] + s * rvb[..., 0]
    hand_len = body.hand_length * body.scale
    el, wr = _HAND_EL, _HAND_WR
    p_wr, v_wr, r_wr, rv_wr = p[..., wr, :], v[..., wr, :], r[..., wr], rv[..., wr]
    d = p_wr - p[..., el, :]
    dn = norm(d)
    good = dn > 1e-9
    safe = np.where(good, dn, 1.0)
    u = np.where(good[..., None], d / safe[..., None], 0.0)
    e = r_wr + r[..., el]
    d_dot = v_wr - v[..., el, :]
    e_dot = rv_wr + rv[..., el]
    dd = norm(d_dot)
    along = np.einsum("...i,...i->...", u, d_dot)[..., None]
    tip_v = v_wr + hand_len * (d_dot - u * along) / safe[..., None]
    dir_err = _direction_error(e, safe, good)
    tip_b = r_wr + hand_len * dir_err
    tip_cap = 1.5 * v_max + norm(tip_v)
    tip_vb = rv_wr + hand_len * ((dd + e_dot) / np.maximum(dn - e, 1e-3) + dd / safe)
    tip_vb = np.where(good, np.minimum(tip_vb, tip_cap), tip_cap)
    h = _HANDS
    a[..., h, :], ra[..., h], va[..., h, :], rva[..., h] = p_wr, r_wr, v_wr, rv_wr
    b[..., h, :], rb[..., h], vb[..., h, :], rvb[..., h] = p_wr + hand_len * u, tip_b, tip_v, tip_vb
    if radius is None:
        radius = np.array([body.radius(part) for part in PARTS])
    return a, b, radius, np.maximum(ra, rb), va, vb, np.maximum(rva, rvb)


def _same(x: np.ndarray, y: np.ndarray) -> bool:
    """Equal bit for bit, NaN where the other is NaN, and of the same shape."""
    return x.shape == y.shape and bool(np.array_equal(x, y, equal_nan=True))


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lead=st.sampled_from([(1,), (2,), (5,), ()]),
    degenerate=st.booleans(),
    bound_scale=st.sampled_from([1e-3, 0.05, 0.5, 3.0]),
)
def test_fused_part_geometry_equals_part_geometry_and_end_bounds(
    seed: int, lead: tuple[int, ...], degenerate: bool, bound_scale: float
) -> None:
    """The one-pass `_part_geometry_and_end_bounds` the filter calls gives the reference
    `part_geometry`'s seven arrays and `part_end_bounds`' two, bit for bit, for batches of
    keypoint states with unknown (NaN) keypoints, degenerate forearms (the wrist on the
    elbow) and bounds from tight to larger than the forearm."""
    from proact.human.body import PARTS, BodyModel
    from proact.perception.filter import (
        KeypointState,
        _part_geometry_and_end_bounds,
        part_end_bounds,
        part_geometry,
    )

    rng = np.random.default_rng(seed)
    body = BodyModel(scale=float(rng.uniform(0.8, 1.2)))
    pos = TEMPLATE + rng.normal(0.0, 0.05, size=(*lead, 9, 3))
    safe = pos + rng.normal(0.0, 0.01, size=pos.shape)
    if degenerate:
        safe[..., 4, :] = safe[..., 3, :]  # r_wrist on r_elbow (KEYPOINTS order)
    bound = bound_scale * rng.uniform(0.0, 1.0, size=(*lead, 9))
    vel = rng.normal(0.0, 1.0, size=(*lead, 9, 3))
    vbound = rng.uniform(0.0, 3.0, size=(*lead, 9))
    if rng.random() < 0.3:
        k = int(rng.integers(0, 9))
        safe[..., k, :], bound[..., k] = np.nan, np.nan
    kp = KeypointState(pos, bound, vel, vbound, np.ones(9, dtype=bool), safe)
    radius = np.array([body.radius(p) for p in PARTS])
    got = _part_geometry_and_end_bounds(kp, body, 2.0, radius)
    want = _part_geometry_reference(kp, body, 2.0, radius)
    want_ends = part_end_bounds(kp, body)
    for g, w in zip(got, (*want, *want_ends), strict=True):
        assert _same(g, w)
    for g, w in zip(part_geometry(kp, body, 2.0), want, strict=True):  # the public wrapper
        assert _same(g, w)
    assert np.array_equal(kp.safe, safe, equal_nan=True)  # the inputs are left as they were


def test_update_reuses_the_frame_prediction_only_where_it_is_fresh() -> None:
    """The believed rows' prediction to a frame's stamp, made for association and plausibility,
    is what `_update_confirmed` would compute again: at every update where it is handed on
    (its rows are the updated believed rows) it equals a fresh `_predict` field by field, bit
    for bit, through first sightings, confirmations, a glitch (contested re-acquisition,
    tentative rows, where it is not kept), NaN rows and gaps; and it is used on most frames."""
    from proact.perception.filter import _PRED_FIELDS, KeypointFilter
    from proact.perception.sources import RawFrame

    checked = []

    class Checked(KeypointFilter):
        def _update_confirmed(self, t_m, z, idx, pred=None):  # type: ignore[no-untyped-def]
            if pred is not None and np.array_equal(pred[0], idx):
                fresh = self._predict(self._trk, idx, t_m)
                for f in _PRED_FIELDS:
                    kept = getattr(pred[1], f)
                    kept = kept if f == "centre_c" else kept[0]
                    assert np.array_equal(kept, getattr(fresh, f)), f
                checked.append(t_m)
            return super()._update_confirmed(t_m, z, idx, pred)

    class Fresh(KeypointFilter):  # the reference: predicts again in every update
        def _update_confirmed(self, t_m, z, idx, pred=None):  # type: ignore[no-untyped-def]
            return super()._update_confirmed(t_m, z, idx, None)

    rng = np.random.default_rng(5)
    pose = TEMPLATE + np.array([0.7, 0.0, 1.0])
    f, plain = Checked(), Fresh()
    t = 0.0
    for k in range(80):
        t += 1 / 30 if k % 9 else 0.25
        z = pose + 0.003 * rng.normal(size=(9, 3)) + np.array([0.003 * k, 0.0, 0.0])
        if k in (30, 31, 50):
            z[4] += 0.4  # glitches: rejected, then contested re-acquisitions
        if k % 13 == 6:
            z[2] = np.nan
        for g in (f, plain):
            g.match_balls(t)  # association first, as the people tracker does
            g.update(RawFrame(t, z))
        e, e0 = f.estimate(t + 0.03), plain.estimate(t + 0.03)
        if f.tracked:
            assert np.array_equal(e.pos_bound, e0.pos_bound)
            assert np.array_equal(e.vel_bound, e0.vel_bound)
            assert np.array_equal(e.capsules.a, e0.capsules.a)
            assert np.array_equal(e.capsules.b, e0.capsules.b)
    assert f.stats.rejected.sum() > 0
    assert len(checked) > 40


def test_object_map_distances_equal_numpy_norm_at_the_boundary() -> None:
    """The object map's distance tests give `np.linalg.norm`'s values bit for bit: `_norm3`
    equals it, and `_near_finite_hand` (the hands filtered once a frame) decides like
    `np.linalg.norm(..., axis=2) <= radius` with the radius exactly at a distance and one ulp
    below it."""
    from proact.perception.objects import _near_finite_hand, _near_hand, _norm3

    rng = np.random.default_rng(11)
    for _ in range(2000):
        d = rng.normal(size=3) * 10.0 ** rng.integers(-3, 2)
        assert _norm3(d) == float(np.linalg.norm(d))
        points = rng.normal(size=(int(rng.integers(1, 5)), 3))
        hands = rng.normal(size=(2, 3))
        if rng.random() < 0.3:
            hands[int(rng.integers(0, 2))] = np.nan
        finite = hands[np.isfinite(hands).all(axis=1)]
        if not len(finite):
            continue
        ref = np.linalg.norm(points[:, None, :] - finite[None, :, :], axis=2)
        r = float(ref.min())
        for radius in (r, float(np.nextafter(r, -np.inf))):
            want = (ref <= radius).any(axis=1)
            assert np.array_equal(_near_finite_hand(points, finite, radius), want)
            assert np.array_equal(_near_hand(points, hands, radius), want)


def test_draws_of_size_zero_take_nothing_from_the_generator() -> None:
    """The simulated sensor skips its draws of zero occlusion / glitch durations: a draw of
    size 0 leaves a `np.random.Generator`'s stream where it was, so skipping it changes no
    later draw (the premise of the skip)."""
    rng = np.random.default_rng(7)
    state = rng.bit_generator.state
    assert rng.geometric(0.2, size=0).size == 0
    rng.normal(size=(0, 3))
    rng.uniform(0.0, 1.0, (0, 1))
    assert rng.bit_generator.state == state


def _bits(a: np.ndarray) -> tuple[tuple[int, ...], bytes]:
    return a.shape, np.ascontiguousarray(a).tobytes()


_FLOAT = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    t=_FLOAT,
    rows=st.lists(st.booleans(), min_size=9, max_size=9),
    odd=st.sampled_from(["none", "nan_t0", "inf_t0", "nan_v", "zero_P", "late"]),
    when=st.sampled_from(["scalar", "one", "many"]),
)
def test_one_time_prediction_equals_the_array_prediction(seed, t, rows, odd, when) -> None:
    """`KeypointFilter._predict` at one time (plain floats, `_predict_one`) gives every field
    of `_predict_arrays` (the array form) bit for bit and in the same shape, for any rows, a
    time before or after the rows' stamps (tau clipped at 0), beyond the model horizon, and
    with NaN / -inf stamps, NaN velocities or zero covariances among the rows."""
    from proact.perception.filter import _PRED_FIELDS, FilterConfig, KeypointFilter, _Track

    rng = np.random.default_rng(seed)
    kf = KeypointFilter(FilterConfig())
    A = rng.normal(size=(9, 2, 2))
    P = A @ A.transpose(0, 2, 1) * rng.uniform(1e-6, 1e-1)
    trk = _Track(
        rng.uniform(-1.0, 1.0, 9),
        rng.normal(size=(9, 3)),
        rng.normal(0.0, 2.0, size=(9, 3)),
        P,
        rng.uniform(0.0, 0.2, 9),
        rng.uniform(0.0, 3.0, 9),
    )
    k = int(rng.integers(9))
    if odd == "nan_t0":
        trk.t[k] = np.nan
    elif odd == "inf_t0":
        trk.t[k] = -np.inf
    elif odd == "nan_v":
        trk.v[k, 1] = np.nan
    elif odd == "zero_P":
        trk.P[k] = 0.0
    elif odd == "late":
        trk.t[k] = t - 5.0  # far beyond the model horizon
    idx = np.flatnonzero(rows) if any(rows) else np.arange(9)
    tq: float | np.ndarray = {"scalar": t, "one": np.array([t]), "many": t + np.arange(3)}[when]
    sel = (trk.t, trk.P, trk.v, trk.x, trk.b, trk.bv)
    with np.errstate(invalid="ignore"):  # inf - inf, inf * 0 in the odd rows
        ref = kf._predict_arrays(*(a[idx] for a in sel), tq)
        got = kf._predict(trk, idx, tq)
    for f in _PRED_FIELDS:
        assert _bits(getattr(got, f)) == _bits(getattr(ref, f)), f
