"""Time laws: the minimum-jerk profile against its closed form, peaks and derivatives; the
minimum-jerk duration against the limits it is computed from; the quintic against its
boundary conditions."""

from __future__ import annotations

import numpy as np
import pytest

from proact.trajectory import (
    MINIMUM_JERK_PEAK_ACCELERATION,
    MINIMUM_JERK_PEAK_VELOCITY,
    Quintic,
    minimum_jerk,
    minimum_jerk_duration,
)


def test_minimum_jerk_profile_ends_at_rest_and_peaks_as_stated():
    """p goes 0 -> 1 with zero dp and ddp at both ends (and outside [0, 1]); dp peaks at
    1.875 mid-move, |ddp| at 10/sqrt(3) (the stated peak to 5e-7)."""
    s = np.linspace(-0.5, 1.5, 20001)
    p, dp, ddp = minimum_jerk(s)
    assert p[s <= 0].max() == 0.0 and p[s >= 1].min() == 1.0
    assert np.all(dp[(s <= 0) | (s >= 1)] == 0.0) and np.all(ddp[(s <= 0) | (s >= 1)] == 0.0)
    assert np.all(np.diff(p) >= 0.0)
    assert dp.max() == pytest.approx(MINIMUM_JERK_PEAK_VELOCITY, rel=1e-9)
    assert np.abs(ddp).max() == pytest.approx(10.0 / np.sqrt(3.0), rel=1e-6)
    assert np.abs(ddp).max() == pytest.approx(MINIMUM_JERK_PEAK_ACCELERATION, rel=5e-7)


def test_minimum_jerk_derivatives_match_finite_differences():
    """dp and ddp are the s-derivatives of p and dp (central differences)."""
    s = np.linspace(0.01, 0.99, 99)
    h = 1e-6
    p_p, dp_p, _ = minimum_jerk(s + h)
    p_m, dp_m, _ = minimum_jerk(s - h)
    _, dp, ddp = minimum_jerk(s)
    np.testing.assert_allclose(dp, (p_p - p_m) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(ddp, (dp_p - dp_m) / (2 * h), atol=1e-6)


def test_scalar_path_returns_floats_equal_to_the_array_path():
    """A float gives floats; they agree with the array evaluation to rounding."""
    for s in (-0.2, 0.0, 0.13, 0.5, 0.77, 1.0, 1.4):
        scalar = minimum_jerk(s)
        array = minimum_jerk(np.array([s]))
        assert all(type(v) is float for v in scalar)
        np.testing.assert_allclose(scalar, [a[0] for a in array], rtol=1e-15, atol=1e-15)


def test_minimum_jerk_duration_meets_the_tightest_limit():
    """Over the returned duration every joint's peak speed and acceleration stays within its
    limit, and one of them is at its limit (it is the shortest). Unlimited acceleration
    (inf) counts only speed; no move takes 0 s."""
    delta = np.array([0.5, -1.2, 0.05])
    v_max = np.array([1.0, 1.0, 2.0])
    a_max = np.array([0.5, 5.0, np.inf])
    T = minimum_jerk_duration(delta, v_max, a_max)
    v_peak = MINIMUM_JERK_PEAK_VELOCITY * np.abs(delta) / T
    a_peak = MINIMUM_JERK_PEAK_ACCELERATION * np.abs(delta) / T**2
    assert np.all(v_peak <= v_max * (1 + 1e-12)) and np.all(a_peak <= a_max * (1 + 1e-12))
    assert max(np.max(v_peak / v_max), np.max(a_peak / a_max)) == pytest.approx(1.0)
    T_v = minimum_jerk_duration(delta, v_max, np.full(3, np.inf))
    assert T_v == pytest.approx(MINIMUM_JERK_PEAK_VELOCITY * 1.2)
    assert minimum_jerk_duration(np.zeros(3), v_max, a_max) == 0.0


def test_quintic_meets_its_boundary_conditions():
    """q(0) = q0, q'(0) = v0, q''(0) = 0, q(T) = q1, q'(T) = q''(T) = 0, and the
    derivatives are those of q."""
    rng = np.random.default_rng(3)
    q0, v0, q1 = rng.normal(size=(3, 4))
    T = 1.7
    quintic = Quintic.to_rest(q0, v0, q1, T)
    q, dq, ddq = quintic.evaluate(np.array([0.0, T]))
    np.testing.assert_allclose(q, [q0, q1], atol=1e-12)
    np.testing.assert_allclose(dq, [v0, np.zeros(4)], atol=1e-12)
    np.testing.assert_allclose(ddq, np.zeros((2, 4)), atol=1e-12)
    tau = np.linspace(0.1, 1.6, 16)
    h = 1e-6
    qp, dqp, _ = quintic.evaluate(tau + h)
    qm, dqm, _ = quintic.evaluate(tau - h)
    _, dq, ddq = quintic.evaluate(tau)
    np.testing.assert_allclose(dq, (qp - qm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(ddq, (dqp - dqm) / (2 * h), atol=1e-6)


def test_quintic_from_rest_is_the_minimum_jerk_move():
    """With v0 = 0 the quintic is q0 + (q1 - q0) p(tau / T)."""
    q0, q1, T = np.array([0.2, -1.0]), np.array([1.0, 0.5]), 2.5
    tau = np.linspace(0.0, T, 51)
    q, dq, ddq = Quintic.to_rest(q0, np.zeros(2), q1, T).evaluate(tau)
    p, dp, ddp = minimum_jerk(tau / T)
    np.testing.assert_allclose(q, q0 + p[:, None] * (q1 - q0), atol=1e-12)
    np.testing.assert_allclose(dq, dp[:, None] * (q1 - q0) / T, atol=1e-12)
    np.testing.assert_allclose(ddq, ddp[:, None] * (q1 - q0) / T**2, atol=1e-12)
