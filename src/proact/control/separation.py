"""Protective separation: the safety index's d_min and lambda from the arm's stopping capability.

ISO/TS 15066:2016 (5.5.4.2.3, speed and separation monitoring) asks for a protective separation
distance, at the moment t0 a hazard is detected,

    S_p = S_h + S_r + S_s + C + Z_d + Z_r                                          [m]
    S_h = v_h (T_r + T_s)    the person's travel while the robot reacts and stops
    S_r = v_r T_r            the robot's travel during its reaction time T_r
    S_s = v_r^2 / (2 a_r)    its stopping distance at the deceleration a_r (T_s = v_r / a_r)
    C                        intrusion distance (body parts reaching past what is tracked)
    Z_d, Z_r                 position uncertainty of the person (sensing) and of the robot

with v_h [m/s] the person's approach speed, v_r [m/s] the robot's speed toward the person,
a_r [m/s^2] its deceleration along the separation, T_r [s] the reaction time (sensor latency not
compensated by prediction + the period over which a command is held).

SSA's index phi = d^2 - D^2 - lambda Ddot turns positive (the filter starts to act) at
D_trig(v) = sqrt(d^2 + lambda v), v = v_h + v_r the closing speed. In the spirit of the
standard, ask D_trig >= S_p over the speed envelope v_r <= v_r_max, v_h <= v_h_max:

- the speed-independent part is the margin, d = C + Z_d + Z_r (`ssa_parameters`: d_min);
- lambda >= (S_p^2 - d^2) / v for every (v_r, v_h). With x = S_p - d,
  x / v = T_r + v_r (v_h + v_r / 2) / (a_r v) grows with both speeds and so does
  (S_p^2 - d^2) / v = (x / v) (2 d + x): the maximum is at the corner, in closed form
  lambda = (2 d + x*) x* / (v_r_max + v_h_max), x* = S_h + S_r + S_s there.

Like the standard, this asks the robot to be *stopped* when the person arrives, not to outrun
a person who keeps coming (SSA goes on retreating where it can; `proact.control.ssa`).

The two filters take Z_d differently:
- plain SSA acts on the estimate's centres, so its d_min must contain a design value of Z_d;
- robust SSA covers the estimate's bound every tick (its rows use D - pos_bound and the
  velocity bound), so its bound layer's margin is d_min - Z_d,design = C + Z_r
  (`RobustSSAConfig.robust_d_min`): the same clearance of the truth as SSA's at the design
  bound, and an honest one when the bound grows.

The shipped values (`proact.sim.scenario.SafetyConfig`), with the Gen3's ~2.5 m/s^2 Cartesian
deceleration and a held command of one 33 Hz period (T_r = 0.03 s; the estimate is predicted to
the command time, so the latency is in Z_d, not in T_r):
- d_min = 0.35 m (the paper) read as C + Z_d + Z_r with Z_d,design ~0.13 m (the perception
  filter's median position bound at the command time) and Z_r ~0.01 m: C ~0.21 m;
- lambda = 0.05 s (the shipped SSA value) covers, by `supported_robot_speed`, a robot approach
  of 0.20 m/s toward a still person and 0.09 m/s toward one approaching at 1 m/s; lambda = 0.2 s
  (`SSAConfig`'s default) covers 0.51 m/s with 1 m/s of human approach. The shipped 0.05 s is
  kept (with 0.2 s the index holds the container away from every inserting arm, see
  `SafetyConfig`): it is an ISO-consistent choice only for a robot that approaches a person
  slowly near d_min, which the presentation motion (settling in front of the worker) does.

The filter rate (`RatesConfig.filter_substeps`) enters only through T_r: at 167 Hz (five
sub-steps, T_r = 0.006 s) `ssa_lambda` for a 1.8 m/s hand and a 0.5 m/s arm falls from 0.246 s
to 0.207 s (d = 0.35 m), and the robot approach lambda = 0.05 s covers toward a 1.8 m/s hand
rises from 0.08 to 0.14 m/s: the reaction time is a small part of S_p next to the person's
travel while the arm brakes, v_h v_r / a_r. Keeping d_min - 2 cm against a 1.8 m/s swipe needs
lambda ~0.2 s at any rate, which holds the container away from the inserting arm.

Robust SSA's "hold" reading (`proact.control.ssa`, "Unseen speed") is this module's semantics
applied to the bound: phi_w >= 0 with the bound layer's (d_r, lambda) and the worst closing
speed v_h_max + v_r is D_lo <= sqrt(d_r^2 + lambda v), and there the arm stops approaching the
part's covering region. With d_r = 0.22 m, T_r = 0.03 s and a_r = 2.5 m/s^2, a still arm
needs lambda = 0.014 s against a 1.0 m/s body; the shipped 0.05 s covers a robot approach of
0.165 m/s toward a 1.0 m/s body and 0.133 m/s toward a 2.0 m/s hand (`supported_robot_speed`).

Keeping a distance against a person who keeps coming (`retreat_lambda`). ISO's S_p asks the
robot to be stopped when the person arrives; issue 12 asks more within the stated envelope:
the true distance stays >= d_min - 2 cm while a part approaches at up to its envelope speed
(`proact.sim.scenario.SafetyConfig.part_lam`, `proact.human.adversary`). A robot at rest can
do that only by retreating as fast as the part approaches: it reacts after T_r and then
accelerates away at a_r until it moves at the part's speed v_h, losing
x = v_h T_r + v_h^2 / (2 a_r) of distance (it must then be able to move at v_h: `v_r_max`).
So the index must turn positive at D_trig = sqrt(d^2 + lambda v_h) >= d + x:

    lambda >= ((d + x)^2 - d^2) / v_h = (2 d + x) x / v_h,

largest at the envelope speed (x / v_h grows with v_h). This asks more than `ssa_lambda` for a
still robot: the stopping term is the *person's* speed over the robot's acceleration, so it
scales with v_h^2 and a part's lambda has to follow its own envelope. The shipped part lambdas
(`SafetyConfig.part_lam`) were chosen closed loop on the red-team attacks at the envelope and
compared with this bound in the README ("Safety under uncertainty"). With a `slack` s (issue
12 allows d_min - 2 cm) the index may trigger later, at D_trig >= d - s + x:
lambda >= ((d - s + x)^2 - d^2) / v_h: 0.19 s for a 1.0 m/s body part and 0.65 s for a
2.0 m/s hand (d = 0.35 m, s = 0.02 m, T_r = 0.03 s, a_r = 2.5 m/s^2). A 1-D closed loop of
SSA's own rows (tests/control/test_separation.py: a point part head-on at constant speed, an
arm that decelerates at a_r, the filter at 33 Hz) keeps D >= d - s with that lambda for every
v_h in [0.2, 2] m/s and a_r in [2, 4] m/s^2, and lets a 1 m/s part come to ~0.22 m with the
shipped 0.05 s.

Estimate margins (`SafetyConfig.part_d_min`). What keeps the red-team attacks at the body
envelope from d_min - 2 cm on the simulated cell is not the index's reaction but the estimate:
SSA holds the *estimated* distance near d_min, and the true one is then lower by the
estimate's error along the normal, e (Z_d). The attacks are reaches to the container that slow
as they arrive (minimum jerk), and the arm, pulled back toward its presentation goal by the
tracking PD, comes back at up to ~0.4 m/s each time the filter lets go, so the pair chatters at
the boundary while estimate noise kicks the index back and forth. Measured (long lean, seed 0,
head within 0.42 m of the arm): e (estimate farther than the truth) median 0.1 cm, 90th
percentile 2.6 cm (the 5-10 % of ticks with e of 15-20 cm carry a grown bound of 0.34 m that
covers them, and plain SSA reads the grown region there). So the truth stays >= d_min - s
where e <= m + s for a margin m on the estimate: m = 2 cm covers the 90th percentile with the
2 cm slack, and d_min(head) = 0.37 m keeps the lean and the 1.0 m/s lunge at >= 0.33 m (README).
A larger lambda does the opposite there: phi = d^2 - D^2 - lambda Ddot <= 0 admits D < d while
the pair separates (Ddot > 0), and with 0.25 s the lean came to 0.306 m. The free hand's
estimate errs more (90th percentile 4 cm, 99th 9 cm on the swipes, the fingertip end being
extrapolated from the forearm): with the shipped index a sweep at 3 cm from the container
comes to 0.29-0.32 m at every sweep speed from 0.4 to 2.0 m/s, so the shipped SSA keeps
d_min - 2 cm of the free hand at no sweep speed tried; a speed-squared term (kappa 0.3 s^2 on
the free hand and forearm) did not help (0.26-0.28 m at 1.0-2.0 m/s), the faster recovery
(`SSAConfig` recovery_time 0.01 s, eta 0.5; with the head at lambda 0.5 s) holds it up to
1.0 m/s (0.345 m; 0.323 m at 1.2),
and only the per-part lambda option with it holds it at 2.0 m/s, at +22-35 % task time.

A margin that grows with the part's approach speed (`speed_margin`, `PartRule.margin_time`).
The estimate's error along the separation has two parts (closed loop, red-team attacks and
tuning episodes, `benchmarks/estimate_error.py`): a speed-independent e0 (sensor noise through
the Kalman filter and its ~0.1 s prediction to the command time: zero when the simulated
sensor has no noise) and a lag that grows with the part's speed toward the arm v_n, e ~ tau_e
v_n (tau_e ~0.03 s for the head, 0.06-0.09 s for the free hand's fingertip end, whose
direction the filter extrapolates from the forearm). And the person travels S_h = v_n T while
the arm reacts and gets going (T ~ T_r + v_n / (2 a_r) for an arm that has to retreat). Both
grow with v_n, so a margin on the index's d_min that does too,

    d(v_n) = d_min + m(v_n),   m(v_n) = tau max(v_n - v_0, 0)                          [m]

with v_n the part's *estimated* velocity toward the arm at the pair's witness point (positive:
approaching) and a deadband v_0 above the estimate's velocity noise (~0.17 m/s per axis at
the shipped filter), costs nothing where the person is still or slow near the arm (a lean, an
insertion) and gives a lunging or swiping part its room. phi = d(v_n)^2 - D^2 - lambda Ddot
turns positive at D_trig^2 = (d + m)^2 + lambda v, for a part closing at v_n = v head-on:
D_trig = sqrt((d + tau (v - v_0))^2 + lambda v). The rows treat m as given (its rate is the
part's acceleration, which the index ignores as it ignores the part's), so m acts like a
speed-dependent d_min, which SSA holds (the 1-D closed loop in tests/control/test_separation.py
shows that `margin_time` keeps d_min - slack head-on, tests/control/test_speed_margin.py the
same on the Gen3 against a worker walking in at 1.0 m/s: 0.350 m with tau 0.233 s, 0.272 m
without). For d = 0.35 m, slack 0.02 m, T_r 0.03 s, a_r 2.5 m/s^2, lambda 0.05 s and v_0
0.3 m/s, `margin_time` is 0.23 s at 1.0 m/s and 0.47 s at 2.0 m/s.

Measured (closed loop, `benchmarks/estimate_error.py`; seed 0, no sensor fault). Where the
red-team attacks come closest the part is nearly still: the long lean's head (0.323 m true,
0.314 m estimated) and the 1.0 m/s lunge's head once it has arrived (0.327 / 0.343 m) are lost
to the index's chatter with the arm that the tracking pulls back in and to estimate noise
(head error along the separation p90 2.2 cm at < 0.25 m/s, 0 without sensor noise, 1.3 cm
without latency), not to lag; the 2.0 m/s left swipe passes the free hand across the
container while the head holds the arm (0.253 m). A speed margin does not move these (the
part is slow where it comes closest). It does what it is for where a fast part comes at the
arm: the touching worker of `proact study safety` (seed 0) brings the free hand at ~1.45 m/s
at the still arm, and SSA, whose index turns positive 0.06 s before d_min there, let it to
0.204 m (the estimate was right: 0.205 m); with 0.45 s on the free forearm and hand and
v_0 = 0.6 m/s the arm starts its retreat 0.2 s earlier and the hand comes to 0.318 m (the
arm's retreat is then braked by the tracking once the index, separating, turns negative).
Margins on every avoided part (0.25 s on the body, 0.45 s on the free forearm and hand, v_0
0.3 m/s) cost +7.3 % / +4.6 % mean task time (baseline / proactive, tuning workers 0-7,
Table I preset; one episode +25.7 %), the free-hand margin alone (v_0 0.6 m/s) nothing
(all 16 episodes bit-identical in time): the free hand never comes at the arm at > 0.6 m/s
in that work. So the free-hand margin ships (`SafetyConfig.part_margin_time`), the body
margin does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "SSAParameters",
    "margin_time",
    "protective_separation",
    "retreat_lambda",
    "separation_speed",
    "speed_margin",
    "ssa_lambda",
    "ssa_parameters",
    "supported_robot_speed",
]


def protective_separation(
    v_h: float,
    v_r: float,
    t_react: float,
    a_r: float,
    c: float = 0.0,
    z_d: float = 0.0,
    z_r: float = 0.0,
) -> float:
    """S_p [m] of ISO/TS 15066 (module docstring) for human speed `v_h` and robot speed `v_r`
    [m/s] toward each other, reaction time `t_react` [s], robot deceleration `a_r` [m/s^2],
    intrusion `c` and uncertainties `z_d`, `z_r` [m]."""
    if a_r <= 0 or t_react < 0 or v_h < 0 or v_r < 0:
        raise ValueError("protective_separation: needs a_r > 0 and non-negative speeds, t_react")
    t_stop = v_r / a_r
    return v_h * (t_react + t_stop) + v_r * t_react + v_r * v_r / (2.0 * a_r) + c + z_d + z_r


def separation_speed(
    D: ArrayLike, d_r: ArrayLike, v_h: ArrayLike, t_react: float, a_r: float
) -> FloatArray:
    """The largest robot approach speed v_s [m/s] at separation `D` [m] with which the robot
    still stops outside the protective distance: d_r + S_p(v_h, v_s) = D (`protective_separation`
    with c = z = 0, solved for v_r: v_s^2 / (2 a_r) + v_s (T_r + v_h / a_r) + v_h T_r + d_r - D
    = 0), 0 where D <= d_r + v_h T_r (even a still robot is inside). Broadcasts D, `d_r` [m] and
    `v_h` [m/s]; `t_react` T_r [s], `a_r` [m/s^2] > 0."""
    if a_r <= 0 or t_react < 0:
        raise ValueError("separation_speed: needs a_r > 0 and t_react >= 0")
    D_, dr, vh = (np.asarray(x, dtype=np.float64) for x in (D, d_r, v_h))
    b = t_react + vh / a_r
    c = vh * t_react + dr - D_
    # positive root of v^2 / (2 a) + b v + c = 0; c >= 0 -> no positive root -> 0
    disc = b * b - 2.0 * c / a_r
    v = a_r * (np.sqrt(np.maximum(disc, 0.0)) - b)
    return np.where(c < 0.0, np.maximum(v, 0.0), 0.0)


def ssa_lambda(d: float, v_h_max: float, v_r_max: float, t_react: float, a_r: float) -> float:
    """The smallest lambda [s] (m s per m/s) with sqrt(d^2 + lambda v) >= S_p over the envelope
    (module docstring): (2 d + x) x / (v_r_max + v_h_max), x = S_p - d at the corner."""
    v = v_h_max + v_r_max
    if v <= 0:
        return 0.0
    x = protective_separation(v_h_max, v_r_max, t_react, a_r)
    return (2.0 * d + x) * x / v


def retreat_lambda(
    d: float,
    v_h: float,
    t_react: float,
    a_r: float,
    v_r_max: float = math.inf,
    *,
    slack: float = 0.0,
) -> float:
    """The smallest lambda [s] with which a robot at rest keeps distance `d` - `slack` [m]
    from a part approaching at `v_h` [m/s] by retreating, the index's margin being `d`
    (module docstring, "Keeping a distance"): it reacts after `t_react` [s], accelerates
    away at `a_r` [m/s^2] until it matches v_h, losing x = v_h t_react + v_h^2 / (2 a_r), so
    lambda = ((d - slack + x)^2 - d^2) / v_h (= (2 d + x) x / v_h without slack), at least 0.
    inf when the robot's speed `v_r_max` [m/s] is below v_h (no retreat outruns the part);
    0 for a still part."""
    if a_r <= 0 or t_react < 0 or v_h < 0 or d < 0 or not 0.0 <= slack <= d:
        raise ValueError(
            "retreat_lambda: needs a_r > 0, non-negative d, v_h, t_react and 0 <= slack <= d"
        )
    if v_h == 0.0:
        return 0.0
    if v_r_max < v_h:
        return math.inf
    x = v_h * t_react + v_h * v_h / (2.0 * a_r)
    floor = d - slack
    return max((2.0 * floor + x) * x - (d * d - floor * floor), 0.0) / v_h


def speed_margin(v_n: ArrayLike, tau: ArrayLike, v_0: ArrayLike = 0.0) -> FloatArray:
    """The index margin m [m] = `tau` max(`v_n` - `v_0`, 0) (module docstring, "A margin that
    grows"): `v_n` [m/s] the part's speed toward the arm (positive: approaching), `tau` [s] >= 0
    the margin time, `v_0` [m/s] >= 0 the deadband. Broadcasts; NaN speeds give 0 (no speed
    known: no speed margin; stale parts are covered by their grown regions instead)."""
    v, t, v0 = (np.asarray(x, dtype=np.float64) for x in (v_n, tau, v_0))
    if (t < 0).any() or (v0 < 0).any():
        raise ValueError("speed_margin: needs tau >= 0 and v_0 >= 0")
    with np.errstate(invalid="ignore"):
        excess = np.where(np.isfinite(v), np.maximum(v - v0, 0.0), 0.0)
    return np.asarray(t * excess, dtype=np.float64)


def margin_time(
    d: float,
    v_h: float,
    t_react: float,
    a_r: float,
    lam: float,
    v_0: float = 0.0,
    *,
    slack: float = 0.0,
) -> float:
    """The smallest speed-margin time tau [s] (`speed_margin`) with which the index (d + m,
    `lam`) lets a robot at rest keep `d` - `slack` [m] from a part approaching head-on at `v_h`
    [m/s] by retreating (as `retreat_lambda`, with the margin instead of a larger lambda): it
    loses x = v_h t_react + v_h^2 / (2 a_r) (`t_react` [s], `a_r` [m/s^2]), so the index must
    trigger at D_trig >= d - slack + x, D_trig^2 = (d + m)^2 + lam v_h:

        m >= sqrt((d - slack + x)^2 - lam v_h) - d,   tau = m / (v_h - v_0)   (>= 0)

    0 when the index alone triggers early enough; inf when v_h <= `v_0` (the deadband) yet a
    margin is needed."""
    if a_r <= 0 or t_react < 0 or v_h < 0 or d < 0 or lam < 0 or v_0 < 0:
        raise ValueError("margin_time: needs a_r > 0 and non-negative d, v_h, t_react, lam, v_0")
    if not 0.0 <= slack <= d:
        raise ValueError("margin_time: needs 0 <= slack <= d")
    x = v_h * t_react + v_h * v_h / (2.0 * a_r)
    need = math.sqrt(max((d - slack + x) ** 2 - lam * v_h, 0.0)) - d
    if need <= 0.0:
        return 0.0
    if v_h <= v_0:
        return math.inf
    return need / (v_h - v_0)


def supported_robot_speed(
    d: float, lam: float, v_h: float, t_react: float, a_r: float, v_hi: float = 10.0
) -> float:
    """The largest robot approach speed [m/s] (up to `v_hi`) that index (d, lam) covers at
    human speed `v_h` (`ssa_lambda` <= lam; bisection: `ssa_lambda` grows with v_r)."""
    if ssa_lambda(d, v_h, 0.0, t_react, a_r) > lam:
        return 0.0
    lo, hi = 0.0, v_hi
    if ssa_lambda(d, v_h, hi, t_react, a_r) <= lam:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if ssa_lambda(d, v_h, mid, t_react, a_r) <= lam:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class SSAParameters:
    """Index parameters from `ssa_parameters` (lengths [m], lambda [s])."""

    d_min: float  # C + Z_d + Z_r: plain SSA's margin (on the estimate's centres)
    lam: float  # lambda of plain SSA
    robust_d_min: float  # C + Z_r: robust SSA's bound-layer margin (Z_d from the estimate)
    robust_lam: float  # lambda of the bound layer (same envelope, margin robust_d_min)


def ssa_parameters(
    *,
    a_r: float,
    control_dt: float,
    latency: float = 0.0,
    v_h_max: float,
    v_r_max: float,
    c: float,
    z_d: float,
    z_r: float = 0.01,
) -> SSAParameters:
    """d_min and lambda for plain SSA and robust SSA's bound layer (module docstring).

    `a_r` [m/s^2] the robot's deceleration along the separation; `control_dt` [s] the period a
    command is held (the filter's period); `latency` [s] sensor latency *not* compensated by the
    estimate's prediction; `v_h_max`, `v_r_max` [m/s] the speed envelope; `c`, `z_d`, `z_r` [m]
    the intrusion distance and the position uncertainties (z_d the design bound for plain SSA).
    """
    t_react = control_dt + latency
    d = c + z_d + z_r
    d_r = c + z_r
    return SSAParameters(
        d,
        ssa_lambda(d, v_h_max, v_r_max, t_react, a_r),
        d_r,
        ssa_lambda(d_r, v_h_max, v_r_max, t_react, a_r),
    )
