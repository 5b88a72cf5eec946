"""The protective separation of ISO/TS 15066 and the SSA parameters derived from it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.control.separation import (
    margin_time,
    protective_separation,
    retreat_lambda,
    separation_speed,
    speed_margin,
    ssa_lambda,
    ssa_parameters,
    supported_robot_speed,
)


def test_protective_separation_closed_form() -> None:
    """S_p = v_h (T_r + v_r/a) + v_r T_r + v_r^2/(2a) + C + Z_d + Z_r, term by term."""
    # still robot: the person's travel over the reaction time only
    assert protective_separation(1.6, 0.0, 0.1, 2.0) == pytest.approx(0.16)
    # still person: reaction travel + stopping distance
    assert protective_separation(0.0, 1.0, 0.1, 2.0) == pytest.approx(0.1 + 0.25)
    # both, with the static terms
    sp = protective_separation(1.0, 1.0, 0.1, 2.0, c=0.2, z_d=0.1, z_r=0.01)
    assert sp == pytest.approx(1.0 * (0.1 + 0.5) + 0.1 + 0.25 + 0.31)
    with pytest.raises(ValueError):
        protective_separation(1.0, 1.0, 0.1, 0.0)


def test_lambda_still_robot_closed_form() -> None:
    """With v_r = 0, x = v_h T_r and lambda = (2 d + v_h T_r) T_r."""
    d, vh, tr = 0.35, 1.0, 0.03
    assert ssa_lambda(d, vh, 0.0, tr, 2.5) == pytest.approx((2 * d + vh * tr) * tr)


def test_lambda_still_person_closed_form() -> None:
    """With v_h = 0, x = v_r T_r + v_r^2 / (2 a)."""
    d, vr, tr, a = 0.2, 0.5, 0.03, 2.5
    x = vr * tr + vr**2 / (2 * a)
    assert ssa_lambda(d, 0.0, vr, tr, a) == pytest.approx((2 * d + x) * x / vr)


def test_lambda_trigger_covers_the_envelope() -> None:
    """With the derived lambda the index turns positive no later than S_p for every speed
    pair of the envelope (the maximum sits at the corner), and a smaller lambda misses it."""
    d, vh_max, vr_max, tr, a = 0.35, 1.0, 0.5, 0.03, 2.5
    lam = ssa_lambda(d, vh_max, vr_max, tr, a)
    for vh in np.linspace(0.0, vh_max, 11):
        for vr in np.linspace(0.0, vr_max, 11):
            if vh + vr == 0:
                continue
            trig = math.sqrt(d * d + lam * (vh + vr))
            assert trig >= d + protective_separation(vh, vr, tr, a) - 1e-12
    trig = math.sqrt(d * d + 0.95 * lam * (vh_max + vr_max))
    assert trig < d + protective_separation(vh_max, vr_max, tr, a)


def test_supported_speed_inverts_lambda() -> None:
    """supported_robot_speed is the inverse of ssa_lambda in v_r."""
    d, vh, tr, a = 0.35, 1.0, 0.03, 2.5
    lam = ssa_lambda(d, vh, 0.4, tr, a)
    assert supported_robot_speed(d, lam, vh, tr, a) == pytest.approx(0.4, abs=1e-6)
    assert supported_robot_speed(d, 0.0, vh, tr, a) == 0.0


def test_parameters_split_the_sensing_uncertainty() -> None:
    """Plain SSA's margin holds Z_d, the bound layer's does not; the lambdas follow."""
    p = ssa_parameters(
        a_r=2.5, control_dt=0.03, v_h_max=1.0, v_r_max=0.2, c=0.21, z_d=0.13, z_r=0.01
    )
    assert p.d_min == pytest.approx(0.35)
    assert p.robust_d_min == pytest.approx(0.22)
    assert p.lam == pytest.approx(ssa_lambda(0.35, 1.0, 0.2, 0.03, 2.5))
    assert p.robust_lam < p.lam  # a smaller margin needs less anticipation
    # uncompensated latency lengthens the reaction time
    late = ssa_parameters(
        a_r=2.5, control_dt=0.03, latency=0.2, v_h_max=1.0, v_r_max=0.2, c=0.21, z_d=0.13
    )
    assert late.lam > p.lam


def test_retreat_lambda_closed_form() -> None:
    """lambda = (2 d + x) x / v_h, x = v_h T_r + v_h^2 / (2 a): the index then turns positive
    exactly where the retreating robot has room to match the part's speed."""
    d, vh, tr, a = 0.33, 1.0, 0.08, 2.5
    x = vh * tr + vh * vh / (2 * a)
    lam = retreat_lambda(d, vh, tr, a)
    assert lam == pytest.approx((2 * d + x) * x / vh)
    assert math.sqrt(d * d + lam * vh) == pytest.approx(d + x)


