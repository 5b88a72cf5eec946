"""The safe set algorithm (SSA) and robust SSA: the safety controller of the paper.

Each tick, for every robot capsule x avoided human part (the allowed parts of the
`SafetySpec` are not constrained) the safety index phi = d_min^2 - D^2 - lambda Ddot and its
derivative phi_dot = -2 D Ddot - lambda (g . u + c - n . a_h) are evaluated
(`proact.control.safety_index`). Pairs with phi >= -`activation_margin` give one linear
inequality on the joint acceleration u each:

    phi_dot(u) <= b(phi),   b = -eta - phi / tau   if phi >= 0  (the index must decrease)
                            b = -phi / dt          if phi <  0  (phi_{k+1} = phi + dt phi_dot <= 0)

The classical SSA takes b = -eta at phi >= 0; the extra -phi / tau (tau = `recovery_time`)
pulls a positive index back to zero within a few tau instead of at the slow rate eta. phi can
jump above zero although the rows held: the minimum capsule distance is not smooth where the
closest points jump (near-parallel axes, e.g. the container beside the torso), so Ddot jumps.

and the filter solves  u_s = argmin (u_s - u)^T W (u_s - u)  s.t. those rows, the approach-speed
rows below, and the acceleration box of `acceleration_bounds` (|u| <= a_max, v_max after one
step, position-limit braking). W = diag(`weights`), identity by default.

Solving, exactly: if the box projection of u meets every row it is the answer; if one row is
violated and the closed-form projection onto it, u - W^-1 a (a.u - h) / (a^T W^-1 a), lies in the
box and meets the other rows, it is the answer (it solves the relaxed problem, so the full one);
otherwise quadprog (dense active set) solves the QP. The problem is built apart from its
solution: `SSA.build(state, human, dt) -> SSAProblem` holds (G, h) and the box, testable alone;
`solve_projection` solves any such problem.

Safe actions when the problem cannot be solved (never the nominal control):
- a violated row the arm cannot act on -> "degenerate" (a degraded mode, counted): that row is
  a *hazard*: it is dropped, named in `FilterInfo.hazards` and counted in
  `FilterStats.hazard` / `hazard_pairs`, and the others are solved as usual (least-violation
  if they conflict); with `fallback="brake"`, or when no other row is left, maximum braking.
  The nominal is never returned as is in this case unless it already meets every remaining
  row. A row is a hazard when its gradient is zero (e.g. the fixed base link) or when both
  (`hazard_rows`): no acceleration within |u| <= a_max meets it, and the arm's authority
  along it, the largest acceleration sum_j |g_j| a_max_j [m/s^2] it can give the row's
  witness point along the normal, is below `min_authority` (0.1 m/s^2 by default, 4 % of
  the Gen3's ~2.5 m/s^2 Cartesian deceleration). Such rows are typically a shoulder-link
  row (joint 1 turns that link about the vertical: gradients of 1e-6..1e-3 m/rad) with a
  part above or behind the base. Kept, and normalised to unit gradient for the fallback, they
  demanded ~1e5 rad/s^2 and swamped every other row; a row with authority that the arm cannot
  fully meet stays in the fallback, which then does its best on it;
- no u meets all rows within the box -> "infeasible": `fallback="least_violation"` (default)
  solves  min (u - u_nom)^T W (u - u_nom) + rho |s|^2  s.t.  G_n u <= h_n + s, s >= 0, box,
  with the rows normalised to unit gradient norm (so s is an acceleration shortfall [rad/s^2]
  and rho = `slack_weight` makes the violation nearly minimal); `fallback="brake"` brakes;
- an invalid human estimate -> "no_human": maximum braking (`SafetyFilter.filter`).
All are counted in `SafetyFilter.stats`.

Beyond the paper: the table and the floor (`proact.environment`, `SSAConfig.environment`).
Every robot capsule but the exempt ones (base and shoulder links) gets, near the table top (or
the floor beyond the table's footprint), one more index row built like the human rows, with
D its height above the surface, d_min the `clearance` and phi = c^2 - D |D| - lambda Ddot
(`SSA._environment_rows`, after a cheap screen that skips the table when no capsule can be
near it, `SSA._near_environment`). These rows are `kind` `ROW_ENVIRONMENT` with `TABLE` /
`FLOOR` as the second entry of `rows`; `SSAProblem.environment` holds the heights when
computed.

Beyond the paper: approach-speed cap near the allowed parts. Within `approach_distance` [m] of
an allowed part (the working hand and forearm), the speed of the robot witness point toward it
after the step is capped, -g . (dq + u dt) <= v_cap, with v_cap from
`SafetySpec.max_approach_speed(part)` (ISO/TS 15066 Annex A transient-contact figures: 1.3 m/s
for the hand, 1.1 m/s for the forearm, derived in `proact.human.safety_spec`), or
`approach_speed_default` [m/s] when the spec sets none.

Robust SSA (`RobustSSA`): the rows hold for the worst case over the uncertainty the
`HumanEstimate` reports. Assumptions:
1. the true human capsule end points lie within `pos_bound` eps_p [m] of the estimate and their
   velocities within `vel_bound` eps_v [m/s] (the perception filter's contract), and these bounds
   hold over the step;
2. the human witness point accelerates at most `a_h_max` [m/s^2] (default 2 m/s^2, a brisk
   reach; a larger value makes the index more conservative and the problem infeasible sooner);
3. a position error eps_p turns the contact normal by at most eps_p / r (r the axis distance);
   its effect on Ddot is bounded (eps_p / r) |v_rel|; its effect on the control term g . u is
   neglected (first order in eps_p / r times the step's velocity change);
4. with eps_p > 0 the true human witness may lie anywhere on its capsule, so its normal velocity
   is bounded by that of the capsule's end points (exact: the velocity is linear along a
   capsule); the robot witness point shifts by about 2 eps_p (axes not near-parallel), changing
   its velocity by at most 2 eps_p sum|dq| (a link turns at most at sum|dq|);
5. the velocity error changes the drift c by at most (2 |v_tan| eps_v + eps_v^2) / r (exact for
   two points; first order for sliding witness points on segments).
Then with D in [D - eps_p, D + eps_p] and Ddot in [Ddot_lo, Ddot_hi] (these terms added), the
index used is the upper bound phi_r = d_min^2 - max(D - eps_p, 0)^2 - lambda Ddot_lo >= phi_true,
and the row uses the worst -2 D Ddot over the four corners of that box and the drift lowered by the
margin and by a_h_max. phi_r <= 0 implies phi_true <= 0. Plain `SSA` uses eps = 0 and a_h = 0.

Layers (`RobustSSAConfig`; the defaults keep the single bound layer above). The bound layer
may have its own margin `robust_d_min` and lambda `robust_lam`, and `nominal_layer` adds plain
SSA's rows on the centres (the spec's d_min, `lam`): robust SSA is then never less careful than
SSA, and its bound layer guarantees true D >= robust_d_min whatever the bound. Why a smaller
margin is right for the bound layer: plain SSA's d_min must hold a design value of the sensing
uncertainty Z_d, the bound layer takes Z_d from the estimate (`proact.control.separation`).
Two optional tightenings of the terms above, both exact for the stated physics:
`exact_spin` replaces sum|dq| in assumption 4 by the link's angular speed about the normals of
its capsule axis (`capsule_spin`: the witness point slides along the axis, and the turn about
the axis moves no axis point; the container turning on the last joint has ~0 spin), and
`v_h_max` caps the human's worst normal approach speed at the speed envelope (a held keypoint's
velocity bound is v_max + |v|, above what any person does).

Unseen speed (`RobustSSAConfig.unseen_speed`). The estimate's velocity bound is large (2-3 m/s
for a keypoint seen at 30 Hz with 50 ms latency, measured on Table I episodes), so with
"retreat" (the paper's reading) the index is positive ~0.5 m from every part and its rows ask
for tens of m/s^2 of retreat: the problem is infeasible, and robust SSA completed no episode.
With "hold" the velocity bound says what an arm can do about a person who *might* be moving:
not close in. The index and its decrease rows use the estimated velocity (the position bound,
the normal's turn and the witness shift kept: eps_v = 0 in `robust_terms`); the index with the
velocity bound (capped at `v_h_max`) phi_w only triggers `ROW_HOLD` rows where phi_w >= 0,

    -g . (dq + u dt) <= max(0, v - a_b dt),   v = -g . dq,  a_b = `hold_deceleration`,

(the robot witness point's approach speed toward the part does not grow, and decays). That is
the reading of ISO/TS 15066's separation monitoring (`proact.control.separation`): phi_w >= 0 is
D_lo <= sqrt(d^2 + lambda v), the protective distance for closing speed v, where the robot must
stop approaching; it does not ask the robot to outrun the person. With `hold_decrease` False
the bound layer gives only these rows, and the retreating is left to `nominal_layer` (plain
SSA's rows on the centres): robust SSA is then plain SSA plus "never approach a part's covering
region within the protective distance".

Where the "hold" rows start (`RobustSSAConfig.hold_zone`): "index" is phi_w >= 0 above;
"separation" is ISO's protective distance itself, D_lo <= d_r + S_p(v_h, v_r) with
S_p = v_h (T_r + v_r / a_r) + v_r T_r + v_r^2 / (2 a_r) (`proact.control.separation`), v_h the
part's approach cap (`v_h_max`, or each part's `PartRule.speed` with `part_envelope`: 1 m/s for
the head and trunk instead of one 2 m/s for all), v_r >= 0 the robot witness point's approach
speed, T_r = `hold_reaction_time` and a_r = `hold_deceleration` (the rows' own braking, so the
zone and the braking agree). A still arm may then come to d_r + v_h T_r of a covering region
(0.25 m for the body, 0.28 m for a hand) where the index reading kept it at
sqrt(d_r^2 + lambda v_h) (0.39 m at 2 m/s).

Two views (`RobustSSAConfig.nominal_centres`, with `nominal_layer`). The estimate carries two
centres per part (`proact.human.estimate`, "Two centres"): the planning centres, smooth and
best, and the safety-ball centres, the tightest balls known to hold the truth, which may lie
elsewhere, with a bound to match (0.4 m for a piece of the inserting worker's upper arm next
to the container, measured). Without the option both layers read the safety balls, so plain
SSA's layer, whose d_min = C + Z_d + Z_r already holds a design value of the sensing error Z_d,
pushed the arm away from such a ball centre 0.2 m from the container while the planning centre
was 0.42 m away: the container left insertions and the worker waited for it (Table I preset,
tuning worker 0: the worker's "wait" phase 35 % of the episode, 16 % under SSA; task time
+35 %, tuning workers 0-2 +35/+35/+72 %; with the option -5/-3/-1 %). With it each layer reads
what its margin is made for: plain SSA's layer the view plain SSA acts on (the planning
centres; once the data are stale the safety balls inflated by their excess bound,
`stale_inflated`, as for plain SSA), the bound layer the safety balls cut per end. The two
problems are built apart and stacked (`_merge`): robust SSA is then exactly plain SSA's rows
plus "do not close in" on every covering region, never less careful than SSA on its own
input, and the bound layer still covers the truth wherever the safety balls say it may be.

Rest, not creep (`RobustSSAConfig.hold_rest_speed`). A hold row only forbids approaching;
the projection of a nominal that asks to approach keeps its sideways part. An arm settling on
a goal 1-2 cm inside a hold zone (the PD closing the last error toward the inserting worker's
upper arm) then creeps sideways at ~0.03 rad/s, the hold rows come and go with the estimate's
noise, and the container never counts as still (0.02 rad/s for 0.3 s) for the worker to
insert (Table I preset, tuning worker 0: unsettled in 30 % of insert ticks, against 7 % under
SSA). With the option, when a hold row binds, the arm is nearly still and the projection would
keep it so, the command is rest (`braking_control`) wherever rest meets every row: the same
rows hold, so robust SSA stays never less careful than SSA's rows. At the zone's edge the arm
still cycled (tuning worker 0): at rest just outside the zone it gets no row, the PD moves it
(0.02 rad/s in one tick), its own approach speed puts it inside the index's zone, the row
stops it, and so on. `hold_margin` [m] grows the zone in which the rows apply (more rows, never
fewer), so an arm stopped at the edge stays within the rows and rests. Rest, not slide
(`hold_rest_slide`, with `hold_rest_speed`): the rest is taken whenever the nearly still arm's
nominal is cut by a hold row, also where the projection would slide the arm along the rows
faster than `hold_rest_speed` (it used to keep the projection there). A goal inside the zone
(the presentation 0.40-0.43 m from the inserting worker's upper arm, whose covering region
reaches the zone) had the PD pull at 2 rad/s^2 for seconds; the projection slid the container
0.02-0.05 rad/s sideways every few ticks during the insertion, and the worker waited for it to be
still (Table I preset, tuning worker 5: insert phase 36.7 s against SSA's 26.2 s, task time
+12.5 %). Rest, not slide, with `hold_margin` 0.02 m (the shipped pair; the margin, worse
on its own on tuning worker 0 before, now keeps a resting arm inside the rows' band, so the
zone's edge no longer lets it go every few ticks): tuning worker 5 -1.1 %, and none of
tuning workers 0-18 above +10 % of SSA's task time (the largest +8.8 %; with neither 5 at
+12.5 %, with the slide rule alone 15 at +12.5 %). Measured once on Table I's evaluation
workers 0-29 it did not carry over: 27 of 30 within 10 % (workers 8, 22, 27: +15.7, +11.3,
+24.6 %), mean +1.6 % [-0.6, +4.1] (before: 28 of 30, +0.8 % [-1.0, +2.9]).

Hold, not fight (`RobustSSAConfig.hold_no_fight`). The presenter backs the presentation off
when the filter keeps changing the command at one goal (a leaning worker,
`proact.planning.presenter`). The hold rows bind at every insertion (the worker's upper arm at
the hole), so robust SSA's changes made it back off during insertions (tuning worker 2: four
same-surface goal changes, each moving the container under the worker's block; +14 % task
time). With the option (`FilterInfo.fight`) only a change plain SSA's own rows or the box
would make counts as a fight. Its cost: the backoff no longer comes from the hold rows alone,
so the presentation stays where plain SSA's would; the red team's 1.8 m/s left swipe without a
sensor fault then comes to 0.251 m of the arm under robust SSA (0.357 m without the option;
SSA 0.239 m). Counting only the rest ticks as no fight gave the same 0.251 m.

Per-end bounds (`RobustSSAConfig.per_end_bounds`): an estimate may bound each capsule end
separately (`HumanEstimate.bound_a`, `bound_b`); `split_per_end` cuts such a part into
sub-capsules that together cover the tapered capsule of radius r + (1 - t) e_a + t e_b, so a
well-seen shoulder is not inflated by an occluded elbow. The pieces are ordinary capsules:
distances, gradients and drifts are those of `proact.control.safety_index` (tested there).

Discrete time: u is held for dt, so the continuous-time decrease holds to O(dt^2) per step; the
closed-loop tests state the tolerance they allow.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Literal, NamedTuple

import numpy as np
import quadprog
from numpy.typing import NDArray
from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from proact.config import Config
from proact.control import _pair_kernel
from proact.control.base import (
    FilterInfo,
    FilterStatus,
    HumanColumns,
    RobotState,
    SafetyFilter,
    acceleration_bounds,
    braking_control,
    human_columns,
    stale_inflated,
)
from proact.control.safety_index import (
    PairGeometry,
    PairState,
    SafetyIndex,
    capsule_spin,
    coasting_point_acceleration,
    robust_terms,
)
from proact.control.separation import separation_speed, speed_margin
from proact.environment import (
    DEFAULT_ENVIRONMENT,
    EnvironmentConfig,
    RobotEnvironment,
    environment_capsules,
    robot_environment,
)
from proact.errors import ConfigError
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.robot.model import Robot

__all__ = [
    "SSA",
    "RobustSSA",
    "RobustSSAConfig",
    "SSAConfig",
    "SSAProblem",
    "SolveResult",
    "hazard_rows",
    "solve_projection",
    "split_per_end",
]

FloatArray = NDArray[np.float64]
_Layers = Literal["all", "centres", "bounds"]  # which index layers `SSA._build` uses

_GRAD_EPS = 1e-9  # rows with a smaller gradient norm have no control authority
ROW_INDEX, ROW_APPROACH, ROW_ENVIRONMENT, ROW_HOLD = 0, 1, 2, 3  # `SSAProblem.kind`
TABLE, FLOOR = -1, -2  # `SSAProblem.rows[:, 1]` of an environment row


class SSAConfig(Config):
    """Settings of the SSA filter (units in the comments).

    Defaults: lambda = 0.2 m s puts the phi = 0 boundary for a pair closing at 1 m/s at
    D = sqrt(d_min^2 + lambda) = 0.57 m for d_min = 0.35 m, i.e. 0.22 m of braking room; the
    Gen3's ~2.5 m/s^2 Cartesian deceleration (a_max 4.9 rad/s^2 at ~0.5 m lever) stops from
    1 m/s in 0.2 m (the paper gives no value). eta = 0.02 m^2/s is a small
    strict-decrease margin; recovery_time tau = 0.1 s (see the module docstring).
    """

    lam: float = Field(0.2, ge=0.0)  # [m s] lambda of the safety index
    eta: float = Field(0.02, ge=0.0)  # [m^2/s] required decrease rate when phi >= 0
    recovery_time: float = Field(0.1, gt=0.0)  # [s] tau: at phi > 0 also decrease by phi / tau
    activation_margin: float = Field(0.05, ge=0.0)  # [m^2] pairs with phi >= -margin get a row
    drift: Literal["analytic", "finite_difference", "none"] = "analytic"
    fd_step: float = Field(1e-6, gt=0.0, le=1e-2)  # [s] step of the finite-difference drift
    weights: tuple[float, ...] | None = None  # (dof,) diagonal of W; None: identity
    fallback: Literal["least_violation", "brake"] = "least_violation"
    slack_weight: float = Field(1e6, gt=0.0)  # rho of the least-violation QP
    approach_cap: bool = True  # cap the approach speed toward allowed parts
    approach_distance: float = Field(0.15, ge=0.0)  # [m] the cap applies below this distance
    approach_speed_default: float | None = Field(None, gt=0.0)  # [m/s] when the spec has none
    position_margin: float = Field(0.02, ge=0.0)  # [rad] kept from bounded joint limits
    tol: float = Field(1e-9, ge=0.0)  # feasibility tolerance of a row
    # [m/s^2] a row that no |u| <= a_max meets and along which the arm cannot accelerate its
    # witness point by this much is a hazard, not a constraint (module docstring)
    min_authority: float = Field(0.1, ge=0.0)
    # the table and the floor (None: no environment rows)
    environment: EnvironmentConfig | None = DEFAULT_ENVIRONMENT
    # [m^2] a capsule gets a table row when its index is >= -margin (D < 0.1 m at rest; the
    # human pairs' activation_margin is scaled for d_min = 0.35 m and would put a row on every
    # capsule within 0.22 m of the table). One 33 Hz step changes the index by
    # dt |phi_dot| = dt |2 |D| Ddot + lambda Dddot|: 0.006 m^2 from the first term at 0.1 m and
    # 1 m/s; a capsule diving faster gets its row later, the recovery term then pulls it back.
    environment_margin: float = Field(0.01, ge=0.0)
    # How plain SSA consumes the estimate (`SafetyFilter.safety_view`): data up to
    # `fresh_age` [s] old are fresh (the default sensor's 0.05 s latency + the 0.03 s control
    # period + up to four 30 Hz frames dropped; at 0.15 s, two frames, the 2 % frame drops
    # alone inflated often enough to slow the demo from 63 to 84 s, measured); older, each part
    # whose bound is above its fresh level [m] (the median bound at the time the command
    # applies under the default sensor: 0.105 m for the body parts, 0.205 m for the hands,
    # whose far end adds the forearm's direction error)
    # is inflated by the excess, a lost person's parts by their whole bound, by at most
    # `max_inflation` [m] (beyond ~1 m the region covers the arm's reach: nothing the filter
    # does keeps clear of all of it; the fail-safe's retreat is what is left).
    fresh_age: float = Field(0.25, ge=0.0)
    fresh_bound: float = Field(0.105, ge=0.0)
    fresh_bound_hand: float = Field(0.205, ge=0.0)
    max_inflation: float = Field(1.0, ge=0.0)


class RobustSSAConfig(SSAConfig):
    """SSA settings plus those of robust SSA's layers (module docstring, "Layers").

    `robust_d_min` [m] and `robust_lam` [m s] are the bound layer's margin and lambda (None:
    the spec's d_min, resp. `lam`); with `nominal_layer` plain SSA's rows on the centres, with
    the spec's d_min and `lam`, are added. Values from `proact.control.separation`.
    """

    a_h_max: float = Field(2.0, ge=0.0)  # [m/s^2] worst human witness-point acceleration
    r_min: float = Field(0.05, gt=0.0)  # [m] floor of the axis distance in eps_p / r
    robust_d_min: float | None = Field(None, gt=0.0, le=2.0)  # [m] the bound layer's d_min
    robust_lam: float | None = Field(None, ge=0.0)  # [m s] the bound layer's lambda
    nominal_layer: bool = False  # also plain SSA's rows on the centres
    # the robot witness point's velocity change under a shift along its capsule axis from the
    # link's angular speed about the normal of that axis (else the bound sum|dq|)
    exact_spin: bool = False
    # [m/s] no human point approaches faster than this (the speed envelope of the estimate's
    # contract); None: only the estimate's velocity bound limits it
    v_h_max: float | None = Field(None, gt=0.0)
    # cap each avoided part's approach at its own speed envelope (`PartRule.speed`, e.g. 1 m/s
    # for the head and trunk) where the spec gives one, below `v_h_max`: the "do not close in"
    # rows then start at each part's own protective distance (`proact.control.separation`)
    part_envelope: bool = False
    # How the human's unseen speed (the velocity bound) enters ("Unseen speed" in the module
    # docstring): "retreat" puts it in the index and its rows (the worst case must decrease,
    # which asks the arm to outrun a person who might be moving); "hold" keeps the index and
    # its decrease rows on the estimated velocity (with the position bound) and turns the
    # worst case over the velocity bound into "do not close in": wherever the index with the
    # velocity bound is >= 0, the robot witness point's approach speed toward the part must
    # not grow and decays at `hold_deceleration` [m/s^2] per step.
    unseen_speed: Literal["retreat", "hold"] = "retreat"
    # With "hold": whether the bound layer also keeps its decrease rows (on the estimated
    # velocity); False: it only gives "do not close in" rows (use with `nominal_layer`, whose
    # rows on the centres then do the retreating, as in plain SSA)
    hold_decrease: bool = True
    hold_deceleration: float = Field(1.0, gt=0.0)  # [m/s^2]
    # Where "hold" rows start ("Unseen speed" in the module docstring): "index", where the
    # bound layer's index with the velocity bound is >= 0 (D_lo^2 <= d_r^2 + lambda v); or
    # "separation", within ISO/TS 15066's protective distance itself, D_lo <= d_r +
    # S_p(v_h, v_r) (`proact.control.separation.protective_separation`) with v_h the part's
    # approach cap (`v_h_max`, per part with `part_envelope`), v_r the robot witness point's
    # approach speed, `hold_reaction_time` T_r [s] and a_r = `hold_deceleration`: a still arm
    # may come to d_r + v_h T_r of a covering region, a moving one stops in time.
    hold_zone: Literal["index", "separation"] = "index"
    hold_reaction_time: float = Field(0.03, ge=0.0, le=1.0)  # [s]
    # What approach speed a "hold" row still allows ("Unseen speed" in the module docstring):
    # "none", no approach at all; "separation", ISO/TS 15066's speed and separation monitoring
    # read the other way round: the robot witness point may approach a covering region at up to
    # the speed v_s(D_lo) from which it still stops outside the protective distance while the
    # part comes at its cap v_h, d_r + S_p(v_h, v_s) = D_lo (`separation_speed`); 0 within
    # d_r + v_h T_r. Without it a still arm whose PD settles toward a part (mm/s) is held and
    # projected sideways, and the container never comes to rest for the worker to insert.
    hold_allowance: Literal["none", "separation"] = "none"
    # [rad/s] "Rest, not creep" (module docstring): when a hold row binds the nominal, the arm
    # is slower than this on every joint and the projected command would leave it so, the
    # filter commands rest (`braking_control`, an exact 0 for an arm at rest) wherever rest
    # meets every row. None: the projection always (the arm creeps sideways along the row).
    # 0.02: the container's settle speed (`proact.sim.world`). Like `hold_no_fight` and
    # `hold_margin` it acts only where there are hold rows (unseen_speed "hold").
    hold_rest_speed: float | None = Field(0.02, gt=0.0, le=1.0)
    # "Rest, not slide" (module docstring, "Rest, not creep"): with `hold_rest_speed`, rest
    # also where the projection would slide the nearly still arm sideways along the hold rows
    # faster than `hold_rest_speed` (the PD pulling toward a goal inside the zone); False:
    # rest only where the projection itself would leave the arm that slow.
    hold_rest_slide: bool = True
    # [m] the hold rows start this much farther out than the zone ("Rest, not creep"): an arm
    # the rows stopped at the zone's edge stays inside the rows' band and rests there, where
    # without it the zone's edge (it moves with the arm's own approach speed in the index)
    # lets it go and stops it again every other tick (0: none). Like `hold_rest_speed` it acts
    # only with hold rows (unseen_speed "hold", hold_zone "index")
    # (0.02: Table I preset, tuning workers 0-18 with `hold_rest_slide`, none above +10 % of
    # SSA's task time; without it workers 0 and 15 +9.4 / +12.5 %, "Rest, not creep")
    hold_margin: float = Field(0.02, ge=0.0, le=0.2)
    # "Hold, not fight" (module docstring): the hold rows alone changing the command is not a
    # fight over the goal for the presenter's conflict test (`FilterInfo.fight`); False: every
    # change is one (the presentation backs off whenever a hold row binds for long enough).
    hold_no_fight: bool = True
    # With `nominal_layer`: plain SSA's layer acts on what plain SSA acts on (the planning
    # centres `capsules`; stale parts inflated, `stale_inflated`) and the bound layer on the
    # safety balls ("Two views" in the module docstring). False: both on the safety balls.
    nominal_centres: bool = False

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The dump, without the "rest, not creep" / "hold, not fight" keys while they are the
        defaults: an episode's meta holds its scenario's dump (fingerprinted bit for bit in
        tests/data/identity, whose presets run plain SSA), so a default scenario's meta stays
        what it was before the keys existed; a changed value is written (and read back)."""
        out: dict[str, Any] = handler(self)
        for key, default in _DEFAULT_SETTLE.items():
            if key in out and out[key] == default:
                del out[key]
        return out

    @model_validator(mode="after")
    def _separation_needs_a_speed(self) -> RobustSSAConfig:
        if self.hold_zone == "separation" and self.v_h_max is None:
            raise ValueError("hold_zone 'separation' needs v_h_max (the human approach cap)")
        if self.hold_allowance == "separation" and self.v_h_max is None:
            raise ValueError("hold_allowance 'separation' needs v_h_max (the human approach cap)")
        if self.nominal_centres and not self.nominal_layer:
            raise ValueError("nominal_centres needs nominal_layer (plain SSA's layer)")
        return self

    # Per-end position bounds (`HumanEstimate.bound_a`, `bound_b`): a part whose two ends' bounds
    # differ by more than `per_end_step` [m] is covered by up to `per_end_pieces` sub-capsules
    # (`split_per_end`) instead of one capsule with the larger bound. No effect on an estimate
    # without per-end bounds.
    per_end_bounds: bool = True
    per_end_step: float = Field(0.05, gt=0.0)  # [m]
    per_end_pieces: int = Field(4, ge=1, le=16)


