"""The control interfaces: robot state, the safety-filter contract, shared limit helpers.

Every safety filter (SSA, robust SSA, the baselines) is a `SafetyFilter`::

    filt = SSA(robot, spec, SSAConfig())
    u, info = filt.filter(state, human, u_nominal, dt)

where `u` (dof,) is the joint acceleration [rad/s^2] to apply for the next `dt` [s] and `info` a
frozen `FilterInfo` for logs. Filters are built with the same signature
``(robot, spec, config)``; `robot` is any `proact.robot.Robot` (for the co-assembly study the
container-equipped Gen3, `proact.container.robot_with_container()`).

What a filter acts on (`SafetyFilter.safety_view`): the estimate's safety balls
(`HumanEstimate.for_safety()`: the capsules on the safety-ball centres `safe_a`/`safe_b`, with
`pos_bound` around them), never the planning centres. A filter whose constraints cover
`pos_bound` itself (robust SSA; stop-in-zone and SSM subtract it) gets just that
(`covers_bounds`). A filter that acts on the centres only (plain SSA) gets, while the
person's data are fresh (`HumanEstimate.age` within `fresh_age`), the estimate as it is (the
paper's SSA on the estimate's centres, as before); once they are stale (a dropout, latency
beyond the fresh level) or the person is lost, the safety balls with every part whose bound
has grown beyond its fresh-measurement level inflated by the excess (`stale_inflated`:
radius + max(pos_bound - fresh, 0), the whole bound when lost), so it keeps clear of the whole
region the part may be in. Not inflated under fresh data: a single occluded or contested
keypoint (bounds of 0.3-0.4 m on ~10 % of ticks under the default sensor; inflating them
stopped every insertion, measured); robust SSA covers those.

Contract (checked for every implementation by tests/control/test_contract.py):
- the output is finite, has shape (dof,) and respects the acceleration limits ``|u| <= a_max``;
- an invalid human estimate (``HumanEstimate.valid is False``) makes a filter that brakes on
  missing data (`brakes_without_human`) return the braking control `braking_control`;
- the same inputs give the same output (filters hold no random state; only counters).

Safe actions: `braking_control` is the maximum deceleration toward zero joint velocity within
``a_max`` (it never overshoots: ``|u| <= |dq| / dt``). `acceleration_bounds` gives the per-joint
acceleration box that respects ``a_max``, does not exceed ``v_max`` after one step and brakes
bounded joints before their position limits.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.config import Config
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.robot.model import Robot

__all__ = [
    "FilterInfo",
    "FilterStats",
    "FilterStatus",
    "HumanColumns",
    "HumanSplit",
    "RobotState",
    "SafetyFilter",
    "acceleration_bounds",
    "braking_control",
    "human_columns",
    "split_human",
    "stale_inflated",
]

FloatArray = NDArray[np.float64]

FilterStatus = Literal["idle", "active", "infeasible", "degenerate", "no_human", "braking"]


@dataclass(frozen=True)
class RobotState:
    """Joint positions `q` (dof,) [rad], velocities `dq` (dof,) [rad/s] at time `t` [s]."""

    q: FloatArray
    dq: FloatArray
    t: float = 0.0  # [s]

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64).reshape(-1)
        dq = np.array(self.dq, dtype=np.float64).reshape(-1)
        if q.shape != dq.shape:
            raise ValueError(f"RobotState: q {q.shape} and dq {dq.shape} differ in shape")
        q.flags.writeable = False
        dq.flags.writeable = False
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "dq", dq)
        object.__setattr__(self, "t", float(self.t))


@dataclass(frozen=True)
class FilterInfo:
    """What one filter tick did (for logs and metrics).

    status: "idle" (nominal passed, nothing near), "active" (nominal modified to meet the
        constraints), "infeasible" (no control meets them: fallback taken), "degenerate"
        (a degraded mode: a violated constraint has no control authority, e.g. zero gradient
        or a hazard row, see `hazards`; it is dropped and the others are solved, or the arm
        brakes when none is left), "no_human" (invalid estimate: braking), "braking" (a
        baseline's stop).
    min_distance [m]: smallest robot x avoided-part distance (inf when none).
    phi_max [m^2]: largest safety index over avoided pairs (-inf when none or not computed).
    n_active: constraints handed to the solver (SSA) or pairs in violation (baselines).
    nearest_pair: (robot capsule, human part) names of `min_distance`, or None.
    modified: True when `u` differs from the nominal control.
    solver: "none", "closed_form", "quadprog", "least_violation", "brake", "scale", "rest"
    (robust SSA's rest instead of a creep).
    violation: largest remaining constraint violation of the returned `u` (0 when met).
    approach_capped: True when the approach-speed cap near an allowed part was binding.
    n_hazard: rows reported as hazards (violated, and the arm cannot act on them: e.g. a
        shoulder-link row with a gradient of ~1e-6 m/rad); they are not solved.
    hazards: (robot capsule, human part or "table" / "floor") of each hazard row.
    fight: whether the change is a fight over the goal, what the presenter's conflict test
        counts (`proact.planning.presenter`); None: `modified`. Robust SSA's "do not close in"
        rows alone holding the arm are not one (`RobustSSA._fight`).
    """

    status: FilterStatus
    min_distance: float = float("inf")  # [m]
    phi_max: float = float("-inf")  # [m^2]
    n_active: int = 0
    nearest_pair: tuple[str, str] | None = None
    modified: bool = False
    solver: str = "none"
    violation: float = 0.0
    approach_capped: bool = False
    n_hazard: int = 0
    hazards: tuple[tuple[str, str], ...] = ()
    fight: bool | None = None

    @property
    def fights(self) -> bool:
        """`fight`, or `modified` when the filter gives none."""
        return self.modified if self.fight is None else self.fight


@dataclass
class FilterStats:
    """Counters over a filter's lifetime (reset with `SafetyFilter.reset`).

    `hazard` counts ticks with at least one hazard row, `hazard_rows` the rows, and
    `hazard_pairs` the rows per (robot capsule, human part / surface) name pair.
    """

    ticks: int = 0
    active: int = 0
    infeasible: int = 0
    degenerate: int = 0
    no_human: int = 0
    braking: int = 0
    modified: int = 0
    hazard: int = 0
    hazard_rows: int = 0
    hazard_pairs: dict[tuple[str, str], int] = field(default_factory=dict)

    def count(self, info: FilterInfo) -> None:
        self.ticks += 1
        self.modified += int(info.modified)
        if info.n_hazard:
            self.hazard += 1
            self.hazard_rows += info.n_hazard
            for pair in info.hazards:
                self.hazard_pairs[pair] = self.hazard_pairs.get(pair, 0) + 1
        if info.status == "active":
            self.active += 1
        elif info.status == "infeasible":
            self.infeasible += 1
        elif info.status == "degenerate":
            self.degenerate += 1
        elif info.status == "no_human":
            self.no_human += 1
        elif info.status == "braking":
            self.braking += 1


def braking_control(robot: Robot, dq: ArrayLike, dt: float) -> FloatArray:
    """Maximum braking (dof,) [rad/s^2]: ``-clip(dq / dt, -a_max, a_max)``.

    Decelerates every joint toward zero velocity as hard as `a_max` allows without reversing it
    within the step.
    """
    u = np.asarray(dq, dtype=np.float64) / -dt  # == -(dq / dt) exactly
    a = robot.a_max
    np.maximum(u, _neg(robot), out=u)
    np.minimum(u, a, out=u)
    return u


@lru_cache(maxsize=16)
def _neg(robot: Robot) -> FloatArray:
    """-a_max (dof,) of `robot`, built once."""
    v = -robot.a_max
    v.flags.writeable = False
    return v


@lru_cache(maxsize=16)
def _bounded_joints(robot: Robot) -> tuple[tuple[int, float, float, float], ...]:
    """(index, q_min, q_max, a_max) of each bounded joint, as Python floats."""
    return tuple(
        (int(j), float(robot.q_min[j]), float(robot.q_max[j]), min(float(robot.a_max[j]), 1e6))
        for j in np.flatnonzero(robot.bounded)
    )


def acceleration_bounds(
    robot: Robot, q: ArrayLike, dq: ArrayLike, dt: float, *, position_margin: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Per-joint acceleration box (lo, hi) (dof,) [rad/s^2] for the next step of `dt` [s].

    The box lies inside ``[-a_max, a_max]`` and, where compatible with it,
    - keeps ``|dq + u dt| <= v_max``;
    - for bounded joints, keeps the velocity after the step low enough that braking at a_max
      still stops `position_margin` before the position limit, counting the step's own travel
      (in discrete time, for the double integrator held over dt).
    When the velocity limits ask for more deceleration than `a_max` allows, the box collapses
    to the full braking value, so ``lo <= hi`` always holds.
    """
    q = np.asarray(q, dtype=np.float64)
    dq = np.asarray(dq, dtype=np.float64)
    # The tracker and the safety filter ask for the same state's box each tick: the last box
    # is kept (a pure function of its key) and handed out as copies.
    global _last_box
    key = (robot, q.tobytes(), dq.tobytes(), float(dt), float(position_margin))
    last = _last_box
    if last is not None and last[0] == key:
        return last[1].copy(), last[2].copy()
    lo, hi = _acceleration_box(robot, q, dq, dt, position_margin)
    _last_box = (key, lo.copy(), hi.copy())
    return lo, hi


_last_box: tuple[tuple[Robot, bytes, bytes, float, float], FloatArray, FloatArray] | None = None


def _acceleration_box(
    robot: Robot, q: FloatArray, dq: FloatArray, dt: float, position_margin: float
) -> tuple[FloatArray, FloatArray]:
    """`acceleration_bounds` computed (q, dq float64 (dof,))."""
    a = robot.a_max
    hi = np.minimum(a, (robot.v_max - dq) / dt)
    lo = np.maximum(_neg(robot), (-robot.v_max - dq) / dt)
    # Bounded joints (few): the largest next velocity v from which braking at a_max still stops
    # before the limit. This step's travel (dq + v) dt / 2 plus the braking distance, bounded in
    # discrete time by v^2 / (2 a) + v dt / 2 (the last, partial step), must fit in the room:
    #     v dt + v^2 / (2 a) <= room - dq dt / 2.
    q_list, dq_list = q.tolist(), dq.tolist()
    for j, q_lo, q_hi, a_j in _bounded_joints(robot):
        qj, dqj = q_list[j], dq_list[j]
        room_hi = max(q_hi - qj - position_margin - 0.5 * dt * dqj, 0.0)
        room_lo = max(qj - q_lo - position_margin + 0.5 * dt * dqj, 0.0)
        adt = a_j * dt
        v_hi = math.sqrt(adt * adt + 2.0 * a_j * room_hi) - adt
        v_lo = math.sqrt(adt * adt + 2.0 * a_j * room_lo) - adt
        hi[j] = min(hi[j], (v_hi - dqj) / dt)
        lo[j] = max(lo[j], (-v_lo - dqj) / dt)
    # Inconsistent (e.g. already too fast): brake as hard as a_max allows.
    hi = np.maximum(hi, _neg(robot))
    lo = np.minimum(lo, a)
    bad = lo > hi
    if bad.any():
        v = np.clip(0.5 * (lo + hi), -a, a)
        lo = np.where(bad, v, lo)
        hi = np.where(bad, v, hi)
    return lo, hi


def stale_inflated(
    human: HumanEstimate, fresh: FloatArray | float, cap: float = float("inf")
) -> HumanEstimate:
    """`human` (safety centres as its capsules, `for_safety()`) with each part's radius grown
    by the part of its bound above the fresh-measurement level `fresh` (n,) or scalar [m]
    (the whole bound when `human.lost`), at most `cap` [m]; `pos_bound` keeps the rest
    (radius + pos_bound still covers the truth). Unchanged (the same object) when no part is
    above its level."""
    if not human.valid or len(human.capsules) == 0:
        return human
    pb = human.pos_bound
    level = np.zeros_like(pb) if human.lost else np.broadcast_to(fresh, pb.shape)
    grow = np.minimum(np.maximum(pb - level, 0.0), cap)
    if not grow.any():
        return human
    c = human.capsules
    return HumanEstimate(
        Capsules(c.a, c.b, c.radius + grow, c.names),
        human.vel_a,
        human.vel_b,
        pb - grow,
        human.vel_bound,
        human.valid,
        human.stamp,
        human.age,
        lost=human.lost,
        person=human.person,
    )


@dataclass(frozen=True)
class HumanSplit:
    """The human estimate split by the safety specification.

    `avoided`/`allowed`: capsules of the avoided / contact-allowed parts present in the estimate;
    `d_min` (n_avoided,) [m] per avoided part; `vel_a`, `vel_b` (n_avoided, 3) [m/s];
    `pos_bound`, `vel_bound` (n_avoided,) [m], [m/s]; `allowed_*` likewise for the allowed parts,
    with `allowed_speed_cap` (n_allowed,) [m/s] from `SafetySpec.max_approach_speed` (NaN where
    the spec sets none).
    """

    avoided: Capsules
    d_min: FloatArray
    vel_a: FloatArray
    vel_b: FloatArray
    pos_bound: FloatArray
    vel_bound: FloatArray
    allowed: Capsules
    allowed_vel_a: FloatArray
    allowed_vel_b: FloatArray
    allowed_pos_bound: FloatArray
    allowed_speed_cap: FloatArray


def split_human(spec: SafetySpec, human: HumanEstimate) -> HumanSplit:
    """Split `human` into the avoided and the allowed parts of `spec` (see `human_columns`)."""
    cols = human_columns(spec, human.capsules.names, len(human.capsules))
    av, al = cols.avoid, cols.allow
    return HumanSplit(
        human.capsules.subset(av),
        cols.d_min,
        human.vel_a[av],
        human.vel_b[av],
        human.pos_bound[av],
        human.vel_bound[av],
        human.capsules.subset(al),
        human.vel_a[al],
        human.vel_b[al],
        human.pos_bound[al],
        cols.speed_cap,
    )


class HumanColumns(NamedTuple):
    """Which capsules of an estimate are avoided or allowed under a spec (`human_columns`)."""

    avoid: NDArray[np.intp]  # (n_avoided,) indices into the estimate's capsules
    allow: NDArray[np.intp]  # (n_allowed,)
    d_min: FloatArray  # (n_avoided,) [m]
    speed_cap: FloatArray  # (n_allowed,) [m/s], NaN where the spec sets none
    lam: FloatArray  # (n_avoided,) [s] the part's own lambda, NaN where the spec sets none
    kappa: FloatArray  # (n_avoided,) [s^2] the part's speed-squared term (0 where none)
    speed: FloatArray  # (n_avoided,) [m/s] the part's speed envelope (NaN where none)
    # (n_avoided,) [s] the speed margin's time (`PartRule.margin_time`, 0 where none) and its
    # deadband [m/s] (`PartRule.margin_deadband`)
    margin_time: FloatArray = np.zeros(0)
    margin_deadband: FloatArray = np.zeros(0)


def human_columns(spec: SafetySpec, names: tuple[str, ...] | None, n: int) -> HumanColumns:
    """Indices of the avoided and allowed parts among `n` capsules called `names`.

    Capsules without names, or with names the spec does not know, count as avoided with the
    largest d_min of the spec (the safe side) and the largest lambda and kappa any avoided
    part has (NaN, resp. 0, when none sets one).
    """
    worst_d_min = max(r.d_min for r in spec.rules.values())
    lams = [r.lam for r in spec.rules.values() if r.lam is not None]
    worst_lam = max(lams) if lams else np.nan
    worst_kappa = max((r.kappa or 0.0) for r in spec.rules.values())
    if names is None:
        avoid = list(range(n))
        allow: list[int] = []
    else:
        avoid = [i for i, p in enumerate(names) if p not in spec.rules or spec.rules[p].avoid]
        allow = [i for i, p in enumerate(names) if p in spec.rules and not spec.rules[p].avoid]
    d_min = [
        spec.rules[names[i]].d_min if names is not None and names[i] in spec.rules else worst_d_min
        for i in avoid
    ]
    lam = []
    for i in avoid:
        rule = spec.rules.get(names[i]) if names is not None else None
        v = worst_lam if rule is None else rule.lam
        lam.append(np.nan if v is None else float(v))
    kappa = [
        worst_kappa if names is None or names[i] not in spec.rules
        else float(spec.rules[names[i]].kappa or 0.0)
        for i in avoid
    ]  # fmt: skip
    speed = []  # an unknown part: NaN (the filter's own envelope)
    for i in avoid:
        rule = spec.rules.get(names[i]) if names is not None else None
        s = None if rule is None else rule.speed
        speed.append(np.nan if s is None else float(s))

    # The speed margin only on the tracked worker's parts the spec names: a capsule the spec
    # does not know (a second person's, a ghost's) has none (with the free hand's on a ghost's
    # hands, the red-team walk-in with a ghost finished within 25 s under neither filter).
    m_time, m_band = [], []
    for i in avoid:
        rule = spec.rules.get(names[i]) if names is not None else None
        tau, band = (0.0, 0.0) if rule is None else (rule.margin_time or 0.0, rule.margin_deadband)
        m_time.append(float(tau))
        m_band.append(float(band))
    caps = []
    for i in allow:
        v = spec.rules[names[i]].max_approach_speed if names is not None else None
        caps.append(np.nan if v is None else float(v))
    return HumanColumns(
        np.asarray(avoid, dtype=np.intp),
        np.asarray(allow, dtype=np.intp),
        np.asarray(d_min, dtype=np.float64).reshape(-1),
        np.asarray(caps, dtype=np.float64).reshape(-1),
        np.asarray(lam, dtype=np.float64).reshape(-1),
        np.asarray(kappa, dtype=np.float64).reshape(-1),
        np.asarray(speed, dtype=np.float64).reshape(-1),
        np.asarray(m_time, dtype=np.float64).reshape(-1),
        np.asarray(m_band, dtype=np.float64).reshape(-1),
    )


class SafetyFilter(abc.ABC):
    """Base of every safety filter: ``filter(state, human, u_nominal, dt) -> (u, FilterInfo)``.

    Subclasses implement `_filter`; the base class validates the inputs, counts the outcome
    in `stats` and guarantees a finite output of the right shape.
    """

    #: Whether the filter brakes when the human estimate is invalid (all but `NoFilter`).
    brakes_without_human: bool = True
    #: Whether the filter's constraints cover `pos_bound` itself (module docstring); if not,
    #: stale parts reach it inflated (`safety_view`).
    covers_bounds: bool = True

    def __init__(self, robot: Robot, spec: SafetySpec, config: Config) -> None:
        self.robot = robot
        self.spec = spec
        self.config = config
        self.stats = FilterStats()

    def reset(self) -> None:
        """Clear the counters."""
        self.stats = FilterStats()

    def safety_view(self, human: HumanEstimate) -> HumanEstimate:
        """What the filter acts on (module docstring): the safety balls, and for a filter that
        does not cover the bounds every stale part's region (`stale_inflated` with
        `fresh_bound`)."""
        if self.covers_bounds:
            return human.for_safety()
        if not self.is_stale(human):
            return human
        view = human.for_safety()
        return stale_inflated(view, self.fresh_bound(view), self.inflation_cap())

    def is_stale(self, human: HumanEstimate) -> bool:
        """A valid estimate whose person is lost or whose data are older than `fresh_age`."""
        return human.valid and (human.lost or human.age > self.fresh_age())

    def fresh_age(self) -> float:
        """[s] data of the person up to this age count as fresh (`safety_view`)."""
        return float("inf")

    def fresh_bound(self, human: HumanEstimate) -> FloatArray:
        """(n,) [m] the parts' fresh-measurement bound levels (for `safety_view`; a filter
        that does not cover the bounds overrides it from its settings)."""
        return np.zeros(len(human.capsules))

    def inflation_cap(self) -> float:
        """[m] at most this much is added to a radius by `safety_view`."""
        return float("inf")

    def filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: ArrayLike, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        """Safe joint acceleration (dof,) [rad/s^2] for the next `dt` [s], and what was done.

        The filter acts on `safety_view(human)` (module docstring)."""
        dof = self.robot.dof
        u_nom = np.asarray(u_nominal, dtype=np.float64).reshape(-1)
        if u_nom.shape != (dof,) or state.q.shape != (dof,):
            raise ValueError(
                f"{type(self).__name__}: u_nominal {u_nom.shape} and q {state.q.shape} "
                f"must have shape ({dof},)"
            )
        if not dt > 0:
            raise ValueError(f"{type(self).__name__}: dt must be positive, got {dt}")
        if not (np.isfinite(state.q).all() and np.isfinite(state.dq).all()):
            raise ValueError(f"{type(self).__name__}: non-finite robot state")
        if not np.isfinite(u_nom).all():
            # A broken nominal is never passed on: brake.
            u, info = (
                braking_control(self.robot, state.dq, dt),
                FilterInfo("braking", solver="brake"),
            )
        elif not human.valid and self.brakes_without_human:
            u = braking_control(self.robot, state.dq, dt)
            info = FilterInfo("no_human", modified=True, solver="brake")
        else:
            u, info = self._filter(state, self.safety_view(human), u_nom, dt)
        self.stats.count(info)
        return u, info

    @abc.abstractmethod
    def _filter(
        self, state: RobotState, human: HumanEstimate, u_nominal: FloatArray, dt: float
    ) -> tuple[FloatArray, FilterInfo]:
        """Filter one tick; inputs are validated, the estimate is valid (or the filter passes)."""