def test_retreat_lambda_limits() -> None:
    """A still part needs no lambda; a part faster than the robot can move cannot be outrun;
    a faster part needs a larger lambda (x / v_h grows with v_h)."""
    assert retreat_lambda(0.35, 0.0, 0.03, 2.5) == 0.0
    assert retreat_lambda(0.35, 2.0, 0.03, 2.5, v_r_max=1.5) == math.inf
    lams = [retreat_lambda(0.35, v, 0.08, 2.5) for v in np.linspace(0.1, 2.0, 20)]
    assert bool((np.diff(lams) > 0).all())
    # it asks more than ISO's still-robot lambda: the stopping term is the person's speed
    assert retreat_lambda(0.35, 1.0, 0.03, 2.5) > ssa_lambda(0.35, 1.0, 0.0, 0.03, 2.5)
    with pytest.raises(ValueError):
        retreat_lambda(0.35, 1.0, 0.03, 0.0)


@settings(max_examples=200, deadline=None)
@given(
    D=st.floats(0.0, 2.0),
    d_r=st.floats(0.0, 0.5),
    v_h=st.floats(0.0, 3.0),
    t_r=st.floats(0.0, 0.3),
    a_r=st.floats(0.1, 10.0),
)
def test_separation_speed_inverts_the_protective_distance(
    D: float, d_r: float, v_h: float, t_r: float, a_r: float
) -> None:
    """v_s = separation_speed(D) solves d_r + S_p(v_h, v_s) = D where D > d_r + v_h T_r
    (a still robot is outside), is 0 inside, and any faster approach is inside the distance."""
    v = float(separation_speed(D, d_r, v_h, t_r, a_r))
    assert v >= 0.0
    inside_still = d_r + protective_separation(v_h, 0.0, t_r, a_r)
    if D <= inside_still:
        assert v == 0.0
        return
    assert d_r + protective_separation(v_h, v, t_r, a_r) == pytest.approx(D, abs=1e-9)
    assert d_r + protective_separation(v_h, v + 1e-3, t_r, a_r) > D


def test_separation_speed_broadcasts_and_checks() -> None:
    """Arrays of distances and per-part speeds broadcast; a_r <= 0 is refused."""
    v = separation_speed(np.array([[0.2, 0.6], [1.0, 0.3]]), 0.22, np.array([1.0, 2.0]), 0.03, 2.5)
    assert v.shape == (2, 2) and v[0, 0] == 0.0 and (v[1] > 0).all()
    with pytest.raises(ValueError):
        separation_speed(1.0, 0.2, 1.0, 0.03, 0.0)