_DEFAULT_SETTLE: dict[str, object] = {
    "hold_rest_speed": 0.02,
    "hold_no_fight": True,
    "hold_margin": 0.02,
    "hold_rest_slide": True,
}


class SSAProblem(NamedTuple):
    """One tick's QP: min (u - u_nom)^T W (u - u_nom) s.t. G u <= h, lo <= u <= hi.

    `rows` (k, 2) holds (robot capsule, human capsule) per row (`TABLE` / `FLOOR` in place of
    the human capsule for an environment row), `kind` (k,) `ROW_INDEX` (0) for a human
    safety-index row, `ROW_APPROACH` (1) for an approach-speed row, `ROW_ENVIRONMENT` (2) for
    a table/floor row, `ROW_HOLD` (3) for robust SSA's "do not close in" row; `pairs` is the
    evaluation against every human capsule of the estimate, `avoid` the indices of the avoided
    ones and `phi` (n, len(avoid)) their index.
    `authority` (k,) [m/s^2] is the largest acceleration the arm can give a row's witness point
    along its normal within |u| <= a_max (inf for approach rows), `hazard` (k,) marks the rows
    the solver drops and reports (`hazard_rows`), `environment` the table/floor heights (None
    when the filter has no environment).
    """

    G: FloatArray  # (k, dof)
    h: FloatArray  # (k,)
    lo: FloatArray  # (dof,) [rad/s^2]
    hi: FloatArray  # (dof,)
    rows: NDArray[np.intp]  # (k, 2)
    kind: NDArray[np.intp]  # (k,)
    pairs: PairState | None
    avoid: NDArray[np.intp]  # (m_avoided,) human capsule indices of the avoided parts
    phi: FloatArray  # (n, m_avoided) [m^2] (robust upper bound for RobustSSA)
    authority: FloatArray  # (k,) [m/s^2]
    hazard: NDArray[np.bool_]  # (k,)
    environment: RobotEnvironment | None = None


