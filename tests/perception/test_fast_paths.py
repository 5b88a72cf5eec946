"""The perception fast paths equal the general forms they stand in for, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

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