def test_retreat_lambda_with_slack_closed_form() -> None:
    """With a slack s the trigger sqrt(d^2 + lambda v) equals d - s + x exactly; without
    slack it is the former (2 d + x) x / v; a slack that covers x asks nothing."""
    d, v, tr, a, s = 0.35, 1.0, 0.03, 2.5, 0.02
    x = v * tr + v * v / (2 * a)
    lam = retreat_lambda(d, v, tr, a, slack=s)
    assert math.sqrt(d * d + lam * v) == pytest.approx(d - s + x)
    assert retreat_lambda(d, v, tr, a) == pytest.approx((2 * d + x) * x / v)
    assert retreat_lambda(d, 0.1, tr, a, slack=0.1) == 0.0
    with pytest.raises(ValueError):
        retreat_lambda(d, v, tr, a, slack=0.5)


def _head_on_loop(
    d: float,
    lam: float,
    v_h: float,
    a_r: float,
    dt: float = 0.03,
    t_end: float = 4.0,
    tau: float = 0.0,
    v_0: float = 0.0,
) -> float:
    """The smallest separation [m] of a 1-D closed loop: a point part approaching head-on at
    constant `v_h` [m/s] from 1.5 m, an arm at rest that a PD (kp 20, kd 9) holds at its start,
    filtered every `dt` [s] by SSA's rows of `proact.control.ssa` in 1-D (index phi = d^2 -
    D^2 - lam Ddot, D'' = u the arm's acceleration away from the part; a row when phi >=
    -0.05 m^2: phi_dot = -2 D Ddot - lam u <= -eta - phi / tau (phi >= 0; eta 0.02, tau 0.1 s)
    or -phi / dt (phi < 0)), |u| <= `a_r` [m/s^2] and the row's least violation (u = a_r) when
    the box cannot meet it; the command is held over the period (exact integration). With a
    speed margin (`tau` [s], deadband `v_0` [m/s]) the index's d is d + tau max(v_h - v_0, 0),
    the part's own speed toward the arm (`speed_margin`)."""
    D, Dd, x, v = 1.5, -v_h, 0.0, 0.0
    smallest = D
    d_eff = d + float(speed_margin(v_h, tau, v_0))
    for _ in range(int(t_end / dt)):
        phi = d_eff * d_eff - D * D - lam * Dd
        u = -20.0 * x - 9.0 * v
        if phi >= -0.05:
            b = -0.02 - phi / 0.1 if phi >= 0.0 else -phi / dt
            u = max(u, -(b + 2.0 * D * Dd) / lam)
        u = min(max(u, -a_r), a_r)
        h = dt / 20
        for _ in range(20):
            D, Dd = D + Dd * h + 0.5 * u * h * h, Dd + u * h
            x, v = x + v * h + 0.5 * u * h * h, v + u * h
            smallest = min(smallest, D)
    return smallest


@settings(max_examples=25, deadline=None)
@given(v_h=st.floats(0.2, 2.0), a_r=st.floats(2.0, 4.0))
def test_retreat_lambda_keeps_d_min_minus_slack_head_on(v_h: float, a_r: float) -> None:
    """A part approaching head-on at v_h <= its envelope and an arm that decelerates at a_r
    (its speed unbounded): with lambda = retreat_lambda(d, v_h, dt, a_r, slack = 2 cm) the
    filtered closed loop keeps D >= d_min - 2 cm."""
    d, s, dt = 0.35, 0.02, 0.03
    lam = retreat_lambda(d, v_h, dt, a_r, slack=s)
    assert _head_on_loop(d, max(lam, 1e-3), v_h, a_r, dt) >= d - s - 1e-3


def test_the_shipped_lambda_does_not_keep_d_min_against_a_1_m_s_body_head_on() -> None:
    """The same loop with the shipped lambda 0.05 s lets a 1 m/s part that keeps coming to
    ~0.22 m (why the README's envelope statement is about the attacks, not a guarantee for a
    body part that keeps coming), while retreat_lambda's 0.19 s keeps it (so the test above
    can fail)."""
    assert _head_on_loop(0.35, 0.05, 1.0, 2.5) < 0.3
    assert _head_on_loop(0.35, retreat_lambda(0.35, 1.0, 0.03, 2.5, slack=0.02), 1.0, 2.5) > 0.33