def hazard_rows(
    G: FloatArray,
    h: FloatArray,
    authority: FloatArray,
    a_max: FloatArray,
    min_authority: float,
    tol: float = 1e-9,
) -> NDArray[np.bool_]:
    """Rows (k,) of G u <= h that are hazards: no |u| <= a_max (dof,) meets them
    (sum_j |G_ij| a_max_j < -h_i, the largest decrease of G_i u) and their `authority` (k,)
    [m/s^2] is below `min_authority`. Such a row is counted and reported, not solved: the arm
    cannot act on it, and normalised to unit gradient it would demand an acceleration of
    -h_i / |G_i| (~1e5 rad/s^2 for a shoulder-link row) that swamps every other row."""
    if G.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    reach = np.abs(G) @ a_max
    return np.asarray((authority < min_authority) & (reach < -h - tol))


class SolveResult(NamedTuple):
    u: FloatArray  # (dof,)
    status: FilterStatus
    solver: str
    violation: float  # largest normalised row violation of u [rad/s^2]


@lru_cache(maxsize=8)
def _box_rows(dof: int) -> FloatArray:
    """[I; -I] (2 dof, dof): the box as rows of C^T x >= b (built once per dof)."""
    m = np.concatenate([np.eye(dof), -np.eye(dof)])
    m.flags.writeable = False
    return m


@lru_cache(maxsize=8)
def _ones(dof: int) -> FloatArray:
    o = np.ones(dof)
    o.flags.writeable = False
    return o


