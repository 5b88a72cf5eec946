"""Planning centres along a shrunk velocity (`FilterConfig.plan_shrink`, `plan_velocity_gain`):
the estimate's noise at rest falls, the safety balls are the plain filter's, bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.perception.filter import FilterConfig, KeypointFilter, plan_velocity_gain
from proact.perception.sources import RawFrame
from tests.perception.test_filter import DT, POSE

AHEAD = 0.083  # [s] 50 ms latency + one 30 Hz frame: what the tick predicts ahead


def test_gain_closed_form() -> None:
    """g = max(0, 1 - k var / |v|^2), 0 at |v| = 0, clipped to [0, 1]."""
    v = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.3, 0.4, 0.0], [2.0, 0.0, 0.0]])
    var = np.full(4, 0.01)
    np.testing.assert_allclose(plan_velocity_gain(v, var, 3.0), [0.0, 0.0, 1 - 0.03 / 0.25,
                                                                 1 - 0.03 / 4.0])  # fmt: skip
    np.testing.assert_array_equal(plan_velocity_gain(v, var, 0.0), [0.0, 1.0, 1.0, 1.0])


@settings(max_examples=50, deadline=None)
@given(s=st.floats(1e-3, 3.0), var=st.floats(1e-4, 0.1), k=st.floats(0.0, 10.0))
def test_gain_is_in_unit_interval_and_grows_with_speed(s: float, var: float, k: float) -> None:
    """0 <= g <= 1, non-decreasing in |v|, and the planning lag (1 - g) |v| is at most
    k var / |v| (the bound the docstring states)."""
    v = np.array([[s, 0.0, 0.0], [2 * s, 0.0, 0.0]])
    g = plan_velocity_gain(v, np.full(2, var), k)
    assert ((g >= 0) & (g <= 1)).all() and g[1] >= g[0]
    assert (1 - g[0]) * s <= k * var / s + 1e-12 or g[0] == 0.0


def _pair(seed: int, velocity: np.ndarray, noise: float) -> tuple[list, list, np.ndarray]:
    """Two filters (plan_shrink 0 and 3) fed the same frames of POSE translating at
    `velocity` (3,) [m/s] with `noise` [m] per axis; per frame the keypoints predicted AHEAD
    and the truth then."""
    rng = np.random.default_rng(seed)
    plain, shrunk = KeypointFilter(FilterConfig()), KeypointFilter(FilterConfig(plan_shrink=3.0))
    a, b, truth = [], [], []
    for i in range(120):
        t = i * DT
        kp = POSE + velocity * t
        z = kp + rng.normal(0.0, noise, kp.shape)
        for f in (plain, shrunk):
            f.update(RawFrame(t, z))
        if i >= 30:
            a.append(plain.keypoints(t + AHEAD))
            b.append(shrunk.keypoints(t + AHEAD))
            truth.append(POSE + velocity * (t + AHEAD))
    return a, b, np.array(truth)


def test_still_worker_planning_centres_are_less_noisy_balls_unchanged() -> None:
    """A still worker seen with 1 cm noise: the planning centres err less (RMS over 90
    frames x 9 keypoints, 3 seeds), while safety balls, bounds and velocities are bit-identical
    to the plain filter's and still hold the truth."""
    for seed in range(3):
        a, b, truth = _pair(seed, np.zeros(3), 0.01)
        err_a = np.linalg.norm(np.array([s.position for s in a]) - truth, axis=-1)
        err_b = np.linalg.norm(np.array([s.position for s in b]) - truth, axis=-1)
        assert np.sqrt((err_b**2).mean()) < 0.8 * np.sqrt((err_a**2).mean())
        for sa, sb in zip(a, b, strict=True):
            np.testing.assert_array_equal(sa.safe, sb.safe)
            np.testing.assert_array_equal(sa.pos_bound, sb.pos_bound)
            np.testing.assert_array_equal(sa.velocity, sb.velocity)
        d_safe = np.linalg.norm(np.array([s.safe for s in b]) - truth, axis=-1)
        assert (d_safe <= np.array([s.pos_bound for s in b])).all()


def test_moving_worker_is_extrapolated_nearly_in_full() -> None:
    """Noise-free at 1 m/s: the planning centres lag the plain prediction by at most
    k var AHEAD / |v| (the gain's bound, var the filter's own velocity variance)."""
    a, b, _ = _pair(0, np.array([-1.0, 0.0, 0.0]), 0.0)
    lag = np.linalg.norm(np.array([s.position for s in a]) - np.array([s.position for s in b]),
                         axis=-1)  # fmt: skip
    # [m]: the filter's steady velocity variance 0.029 m^2/s^2 (sigma 0.17 m/s): 3 x 0.029 x 0.083
    assert lag.max() < 3 * 0.029 * AHEAD / 1.0 + 1e-4
    assert lag.max() > 0.0  # the shrinkage does act