def test_speed_margin_closed_form() -> None:
    """m = tau max(v_n - v_0, 0): zero for a part that is still, slow (inside the deadband) or
    moving away, linear above; broadcasts; an unknown (NaN) speed gives no margin."""
    v = np.array([[-1.0, 0.0, 0.2, 0.3, 0.8, 2.0, np.nan]])
    got = speed_margin(v, 0.25, 0.3)
    np.testing.assert_allclose(got, [[0.0, 0.0, 0.0, 0.0, 0.125, 0.425, 0.0]], atol=1e-15)
    per_part = speed_margin(np.array([[1.0], [1.0]]) * np.ones((2, 3)), np.array([0.0, 0.1, 0.2]))
    np.testing.assert_allclose(per_part, [[0.0, 0.1, 0.2]] * 2)
    with pytest.raises(ValueError, match="tau >= 0"):
        speed_margin(1.0, -0.1)
    with pytest.raises(ValueError, match="v_0 >= 0"):
        speed_margin(1.0, 0.1, -0.1)


def test_margin_time_closed_form() -> None:
    """tau = (sqrt((d - s + x)^2 - lam v) - d) / (v - v_0), x = v T_r + v^2 / (2 a_r): the
    numbers the README states (d 0.35, s 0.02, T_r 0.03, a_r 2.5, lam 0.05, v_0 0.3)."""
    d, s, tr, a, lam, v0 = 0.35, 0.02, 0.03, 2.5, 0.05, 0.3
    for v in (0.5, 1.0, 2.0):
        x = v * tr + v * v / (2 * a)
        want = (math.sqrt((d - s + x) ** 2 - lam * v) - d) / (v - v0)
        assert margin_time(d, v, tr, a, lam, v0, slack=s) == pytest.approx(want, rel=1e-12)
    assert margin_time(d, 1.0, tr, a, lam, v0, slack=s) == pytest.approx(0.233, abs=1e-3)
    assert margin_time(d, 2.0, tr, a, lam, v0, slack=s) == pytest.approx(0.469, abs=1e-3)
    assert margin_time(d, 0.1, tr, a, 0.05, 0.0, slack=s) == 0.0  # the index alone suffices
    assert margin_time(d, 0.2, tr, a, 0.0, 0.3) == math.inf  # needed, but inside the deadband
    with pytest.raises(ValueError):
        margin_time(d, 1.0, tr, 0.0, lam)
    with pytest.raises(ValueError):
        margin_time(d, 1.0, tr, a, lam, slack=0.5)


@settings(max_examples=25, deadline=None)
@given(v_h=st.floats(0.5, 2.0), a_r=st.floats(2.0, 4.0))
def test_margin_time_keeps_d_min_minus_slack_head_on(v_h: float, a_r: float) -> None:
    """The 1-D closed loop of SSA's rows with the shipped lambda 0.05 s and the speed margin
    of `margin_time` (deadband 0.3 m/s) keeps D >= d_min - 2 cm against a part head-on at v_h
    (the same loop without the margin lets a 1 m/s part to ~0.22 m, the test below)."""
    d, s, dt, lam, v0 = 0.35, 0.02, 0.03, 0.05, 0.3
    tau = margin_time(d, v_h, dt, a_r, lam, v0, slack=s)
    assert math.isfinite(tau)
    assert _head_on_loop(d, lam, v_h, a_r, dt, tau=tau, v_0=v0) >= d - s - 1e-3


def test_a_margin_below_margin_time_does_not_keep_it() -> None:
    """Half the margin time lets the 2 m/s part in past d_min - 2 cm (so the test above can
    fail)."""
    tau = margin_time(0.35, 2.0, 0.03, 2.5, 0.05, 0.3, slack=0.02)
    assert _head_on_loop(0.35, 0.05, 2.0, 2.5, tau=0.5 * tau, v_0=0.3) < 0.32