def _normalise(G: FloatArray, h: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    norm = np.sqrt(np.vecdot(G, G))
    safe = np.where(norm > _GRAD_EPS, norm, 1.0)
    return G / safe[:, None], h / safe, norm


def solve_projection(
    u_nom: FloatArray,
    G: FloatArray,
    h: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    *,
    weights: FloatArray | None = None,
    fallback: Literal["least_violation", "brake"] = "least_violation",
    brake: FloatArray | None = None,
    slack_weight: float = 1e6,
    tol: float = 1e-9,
    hazard: NDArray[np.bool_] | None = None,
) -> SolveResult:
    """argmin (u - u_nom)^T W (u - u_nom) s.t. G u <= h (k, dof), lo <= u <= hi (module docstring).

    `brake` (dof,) is the braking control used for degenerate rows and `fallback="brake"`.
    Rows marked in `hazard` (k,) are dropped like rows without gradient (`hazard_rows`): the
    status is then "degenerate" and the other rows are solved as usual.
    """
    dof = u_nom.shape[0]
    if G.shape[0] == 0:
        return SolveResult(np.minimum(np.maximum(u_nom, lo), hi), "idle", "none", 0.0)
    if hazard is None or not hazard.any():
        # The box projection meets every row by more than rounding: what the test below on the
        # normalised rows would find (`_pair_kernel.box_meets_rows`; False: not proven).
        u_box = np.minimum(np.maximum(u_nom, lo), hi)
        if _pair_kernel.box_meets_rows(G, h, u_box, tol):
            return SolveResult(u_box, "idle", "none", 0.0)
    w = _ones(dof) if weights is None else weights
    brake_u = np.minimum(np.maximum(np.zeros(dof) if brake is None else brake, lo), hi)
    Gn, hn, norm = _normalise(G, h)
    dead = norm <= _GRAD_EPS
    if hazard is not None:
        dead = dead | hazard
    degenerate = bool((h[dead] < -tol).any())
    if dead.any():
        Gn, hn = Gn[~dead], hn[~dead]
    if degenerate and (fallback == "brake" or Gn.shape[0] == 0):
        v = float(np.max(np.maximum(Gn @ brake_u - hn, 0.0), initial=0.0))
        return SolveResult(brake_u, "degenerate", "brake", v)
    ok_status: FilterStatus = "degenerate" if degenerate else "active"
    u_c = np.minimum(np.maximum(u_nom, lo), hi)
    viol = Gn @ u_c - hn
    if (viol <= tol).all():
        return SolveResult(u_c, "degenerate" if degenerate else "idle", "none", 0.0)
    # One violated row: closed-form projection of u_nom onto it.
    if int((viol > tol).sum()) == 1:
        i = int(np.argmax(viol))
        a = Gn[i]
        ex = a @ u_nom - hn[i]
        u = u_nom - (a / w) * (max(ex, 0.0) / float(a @ (a / w)))
        box_ok = bool(np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12))
        if box_ok and bool(np.all(Gn @ u - hn <= tol)):
            return SolveResult(np.minimum(np.maximum(u, lo), hi), ok_status, "closed_form", 0.0)
    # Several rows or the box binds: quadprog on  C^T x >= b.
    W = np.diag(w)
    C = np.concatenate([-Gn, _box_rows(dof)], axis=0).T
    b = np.concatenate([-hn, lo, -hi])
    try:
        x = quadprog.solve_qp(W, w * u_nom, C, b, 0)[0]
    except ValueError:
        x = None
    if x is not None:
        v = float(np.max(Gn @ x - hn, initial=0.0))
        if v <= max(tol, 1e-7):
            u = np.minimum(np.maximum(x, lo), hi)
            return SolveResult(u, ok_status, "quadprog", max(v, 0.0))
    if fallback == "brake":
        v = float(np.max(np.maximum(Gn @ brake_u - hn, 0.0), initial=0.0))
        return SolveResult(brake_u, "infeasible", "brake", v)
    k = Gn.shape[0]
    H = np.zeros((dof + k, dof + k))
    H[:dof, :dof] = W
    H[dof:, dof:] = slack_weight * np.eye(k)
    a_lin = np.concatenate([w * u_nom, np.zeros(k)])
    C2 = np.zeros((dof + k, 2 * k + 2 * dof))
    C2[:dof, :k] = -Gn.T
    C2[dof:, :k] = np.eye(k)
    C2[dof:, k : 2 * k] = np.eye(k)
    C2[:dof, 2 * k : 2 * k + dof] = np.eye(dof)
    C2[:dof, 2 * k + dof :] = -np.eye(dof)
    b2 = np.concatenate([-hn, np.zeros(k), lo, -hi])
    try:
        x2 = quadprog.solve_qp(H, a_lin, C2, b2, 0)[0]
        u = np.clip(x2[:dof], lo, hi)
    except ValueError:  # numerically hopeless: brake
        u = brake_u
    v = float(np.max(np.maximum(Gn @ u - hn, 0.0), initial=0.0))
    return SolveResult(u, "degenerate" if degenerate else "infeasible", "least_violation", v)


class SSA(SafetyFilter):
    """Safe set algorithm on the paper's safety index (module docstring)."""

    config: SSAConfig

    def __init__(self, robot: Robot, spec: SafetySpec, config: SSAConfig | None = None) -> None:
        cfg = config if config is not None else self._default_config()
        super().__init__(robot, spec, cfg)
        self.index = SafetyIndex(robot, cfg.lam, drift=cfg.drift, fd_step=cfg.fd_step)
        if cfg.weights is None:
            self._w = np.ones(robot.dof)
        else:
            w = np.asarray(cfg.weights, dtype=np.float64)
            if w.shape != (robot.dof,) or not (w > 0).all():
                raise ConfigError(
                    f"{type(self).__name__}: weights need {robot.dof} positive values, "
                    f"got {list(cfg.weights)}"
                )
            self._w = w
        self._columns: dict[tuple[tuple[str, ...] | None, int], HumanColumns] = {}
        self._fresh: dict[tuple[str, tuple[str, ...]], FloatArray] = {}
        self._no_rows = (
            np.zeros((0, robot.dof)),
            np.zeros(0),
            np.zeros((0, 2), dtype=np.intp),
            np.zeros(0, dtype=np.intp),
            np.zeros(0),
            np.zeros(0, dtype=bool),
        )
        for arr in self._no_rows:
            arr.flags.writeable = False
        self._no_phi = np.zeros((robot.n_capsules, 0))
        self._no_phi.flags.writeable = False
        self._a_cap = np.minimum(robot.a_max, 1e6)  # finite stand-in for an unlimited joint
        self._a_cap.flags.writeable = False
        self._env_capsules = (
            np.zeros(0, dtype=np.intp)
            if cfg.environment is None
            else environment_capsules(robot, cfg.environment)
        )
        # The compiled index screen (`_pair_kernel.index_screen`) stands in for plain SSA's
        # index layer only: a subclass with its own layers (robust SSA) keeps the NumPy path.
        self._plain_index = type(self)._index_layers is SSA._index_layers
        self._screen_cols: dict[int, tuple[HumanColumns, FloatArray, FloatArray | None]] = {}
        self._screen: tuple[FloatArray, _pair_kernel.IndexScreen] | None = None
        radii = np.asarray([c.radius for c in robot.capsule_specs], dtype=np.float64)
        self._env_lift = np.full(robot.n_capsules, -np.inf)  # exempt: never the lowest
        self._env_lift[self._env_capsules] = radii[self._env_capsules]
        self._r_max = float(radii.max(initial=0.0))

    @staticmethod
    def _default_config() -> SSAConfig:
        return SSAConfig()

    # ------------------------------------------------------------------ the estimate consumed
    covers_bounds = False  # the paper's SSA acts on the centres: stale parts come inflated

    def inflation_cap(self) -> float:
        return self.config.max_inflation

    def fresh_age(self) -> float:
        return self.config.fresh_age

    def fresh_bound(self, human: HumanEstimate) -> FloatArray:
        """(n,) [m] `fresh_bound`, `fresh_bound_hand` for the hands (of every person)."""
        names = human.capsules.names or ()
        key = ("fresh", names)
        got = self._fresh.get(key)
        if got is None or got.shape[0] != len(human.capsules):
            cfg = self.config
            got = np.array(
                [cfg.fresh_bound_hand if n.split("#")[0].endswith("_hand") else cfg.fresh_bound
                 for n in names] if names else np.full(len(human.capsules), cfg.fresh_bound),
                dtype=np.float64,
            )  # fmt: skip
            self._fresh[key] = got
        return got

    def _human_columns(self, human: HumanEstimate) -> HumanColumns:
        key = (human.capsules.names, len(human.capsules))
        cols = self._columns.get(key)
        if cols is None:
            cols = human_columns(self.spec, key[0], key[1])
            default = self.config.approach_speed_default
            cap = np.where(
                np.isnan(cols.speed_cap), np.inf if default is None else default, cols.speed_cap
            )
            # Keep only allowed parts that have a finite cap; store the resolved caps, and the
            # avoided parts' lambdas (the filter's own where the spec sets none).
            keep = np.isfinite(cap)
            lam = np.where(np.isnan(cols.lam), self.index.lam, cols.lam)
            lam.flags.writeable = False
            cols = cols._replace(allow=cols.allow[keep], speed_cap=cap[keep], lam=lam)
            self._columns[key] = cols
        return cols

    # ------------------------------------------------------------------ uncertainty hook
    def _index_layers(
        self,
        pairs: PairState,
        geo: PairGeometry,
        av: NDArray[np.intp],
        d_min: FloatArray,
        human: HumanEstimate,
        dq: FloatArray,
        lam: float | FloatArray,
        layers: _Layers = "all",
    ) -> tuple[_IndexTerms, ...]:
        """The index layers over the human capsules `av` of the evaluation `pairs`: each its
        phi (n, len(av)), its lambda and the pieces of its rows' worst -2 D Ddot and drift
        reduction (`_IndexTerms`). Plain SSA has one layer (the centres, no bounds) whatever
        `layers` asks. `lam` [s] is the lambda of each avoided column (len(av),), or one for
        all (`_part_lam`)."""
        D, Ddot = pairs.D[:, av], pairs.Ddot[:, av]
        phi = self.index.compute_barrier(D, Ddot, d_min, lam)
        cols = self._human_columns(human)
        kappa = self._part_kappa(cols)
        if kappa is not None:  # + kappa max(-Ddot, 0)^2 (`PartRule.kappa`)
            closing = np.maximum(-Ddot, 0.0)
            phi = phi + kappa[None, :] * closing * closing
        if bool((cols.margin_time > 0.0).any()):  # d_min -> d_min + m (`PartRule.margin_time`)
            m = _speed_margin(pairs, av, human, cols)
            phi = phi + (2.0 * np.asarray(d_min)[None, :] + m) * m
        return (_IndexTerms(phi, D, D, Ddot, Ddot, None, lam, kappa=kappa),)

    def _part_kappa(self, cols: HumanColumns) -> FloatArray | None:
        """kappa [s^2] per avoided column (`PartRule.kappa`), None when no part has one."""
        return cols.kappa if bool((cols.kappa > 0.0).any()) else None

    def _part_lam(self, cols: HumanColumns) -> float | FloatArray:
        """lambda [s] per avoided column (`SafetySpec` `PartRule.lam`, else `SSAConfig.lam`),
        or the single float when every column has the filter's own (the paper's index)."""
        lam = cols.lam
        if lam.size == 0 or bool((lam == self.index.lam).all()):
            return self.index.lam
        return lam

    # ------------------------------------------------------------------ problem
    def build(self, state: RobotState, human: HumanEstimate, dt: float) -> SSAProblem:
        """The tick's QP pieces (G, h) and box; no solving."""
        return self._build(state, human, dt)

    def _build(
        self,
        state: RobotState,
        human: HumanEstimate,
        dt: float,
        layers: _Layers = "all",
        extras: bool = True,
    ) -> SSAProblem:
        """`build` with the index layers `layers` (`_index_layers`) and, with `extras`, the
        approach-speed and table/floor rows."""
        cfg = self.config
        lo, hi = acceleration_bounds(
            self.robot, state.q, state.dq, dt, position_margin=cfg.position_margin
        )
        cols = self._human_columns(human)
        G_parts: list[FloatArray] = []
        h_parts: list[FloatArray] = []
        rows: list[NDArray[np.intp]] = []
        kinds: list[NDArray[np.intp]] = []
        auth: list[FloatArray] = []
        everything: PairState | None = None
        phi = self._no_phi
        want_cap = extras and cfg.approach_cap and cols.allow.size > 0
        av = cols.avoid
        self._screen = None
        only_approach = True  # every row so far an approach row (never a hazard: authority inf)
        if av.size or want_cap:
            everything, geo = self.index.evaluate(
                state.q, state.dq, human.capsules, human.vel_a, human.vel_b
            )
            screen = self._index_screen(everything, cols, human, want_cap)
            if screen is not None and not screen.candidate:
                # No pair has a row: the layer's phi is all `_index_layers` would give (equal
                # bit for bit), and the loop below would only skip it.
                phi = screen.phi
                self._screen = (phi, screen)
            elif av.size:
                only_approach = False
                part_lam = self._part_lam(cols)
                terms_all = self._index_layers(
                    everything, geo, av, cols.d_min, human, state.dq, part_lam, layers
                )
                phi = terms_all[0].phi
                for terms in terms_all:
                    if terms is not terms_all[0]:
                        phi = np.maximum(phi, terms.phi)
                    if terms.hold_phi is not None:
                        hold = self._hold_rows(terms, everything, av, state.dq, dt)
                        if hold is not None:
                            G_parts.append(hold[0])
                            h_parts.append(hold[1])
                            rows.append(hold[2])
                            kinds.append(np.full(hold[2].shape[0], ROW_HOLD, dtype=np.intp))
                            auth.append(hold[3])
                    cand = terms.phi >= -cfg.activation_margin
                    if not cand.any():
                        continue
                    ii, jj = np.nonzero(cand)
                    avj = av[jj]
                    c = self._drift(state, human, everything, geo, cand, ii, jj)
                    p = terms.phi[ii, jj]
                    bound = np.where(p >= 0.0, -cfg.eta - p / cfg.recovery_time, -p / dt)
                    # the rows' lambdas: one for all, or each row's part's (k,)
                    lam = terms.lam if isinstance(terms.lam, float) else terms.lam[jj]
                    if terms.kappa is not None:
                        # d/dt kappa max(-Ddot, 0)^2 = -2 kappa max(-Ddot, 0) Dddot: the row's
                        # lambda grows with the closing speed
                        closing = np.maximum(-terms.Ddot_lo[ii, jj], 0.0)
                        lam = lam + 2.0 * terms.kappa[jj] * closing
                    # phi_dot = worst(-2 D Ddot) - lam (g.u + c - cut) <= bound
                    g = everything.grad[ii, avj]
                    G_parts.append(-(lam if isinstance(lam, float) else lam[:, None]) * g)
                    if terms.drift_cut is not None:
                        c = c - terms.drift_cut[ii, jj]
                    h_parts.append(bound - _worst_2DDdot(terms, ii, jj) + lam * c)
                    rows.append(_row_pairs(ii, avj))
                    kinds.append(np.full(ii.size, ROW_INDEX, dtype=np.intp))
                    auth.append(np.abs(g) @ self._a_cap)
            if want_cap:
                al = cols.allow
                cap = cols.speed_cap  # resolved: finite caps of the allowed parts in `al`
                if screen is not None:
                    near = screen.near
                else:
                    near = (
                        everything.D[:, al] - human.pos_bound[al][None, :] < cfg.approach_distance
                    )
                if near.any():
                    ii, jj = np.nonzero(near)
                    alj = al[jj]
                    g = everything.grad[ii, alj]
                    # robot-point speed toward the part after the step: -g.(dq + u dt) <= cap
                    G_parts.append(-dt * g)
                    h_parts.append(cap[jj] + g @ state.dq)
                    rows.append(_row_pairs(ii, alj))
                    kinds.append(_filled(ROW_APPROACH, ii.size))
                    auth.append(_filled(np.inf, ii.size))
        env: RobotEnvironment | None = None
        if (
            extras
            and cfg.environment is not None
            and self._near_environment(state, cfg.environment)
        ):
            env = robot_environment(self.robot, state.q, cfg.environment)
            env_rows = self._environment_rows(state, env, cfg.environment, dt)
            if env_rows is not None:
                only_approach = False
                G_parts.append(env_rows[0])
                h_parts.append(env_rows[1])
                rows.append(env_rows[2])
                kinds.append(np.full(env_rows[2].shape[0], ROW_ENVIRONMENT, dtype=np.intp))
                auth.append(env_rows[3])
        if len(G_parts) == 1:
            G, h, r, kd, au = G_parts[0], h_parts[0], rows[0], kinds[0], auth[0]
        elif G_parts:
            G = np.concatenate(G_parts, axis=0)
            h = np.concatenate(h_parts)
            r = np.concatenate(rows, axis=0)
            kd = np.concatenate(kinds)
            au = np.concatenate(auth)
        else:
            G, h, r, kd, au, _ = self._no_rows
        if only_approach:  # authority inf: `hazard_rows` marks none
            hz = np.zeros(G.shape[0], dtype=bool)
        else:
            hz = hazard_rows(G, h, au, self._a_cap, cfg.min_authority, cfg.tol)
        return SSAProblem(G, h, lo, hi, r, kd, everything, av, phi, au, hz, env)

    def _index_screen(
        self, pairs: PairState, cols: HumanColumns, human: HumanEstimate, want_cap: bool
    ) -> _pair_kernel.IndexScreen | None:
        """Plain SSA's index, its candidates and the approach-distance test of the allowed
        parts in one compiled pass (`_pair_kernel.index_screen`), or None (kernel off, no
        avoided part, or a subclass's own index layers)."""
        if not self._plain_index or cols.avoid.size == 0:
            return None
        if _speed_margin_possible(human, cols):
            return None  # the compiled index has no speed margin (`PartRule.margin_time`)
        got = self._screen_cols.get(id(cols))
        if got is None or got[0] is not cols:
            part_lam = self._part_lam(cols)
            lam = np.full(cols.avoid.size, part_lam) if isinstance(part_lam, float) else part_lam
            got = (cols, lam, self._part_kappa(cols))
            self._screen_cols[id(cols)] = got
        cfg = self.config
        al = cols.allow if want_cap else cols.allow[:0]
        return _pair_kernel.index_screen(
            pairs.D,
            pairs.Ddot,
            cols.avoid,
            al,
            cols.d_min,
            got[1],
            got[2],
            human.pos_bound,
            cfg.activation_margin,
            cfg.approach_distance,
        )

    def _hold_rows(
        self,
        terms: _IndexTerms,
        pairs: PairState,
        av: NDArray[np.intp],
        dq: FloatArray,
        dt: float,
    ) -> tuple[FloatArray, FloatArray, NDArray[np.intp], FloatArray] | None:
        """(G, h, rows, authority) of the "do not close in" rows of the pairs with
        `terms.hold_phi` (n, len(av)) >= 0, or None when there is none.

        With v = -g . dq [m/s] the robot witness point's approach speed toward the part
        (g = dD/dq at the centres), the row asks  -g . (dq + u dt) <= max(0, v - a_b dt),
        a_b = `hold_deceleration`: an approaching point slows by a_b dt per step (or stops),
        a point at rest or moving away may not start approaching. With `hold_allowance`
        "separation" the 0 is v_s(D_lo) (`terms.hold_allow`): approaching at up to the speed
        from which the point still stops outside the protective distance is allowed. The
        human's own motion is not in the row (nothing the arm does outruns a person; ISO/TS
        15066 asks the robot to be stopped when the person arrives, `proact.control.separation`).
        """
        assert terms.hold_phi is not None and terms.hold_deceleration is not None
        ii, jj = np.nonzero(terms.hold_phi >= 0.0)
        if ii.size == 0:
            return None
        a_b = terms.hold_deceleration
        avj = av[jj]
        g = pairs.grad[ii, avj]
        gdq = g @ dq
        floor = 0.0 if terms.hold_allow is None else terms.hold_allow[ii, jj]
        h = gdq + np.maximum(floor, -gdq - a_b * dt)
        return -dt * g, h, _row_pairs(ii, avj), np.abs(g) @ self._a_cap

    def _near_environment(self, state: RobotState, env_cfg: EnvironmentConfig) -> bool:
        """False when no table/floor row can be a candidate (a cheap screen on the lowest
        capsule end): every capsule is D >= D_lb above its surface (D_lb = lowest end minus
        radius minus the table top, the higher surface), and a robot point moves at most at
        2 R sum|dq| (R: the farthest capsule point from the base; joint axes pass through the
        capsules), so phi < -margin for all when D_lb^2 > c^2 + margin + lambda 2 R sum|dq|."""
        kin = self.robot.capsule_kinematics(state.q)
        if self._env_capsules.size == 0:
            return False
        got = _pair_kernel.lowest_and_reach(kin.a, kin.b, self._env_lift)
        if got is None:
            low = np.minimum(kin.a[:, 2], kin.b[:, 2])
            low -= self._env_lift  # the radius
            got = (float(low.min()), max(float(np.abs(kin.a).max()), float(np.abs(kin.b).max())))
        d_lb = got[0] - env_cfg.table_top
        if d_lb <= 0.0:
            return True
        # |p| <= sqrt(3) max |coordinate| + r for every capsule point p.
        far = 1.7320508075688772 * got[1]
        speed = 2.0 * (far + self._r_max) * float(np.abs(state.dq).sum())
        c2 = env_cfg.clearance * env_cfg.clearance
        return d_lb * d_lb <= c2 + self.config.environment_margin + self.index.lam * speed

    def _environment_rows(
        self, state: RobotState, env: RobotEnvironment, env_cfg: EnvironmentConfig, dt: float
    ) -> tuple[FloatArray, FloatArray, NDArray[np.intp], FloatArray] | None:
        """(G, h, rows, authority) of the table/floor rows, or None when none is near.

        The index of a capsule at height D [m] above its surface is, like a human pair's with
        d_min = `clearance` c, phi = c^2 - D |D| - lambda Ddot (D |D|: still increasing in D
        when the capsule penetrates, D < 0), Ddot = g . dq, and the rows are those of the human
        pairs: -lambda g . u <= b(phi) + 2 |D| Ddot + lambda c_drift, with c_drift the z
        acceleration of the witness point along the coasting motion (0 for drift="none").
        """
        cfg = self.config
        lam = self.index.lam
        c2 = env_cfg.clearance * env_cfg.clearance
        Ddot = env.grad @ state.dq
        phi = c2 - env.dist * np.abs(env.dist) - lam * Ddot
        cand = np.flatnonzero(phi >= -cfg.environment_margin)
        if cand.size == 0:
            return None
        g = env.grad[cand]
        if self.index.drift_method == "none":
            c = np.zeros(cand.size)
        else:
            c = coasting_point_acceleration(
                self.robot, env.J, env.support[cand], state.dq, env.point[cand]
            )[:, 2]
        p = phi[cand]
        bound = np.where(p >= 0.0, -cfg.eta - p / cfg.recovery_time, -p / dt)
        h = bound + 2.0 * np.abs(env.dist[cand]) * Ddot[cand] + lam * c
        r = np.empty((cand.size, 2), dtype=np.intp)
        r[:, 0] = env.capsules[cand]
        r[:, 1] = np.where(env.on_table[cand], TABLE, FLOOR)
        return -lam * g, h, r, np.abs(g) @ self._a_cap

    def _drift(
        self,
        state: RobotState,
        human: HumanEstimate,
        pairs: PairState,
        geo: PairGeometry,
        cand: NDArray[np.bool_],
        ii: NDArray[np.intp],
        jj: NDArray[np.intp],
    ) -> FloatArray:
        """The drift c (k,) [m/s^2] of the rows' pairs (ii, avoided column jj)."""
        av = self._human_columns(human).avoid
        if self.index.drift_method == "analytic":
            # Closed form, for the rows' pairs only.
            return self.index.drift_rows(pairs, geo, state.dq, human.vel_a, human.vel_b, ii, av[jj])
        # The drift only for the human capsules that have rows.
        used = np.flatnonzero(cand.any(axis=0))
        inverse = np.empty(cand.shape[1], dtype=np.intp)
        inverse[used] = np.arange(used.size)
        c = self.index.compute_drift(
            state.q, state.dq, human.capsules, human.vel_a, human.vel_b, pairs, av[used]
        )
        return c[ii, inverse[jj]]

    def compute_qp_inequalities(
        self, state: RobotState, human: HumanEstimate, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """(G, h) of the tick's rows G u <= h (pink's Barrier naming; the box is in `build`)."""
        prob = self.build(state, human, dt)
        return prob.G, prob.h

    # ------------------------------------------------------------------ filter
    def _filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: FloatArray, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        cfg = self.config
        prob = self.build(state, human, dt)
        res: SolveResult | None = None
        brake: FloatArray | None = None
        if prob.G.shape[0] and not prob.hazard.any():
            # rows the box projection provably meets: `solve_projection`'s first answer,
            # without building the braking control it would not use
            u_box = np.minimum(np.maximum(u_nominal, prob.lo), prob.hi)
            if _pair_kernel.box_meets_rows(prob.G, prob.h, u_box, cfg.tol):
                res = SolveResult(u_box, "idle", "none", 0.0)
        if res is None:
            brake = braking_control(self.robot, state.dq, dt) if prob.G.shape[0] else None
            res = solve_projection(
                u_nominal,
                prob.G,
                prob.h,
                prob.lo,
                prob.hi,
                weights=self._w,
                fallback=cfg.fallback,
                brake=brake,
                slack_weight=cfg.slack_weight,
                tol=cfg.tol,
                hazard=prob.hazard,
            )
        res = self._settle(state, prob, u_nominal, res, brake, dt)
        min_d, phi_max, nearest = float("inf"), float("-inf"), None
        screened = self._screen
        if screened is not None and screened[0] is prob.phi:  # this problem's compiled screen
            i, j = screened[1].nearest
            min_d, phi_max = screened[1].min_distance, screened[1].phi_max
            names = human.capsules.names
            jh = int(prob.avoid[j])
            nearest = (self.robot.capsule_names[i], names[jh] if names is not None else str(jh))
        elif prob.pairs is not None and prob.avoid.size:
            D = prob.pairs.D[:, prob.avoid]
            i, j = divmod(int(np.argmin(D)), D.shape[1])
            min_d = float(D[i, j])
            phi_max = float(prob.phi.max())
            names = human.capsules.names
            jh = int(prob.avoid[j])
            nearest = (self.robot.capsule_names[i], names[jh] if names is not None else str(jh))
        modified = bool((res.u != u_nominal).any())  # both (dof,), finite
        capped = False
        if res.status != "idle" and (prob.kind == ROW_APPROACH).any():
            Gc, hc = prob.G[prob.kind == ROW_APPROACH], prob.h[prob.kind == ROW_APPROACH]
            capped = bool(np.any(Gc @ res.u - hc >= -1e-6 * (1 + np.abs(hc))))
        hazards: tuple[tuple[str, str], ...] = ()
        if prob.hazard.any():
            hazards = tuple(self._row_name(human, i, j) for i, j in prob.rows[prob.hazard])
        info = FilterInfo(
            status=res.status,
            min_distance=min_d,
            phi_max=phi_max,
            n_active=int(prob.G.shape[0]),
            nearest_pair=nearest,
            modified=modified,
            solver=res.solver,
            violation=res.violation,
            approach_capped=capped,
            n_hazard=len(hazards),
            hazards=hazards,
            fight=self._fight(prob, u_nominal, modified),
        )
        return res.u, info

    def _settle(
        self,
        state: RobotState,
        prob: SSAProblem,
        u_nominal: FloatArray,
        res: SolveResult,
        brake: FloatArray | None,
        dt: float,
    ) -> SolveResult:
        """The solved command, or another one that also meets every row (robust SSA's
        `RobustSSA._settle`); plain SSA keeps the projection."""
        return res

    def _fight(self, prob: SSAProblem, u_nominal: FloatArray, modified: bool) -> bool | None:
        """`FilterInfo.fight`: None (every change is one) for plain SSA."""
        return None

    def _row_name(self, human: HumanEstimate, i: int, j: int) -> tuple[str, str]:
        """(robot capsule, human part / "table" / "floor") of row pair (i, j)."""
        if j == TABLE or j == FLOOR:
            return self.robot.capsule_names[i], "table" if j == TABLE else "floor"
        names = human.capsules.names
        return self.robot.capsule_names[i], names[j] if names is not None else str(j)


def split_per_end(human: HumanEstimate, step: float = 0.05, max_pieces: int = 4) -> HumanEstimate:
    """The estimate with each part whose per-end bounds differ cut into sub-capsules.

    With end bounds e_a, e_b [m] (`HumanEstimate.bound_a`, `bound_b`; `pos_bound` where None)
    the true axis point at parameter t lies within e(t) = (1 - t) e_a + t e_b of the estimated
    one (convexity), so the true part lies in the tapered capsule of radius r + e(t). A part
    with |e_a - e_b| > `step` is cut at t_i = i / k, k = min(ceil(|e_a - e_b| / step),
    `max_pieces`), into k capsules from C(t_i) to C(t_{i+1}) with bound max(e(t_i), e(t_{i+1}))
    each: together they contain the tapered capsule (at most |e_a - e_b| / k wider), and so the
    truth. End velocities are interpolated the same way (exact: a capsule's velocity field is
    linear along its axis); `vel_bound` is kept per part. Names and people repeat per piece.
    Returns `human` itself when it has no per-end bounds or no part needs cutting; the result
    has no per-end bounds (its `pos_bound` is per piece).
    """
    return _split_per_end(human, step, max_pieces)[0]


def _split_per_end(
    human: HumanEstimate, step: float, max_pieces: int
) -> tuple[HumanEstimate, NDArray[np.intp]]:
    """`split_per_end`, and (pieces,) the index of the part each piece comes from."""
    caps = human.capsules
    n = len(caps)
    if (human.bound_a is None and human.bound_b is None) or not human.valid:
        return human, np.arange(n)
    ea = human.pos_bound if human.bound_a is None else human.bound_a
    eb = human.pos_bound if human.bound_b is None else human.bound_b
    k = np.where(
        np.abs(ea - eb) > step,
        np.minimum(np.ceil(np.abs(ea - eb) / step), max_pieces),
        1,
    ).astype(np.intp)
    if (k == 1).all():
        return HumanEstimate(
            caps, human.vel_a, human.vel_b, human.pos_bound, human.vel_bound, human.valid,
            human.stamp, human.age, lost=human.lost, person=human.person,
        ), np.arange(n)  # fmt: skip
    src = np.repeat(np.arange(n), k)
    first = np.repeat(np.cumsum(k) - k, k)
    i = np.arange(src.size) - first
    t0 = i / k[src]
    t1 = (i + 1) / k[src]
    A, B = caps.a[src], caps.b[src]
    va, vb = human.vel_a[src], human.vel_b[src]
    e0 = (1 - t0) * ea[src] + t0 * eb[src]
    e1 = (1 - t1) * ea[src] + t1 * eb[src]
    names = None if caps.names is None else tuple(caps.names[j] for j in src)
    assert human.person is not None
    return HumanEstimate(
        Capsules(A + t0[:, None] * (B - A), A + t1[:, None] * (B - A), caps.radius[src], names),
        va + t0[:, None] * (vb - va),
        va + t1[:, None] * (vb - va),
        np.maximum(e0, e1),
        human.vel_bound[src],
        human.valid,
        human.stamp,
        human.age,
        lost=human.lost,
        person=human.person[src],
    ), src


class RobustSSA(SSA):
    """SSA whose rows hold for the worst case over the estimate's bounds (module docstring)."""

    config: RobustSSAConfig
    covers_bounds = True  # the worst case over the full bounds

    def __init__(
        self, robot: Robot, spec: SafetySpec, config: RobustSSAConfig | None = None
    ) -> None:
        super().__init__(robot, spec, config if config is not None else RobustSSAConfig())

    @staticmethod
    def _default_config() -> SSAConfig:
        return RobustSSAConfig()

    def safety_view(self, human: HumanEstimate) -> HumanEstimate:
        """The safety balls (`HumanEstimate.for_safety`); with the "hold" reading and no decrease
        rows of the bound layer (`hold_decrease` False: its rows only stop the arm approaching),
        stale or lost data also inflate each part as for plain SSA (`stale_inflated`), so that
        the nominal layer backs the arm away from the grown region: a person who keeps coming
        through a dropout is otherwise met by an arm that only holds still."""
        cfg = self.config
        if cfg.nominal_centres:
            return human  # `build` makes each layer's view (`_views`)
        view = human.for_safety()
        if cfg.unseen_speed != "hold" or cfg.hold_decrease or not cfg.nominal_layer:
            return view
        if not self.is_stale(human):
            return view
        return stale_inflated(view, self.fresh_bound(view), self.inflation_cap())

    def _per_end(self, human: HumanEstimate) -> HumanEstimate:
        cfg = self.config
        if not cfg.per_end_bounds:
            return human
        return split_per_end(human, cfg.per_end_step, cfg.per_end_pieces)

    def build(self, state: RobotState, human: HumanEstimate, dt: float) -> SSAProblem:
        """`SSA.build` on the estimate cut per end (`split_per_end`, with `per_end_bounds`):
        `rows`, `pairs` and `avoid` then index the pieces. With `nominal_centres` (`human` the
        raw estimate): plain SSA's rows on its view and the bound layer's on the safety balls
        cut per end, merged (`_merge`); `rows`, `pairs`, `avoid` and `phi` then index the
        parts of `human` (a piece's rows name its part)."""
        if not self.config.nominal_centres:
            return super().build(state, self._per_end(human), dt)
        nominal, balls, src = self._views(human)
        p_n = self._build(state, nominal, dt, "centres")
        p_b = self._build(state, balls, dt, "bounds", extras=False)
        return _merge(p_n, p_b, src)

    def _views(self, human: HumanEstimate) -> tuple[HumanEstimate, HumanEstimate, NDArray[np.intp]]:
        """(plain SSA's view, the safety balls cut per end, each piece's part index)."""
        balls = human.for_safety()
        nominal = human
        if self.is_stale(human):
            nominal = stale_inflated(balls, self.fresh_bound(balls), self.inflation_cap())
        if self.config.per_end_bounds:
            cut, src = _split_per_end(balls, self.config.per_end_step, self.config.per_end_pieces)
            return nominal, cut, src
        return nominal, balls, np.arange(len(balls.capsules))

    def _filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: FloatArray, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        if self.config.nominal_centres:
            return super()._filter(state, human, u_nominal, dt)
        return super()._filter(state, self._per_end(human), u_nominal, dt)

    def _index_layers(
        self,
        pairs: PairState,
        geo: PairGeometry,
        av: NDArray[np.intp],
        d_min: FloatArray,
        human: HumanEstimate,
        dq: FloatArray,
        lam: float | FloatArray,
        layers: _Layers = "all",
    ) -> tuple[_IndexTerms, ...]:
        """`layers` "centres": plain SSA's layer only; "bounds": the bound layer only;
        "all": the bound layer, after plain SSA's with `nominal_layer`."""
        cfg = self.config
        if layers == "centres":
            return super()._index_layers(pairs, geo, av, d_min, human, dq, lam)
        robust = self._bound_layer(pairs, geo, av, d_min, human, dq, lam)
        if not cfg.nominal_layer or layers == "bounds":
            return (robust,)
        return (*super()._index_layers(pairs, geo, av, d_min, human, dq, lam), robust)

    def _bound_layer(
        self,
        pairs: PairState,
        geo: PairGeometry,
        av: NDArray[np.intp],
        d_min: FloatArray,
        human: HumanEstimate,
        dq: FloatArray,
        part_lam: float | FloatArray,
    ) -> _IndexTerms:
        """The layer over the bounds: phi_r with the bound layer's d_min and lambda
        (`robust_lam`, else the parts' own `part_lam` (len(av),) or one float)."""
        cfg = self.config
        lam = part_lam if cfg.robust_lam is None else cfg.robust_lam
        if cfg.robust_d_min is not None:
            d_min = np.minimum(d_min, cfg.robust_d_min)
        d2 = np.asarray(d_min)[None, :] ** 2
        # Cheap screen: an upper bound of phi_r from speed bounds alone. If every pair is below
        # -activation_margin by it, no row is needed and the full robust terms are skipped;
        # phi_max is then reported as this bound. |Ddot_lo| <= 3 (|v_r| + |v_h|) + eps_v
        # + 2 eps_p sum|dq| + 2 |v_h| (module docstring terms, each bounded by the speeds).
        eps_p, eps_v = human.pos_bound[av], human.vel_bound[av]
        vr = pairs.robot_velocity(dq)  # (n, m, 3) robot witness velocities
        v_r = float(np.sqrt(np.max(np.vecdot(vr, vr))))
        v_h = float(
            np.sqrt(
                max(
                    np.max(np.vecdot(human.vel_a[av], human.vel_a[av])),
                    np.max(np.vecdot(human.vel_b[av], human.vel_b[av])),
                )
            )
        )
        speed = (
            3.0 * (v_r + v_h)
            + float(eps_v.max())
            + 2.0 * float(np.abs(dq).sum()) * float(eps_p.max())
            + 2.0 * v_h
        )
        D_lo = np.maximum(pairs.D[:, av] - eps_p, 0.0)
        phi_ub = d2 - D_lo**2 + lam * speed
        screen = phi_ub
        if cfg.hold_margin > 0.0 and cfg.unseen_speed == "hold" and cfg.hold_zone == "index":
            m = cfg.hold_margin  # the hold rows' grown zone (`hold_margin`), bounded alike
            screen = phi_ub + m * (2.0 * np.sqrt(np.maximum(phi_ub + D_lo**2, 0.0)) + m)
        far = float(screen.max()) < -cfg.activation_margin
        if far and cfg.hold_zone == "separation" and cfg.v_h_max is not None:
            # and beyond the largest protective distance (v_h_max, the fastest robot point)
            a_r, t_r = cfg.hold_deceleration, cfg.hold_reaction_time
            s_p = cfg.v_h_max * (t_r + v_r / a_r) + v_r * t_r + v_r * v_r / (2.0 * a_r)
            far = bool((D_lo > np.sqrt(d2) + s_p + cfg.hold_margin).all())
        if far:
            return _IndexTerms(phi_ub, D_lo, D_lo, phi_ub, phi_ub, None, lam)  # no row
        sub = pairs.columns(av)
        spin = capsule_spin(geo, dq) if cfg.exact_spin else None
        v_h_max = self._v_h_max(human)
        rt = robust_terms(
            sub,
            dq,
            human.vel_a[av],
            human.vel_b[av],
            human.pos_bound[av],
            human.vel_bound[av],
            cfg.r_min,
            vr[:, av],
            spin=spin,
            v_h_max=v_h_max,
        )
        D_lo = np.maximum(rt.D_lo, 0.0)
        D_hi = np.maximum(rt.D_hi, 0.0)
        phi = d2 - D_lo**2 - lam * rt.Ddot_lo
        if cfg.unseen_speed == "retreat":
            cut = rt.drift_margin + cfg.a_h_max
            return _IndexTerms(phi, D_lo, D_hi, rt.Ddot_lo, rt.Ddot_hi, cut, lam)
        # "hold": the index and its rows on the estimated velocity (the position bound kept);
        # the worst case over the velocity bound only says "do not close in".
        est = robust_terms(
            sub,
            dq,
            human.vel_a[av],
            human.vel_b[av],
            human.pos_bound[av],
            np.zeros(av.size),
            cfg.r_min,
            vr[:, av],
            spin=spin,
            v_h_max=v_h_max,
        )
        phi_est = d2 - D_lo**2 - lam * est.Ddot_lo
        allow = None
        if cfg.hold_zone == "separation" or cfg.hold_allowance == "separation":
            assert cfg.v_h_max is not None  # the config's validator
            cap_h = np.asarray(cfg.v_h_max if v_h_max is None else v_h_max, dtype=np.float64)
            v_part = np.where(np.isfinite(cap_h), cap_h, cfg.v_h_max)  # (len(av),) or ()
        if cfg.hold_allowance == "separation":
            allow = separation_speed(
                D_lo, np.sqrt(d2), v_part, cfg.hold_reaction_time, cfg.hold_deceleration
            )
        if cfg.hold_zone == "separation":
            # D_lo <= d_r + S_p(v_h, v_r): the protective distance for this pair's speeds
            v_rob = np.maximum(-np.vecdot(sub.normal, vr[:, av]), 0.0)  # robot approach [m/s]
            a_r, t_r = cfg.hold_deceleration, cfg.hold_reaction_time
            s_p = v_part * (t_r + v_rob / a_r) + v_rob * t_r + v_rob * v_rob / (2.0 * a_r)
            phi = np.sqrt(d2) + s_p - D_lo  # [m] >= 0: hold
        if cfg.hold_margin > 0.0:
            # "Rest, not creep": the zone grown by hold_margin m [m], D_lo <= Z + m with Z the
            # zone's radius (index: Z^2 = phi + D_lo^2, so D_lo^2 <= (Z + m)^2 is
            # phi + 2 m Z + m^2 >= 0; separation: phi [m] + m >= 0)
            m = cfg.hold_margin
            if cfg.hold_zone == "separation":
                phi = phi + m
            else:
                phi = phi + m * (2.0 * np.sqrt(np.maximum(phi + D_lo**2, 0.0)) + m)
        if not cfg.hold_decrease:
            phi_est = np.full_like(phi, -np.inf)  # no decrease rows from this layer
        cut = est.drift_margin + cfg.a_h_max
        return _IndexTerms(
            phi_est,
            D_lo,
            D_hi,
            est.Ddot_lo,
            est.Ddot_hi,
            cut,
            lam,
            phi,
            cfg.hold_deceleration,
            hold_allow=allow,
        )

    def _settle(
        self,
        state: RobotState,
        prob: SSAProblem,
        u_nominal: FloatArray,
        res: SolveResult,
        brake: FloatArray | None,
        dt: float,
    ) -> SolveResult:
        """Rest instead of a creep ("Rest, not creep" in the module docstring): with
        `hold_rest_speed` v_s [rad/s], when the projection `res` is "active", some hold row
        binds the nominal (u_nominal violates it), max |dq| <= v_s and (unless
        `hold_rest_slide`) max |dq + u dt| <= v_s for the projected u, the command is the
        braking control u_b = -dq / dt (within the
        box; an exact 0 at rest) if u_b meets every row the projection met (normalised rows,
        the solver's tolerance; hazard rows are dropped as by the solver). Otherwise `res`."""
        v_s = self.config.hold_rest_speed
        if v_s is None or brake is None or res.status != "active":
            return res
        hold = prob.kind == ROW_HOLD
        if not hold.any():
            return res
        dq = state.dq
        if float(np.max(np.abs(dq))) > v_s:
            return res
        if not self.config.hold_rest_slide and float(np.max(np.abs(dq + res.u * dt))) > v_s:
            return res
        Gn, hn, norm = _normalise(prob.G, prob.h)
        tol = self.config.tol
        if not bool((Gn[hold] @ u_nominal - hn[hold] > tol).any()):
            return res  # the hold rows are not what modified the command
        u_b = np.minimum(np.maximum(brake, prob.lo), prob.hi)
        keep = (norm > _GRAD_EPS) & ~prob.hazard
        if not bool((Gn[keep] @ u_b - hn[keep] <= tol).all()):
            return res
        return SolveResult(u_b, "active", "rest", 0.0)

    def _fight(self, prob: SSAProblem, u_nominal: FloatArray, modified: bool) -> bool | None:
        """`FilterInfo.fight` ("Hold, not fight" in the module docstring): with `hold_no_fight`,
        a change counts as a fight over the goal only if the nominal leaves the box or breaks
        a row other than the hold rows (plain SSA's rows, the approach caps, the table): what
        plain SSA's own filter would have changed. None (every change counts) without it."""
        if not self.config.hold_no_fight:
            return None
        if not modified:
            return False
        hold = prob.kind == ROW_HOLD
        if not hold.any():
            return True
        if bool((u_nominal < prob.lo).any() or (u_nominal > prob.hi).any()):
            return True
        Gn, hn, norm = _normalise(prob.G[~hold], prob.h[~hold])
        live = (norm > _GRAD_EPS) & ~prob.hazard[~hold]
        return bool((Gn[live] @ u_nominal - hn[live] > self.config.tol).any())

    def _v_h_max(self, human: HumanEstimate) -> float | FloatArray | None:
        """[m/s] the human approach cap of the bound layer: `v_h_max`, or with `part_envelope`
        each avoided column's `PartRule.speed` (len(av),) (capped at `v_h_max`; inf where
        neither is given)."""
        cfg = self.config
        if not cfg.part_envelope:
            return cfg.v_h_max
        sp = self._human_columns(human).speed
        cap = np.inf if cfg.v_h_max is None else cfg.v_h_max
        if np.isnan(sp).all():
            return cfg.v_h_max
        return np.where(np.isnan(sp), cap, np.minimum(sp, cap))


class _IndexTerms(NamedTuple):
    """One layer of a filter's safety index over the avoided pairs (n, m_avoided): phi, the
    bounds its rows take their worst -2 D Ddot from (the four corners of [D_lo, D_hi] x
    [Ddot_lo, Ddot_hi]; for plain SSA both ends coincide), the drift reduction (None: zero),
    the layer's lambda [m s] and, for robust SSA's "hold" reading of the unseen speed, the
    index with the velocity bound whose non-negative pairs get "do not close in" rows."""

    phi: FloatArray
    D_lo: FloatArray
    D_hi: FloatArray
    Ddot_lo: FloatArray
    Ddot_hi: FloatArray
    drift_cut: FloatArray | None
    lam: float | FloatArray  # [s] one for the layer, or per avoided column (m_avoided,)
    hold_phi: FloatArray | None = None  # (n, m_avoided) [m^2]: "do not close in" where >= 0
    hold_deceleration: float | None = None  # [m/s^2] of those rows
    # (m_avoided,) [s^2] the speed-squared term of plain SSA's layer (`PartRule.kappa`):
    # phi += kappa max(-Ddot, 0)^2, the rows' lambda is lam + 2 kappa max(-Ddot, 0)
    kappa: FloatArray | None = None
    # (n, m_avoided) [m/s] the approach speed a "hold" row still allows (None: 0 everywhere)
    hold_allow: FloatArray | None = None


def _speed_margin(
    pairs: PairState, av: NDArray[np.intp], human: HumanEstimate, cols: HumanColumns
) -> FloatArray:
    """(n, len(av)) [m] the index margin of each pair (`separation.speed_margin`): the part's
    estimated velocity at its witness point, (1 - t) vel_a + t vel_b, along the normal toward
    the robot capsule, through each column's margin time and deadband."""
    t = pairs.t[:, av, None]
    v = (1.0 - t) * human.vel_a[av][None] + t * human.vel_b[av][None]  # (n, m, 3) [m/s]
    v_n = np.einsum("nmk,nmk->nm", v, pairs.normal[:, av])
    return speed_margin(v_n, cols.margin_time[None, :], cols.margin_deadband[None, :])


def _speed_margin_possible(human: HumanEstimate, cols: HumanColumns) -> bool:
    """Whether `_speed_margin` can be > 0 for some pair this tick: an avoided part with a
    margin time whose capsule end moves faster than its deadband (the witness velocity is a
    convex combination of the ends', its normal component no larger; a relative 1e-9 covers
    the rounding; NaN speeds give no margin, as in `speed_margin`). When False every margin is
    exactly 0 and the index is the one without it."""
    on = cols.margin_time > 0.0
    if not bool(on.any()):
        return False
    av = cols.avoid[on]
    with np.errstate(invalid="ignore"):
        speed = np.maximum(
            np.linalg.norm(human.vel_a[av], axis=1), np.linalg.norm(human.vel_b[av], axis=1)
        )
        return bool((speed * (1.0 + 1e-9) > cols.margin_deadband[on]).any())


def _worst_2DDdot(terms: _IndexTerms, ii: NDArray[np.intp], jj: NDArray[np.intp]) -> FloatArray:
    """max of -2 D Ddot (k,) over the corners, at the rows' pairs (ii, jj) only."""
    d_lo, dd_lo = terms.D_lo[ii, jj], terms.Ddot_lo[ii, jj]
    if terms.D_hi is terms.D_lo and terms.Ddot_hi is terms.Ddot_lo:
        return -2.0 * d_lo * dd_lo
    d_hi, dd_hi = terms.D_hi[ii, jj], terms.Ddot_hi[ii, jj]
    return np.maximum(
        np.maximum(-2.0 * d_lo * dd_lo, -2.0 * d_lo * dd_hi),
        np.maximum(-2.0 * d_hi * dd_lo, -2.0 * d_hi * dd_hi),
    )


def _merge(nominal: SSAProblem, bounds: SSAProblem, src: NDArray[np.intp]) -> SSAProblem:
    """One problem from plain SSA's (`nominal`, on the parts) and the bound layer's (`bounds`,
    on pieces; `src` (pieces,) the part of each piece): rows stacked, the bound rows' human
    column mapped to its part, phi the larger of the two per (robot capsule, part); `pairs`,
    `avoid`, the box and the environment are the nominal problem's (the same box: same state).
    """
    if bounds.G.shape[0] == 0:
        G, h, kind, auth, hz = nominal.G, nominal.h, nominal.kind, nominal.authority, nominal.hazard
        rows = nominal.rows
    else:
        G = np.concatenate([nominal.G, bounds.G], axis=0)
        h = np.concatenate([nominal.h, bounds.h])
        kind = np.concatenate([nominal.kind, bounds.kind])
        auth = np.concatenate([nominal.authority, bounds.authority])
        hz = np.concatenate([nominal.hazard, bounds.hazard])
        b_rows = bounds.rows.copy()
        human_col = b_rows[:, 1] >= 0  # TABLE / FLOOR stay (none: extras off)
        b_rows[human_col, 1] = src[b_rows[human_col, 1]]
        rows = np.concatenate([nominal.rows, b_rows], axis=0)
    phi = nominal.phi
    if bounds.avoid.size and nominal.avoid.size:
        where = np.full(max(int(nominal.avoid.max()), int(src.max())) + 1, -1, dtype=np.intp)
        where[nominal.avoid] = np.arange(nominal.avoid.size)
        col = where[src[bounds.avoid]]  # (pieces avoided,) columns of nominal.phi
        ok = col >= 0
        phi_t = nominal.phi.T.copy()
        np.maximum.at(phi_t, col[ok], bounds.phi.T[ok])
        phi = phi_t.T
    return SSAProblem(
        G,
        h,
        nominal.lo,
        nominal.hi,
        rows,
        kind,
        nominal.pairs,
        nominal.avoid,
        phi,
        auth,
        hz,
        nominal.environment,
    )


@lru_cache(maxsize=256, typed=True)
def _filled(value: float, k: int) -> NDArray[Any]:
    """A read-only (k,) array of `value` (an int: intp, else float64), built once per (value, k):
    the constant `kind` / `authority` pieces of a tick's rows."""
    out = np.full(k, value, dtype=np.intp if isinstance(value, int) else np.float64)
    out.flags.writeable = False
    return out


def _row_pairs(ii: NDArray[np.intp], jj: NDArray[np.intp]) -> NDArray[np.intp]:
    """(k, 2) rows of (robot capsule, human capsule)."""
    r = np.empty((ii.size, 2), dtype=np.intp)
    r[:, 0] = ii
    r[:, 1] = jj
    return r
