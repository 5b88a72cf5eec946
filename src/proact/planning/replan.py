"""Replanning around the CFS planner, and the joint reference the tracking controller reads.

`Replanner.update(t, q, dq, goal, human)` is called once per control tick and never blocks:
it decides whether a new plan is needed and, if so, requests one. `Replanner.reference(t)`
returns ``(q_ref, dq_ref, ddq_ref)`` for the tracking controller.

When to replan (checked each tick, at most one plan in flight, requests at least
`min_interval` apart):

- there is a goal and no plan yet, or the goal changed (by more than `goal_tolerance`);
- the human moved enough to matter: an avoided part moved more than `human_move_threshold`
  since the human snapshot the current plan was made with, and the rest of the current plan
  comes within d_min + `relevance_margin` of the human now, or the plan itself was bent by
  the human (its clearance was below `relevance_margin`) and may now be shortened; once the
  plan has reached the goal and the robot holds there, only when the human comes within
  d_min + `hold_relevance_margin` of the held pose (a worker reaching in to insert must not
  chase the container away; the safety controller guards the near term either way);
- the plan is nearly consumed (less than `consumed_fraction` of its duration left) and its
  end is not the goal;
- the robot is off the reference by more than `deviation_threshold` (the safety controller
  overrode the tracking), or the last plan failed (retried after `min_interval`).

No plan is requested while the human estimate is invalid (the safety controller brakes).

Timing. A plan requested at time t starts at t_s = t + `latency`, from the state the current
reference will have at t_s (or, when the robot is off the reference, from the measured state
extrapolated to t_s); it becomes the reference at t_s, or when it arrives if later. Two modes:

- ``"deterministic"`` (simulation): the plan is computed at once and held back until t_s, so
  the arrival time is the modelled latency and episodes repeat bit for bit.
- ``"thread"`` (real time): the plan runs in a background thread
  (`concurrent.futures.ThreadPoolExecutor`, one worker); `update` and `reference` only poll.

Before the first plan, or when planning fails, the reference is the fallback: a straight
joint-space quintic (minimum jerk from rest) from the current reference state to the goal,
slowed until it respects v_max and a_max. When the goal itself is infeasible (inside the
human's forbidden zone) the fallback holds the current position instead of driving toward it.
A plan is followed along a C2 cubic spline through its knots (start velocity = the plan's
start velocity, zero at the end); after its end the reference holds the last knot.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field
from scipy.interpolate import CubicSpline

from proact.config import Config
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.planning.cfs import (
    CFSPlanner,
    PlanningProblem,
    PlanResult,
    avoided_obstacles,
    predict_human_obstacles,
)
from proact.robot.model import Robot
from proact.trajectory import Quintic, minimum_jerk_duration

_TWO_PI = 2 * math.pi  # the same float as numpy's 2 * np.pi

__all__ = [
    "FallbackReference",
    "Reference",
    "ReplanConfig",
    "ReplanStats",
    "Replanner",
    "SplineReference",
]

FloatArray = NDArray[np.float64]
RefTriple = tuple[FloatArray, FloatArray, FloatArray]


class ReplanConfig(Config):
    """When and how to replan (times [s], lengths [m], angles [rad])."""

    mode: Literal["deterministic", "thread"] = "deterministic"
    latency: float = Field(0.05, ge=0.0, le=5.0)  # modelled (deterministic) / expected (thread)
    min_interval: float = Field(0.1, ge=0.0, le=10.0)  # between plan requests
    goal_tolerance: float = Field(1e-3, gt=0.0)  # goal changed / reached
    human_move_threshold: float = Field(0.05, gt=0.0)
    relevance_margin: float = Field(0.15, ge=0.0)
    hold_relevance_margin: float = Field(0.0, ge=0.0)  # [m] while holding at the goal
    hold_tolerance: float = Field(0.02, gt=0.0)  # [rad] the robot counts as at its goal
    consumed_fraction: float = Field(0.5, ge=0.0, le=1.0)
    deviation_threshold: float = Field(0.1, gt=0.0)
    prediction_time: float = Field(0.5, ge=0.0, le=10.0)  # human velocity extrapolation


# ---------------------------------------------------------------------------- references
class Reference:
    """A joint reference over time: ``evaluate(t) -> (q, dq, ddq)`` each (dof,)."""

    def evaluate(self, t: float) -> RefTriple:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def end_time(self) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def holding(self, t: float) -> bool:
        """True when `evaluate` returns the final hold for every time >= t [s] (False when
        not known)."""
        del t
        return False

    def positions(self, times: ArrayLike) -> FloatArray:
        """q (H, dof) at the times (H,) [s]: the rows `evaluate(t)[0]`, bit for bit."""
        return np.stack([self.evaluate(float(tk))[0] for tk in np.asarray(times).reshape(-1)])


class SplineReference(Reference):
    """A plan's knots (n+1, dof) at t_start + k dt, joined by a clamped C2 cubic spline.

    The end velocity is zero; after the last knot the reference holds it.
    """

    def __init__(self, t_start: float, dt: float, knots: ArrayLike, dq_start: ArrayLike) -> None:
        Q = np.asarray(knots, dtype=np.float64)
        self.t_start = float(t_start)
        self.dt = float(dt)
        self.knots = Q
        n = Q.shape[0] - 1
        ts = np.arange(n + 1) * self.dt
        dq0 = np.asarray(dq_start, dtype=np.float64).reshape(Q.shape[1])
        spline = CubicSpline(ts, Q, axis=0, bc_type=((1, dq0), (1, np.zeros(Q.shape[1]))))
        self._c = np.asarray(spline.c)  # (4, n, dof), highest power first
        self._n = n

    @property
    def end_time(self) -> float:
        return self.t_start + self._n * self.dt

    def holding(self, t: float) -> bool:
        return t - self.t_start >= self._n * self.dt  # the test of `evaluate`, monotone in t

    def evaluate(self, t: float) -> RefTriple:
        tau = t - self.t_start
        if tau >= self._n * self.dt:
            return (
                self.knots[-1].copy(),
                np.zeros(self.knots.shape[1]),
                np.zeros(self.knots.shape[1]),
            )
        tau = max(tau, 0.0)
        i = min(int(tau // self.dt), self._n - 1)
        s = tau - i * self.dt
        c3, c2, c1, c0 = self._c[:, i]
        q = ((c3 * s + c2) * s + c1) * s + c0
        dq = (3.0 * c3 * s + 2.0 * c2) * s + c1
        ddq = 6.0 * c3 * s + 2.0 * c2
        return q, dq, ddq

    def positions(self, times: ArrayLike) -> FloatArray:
        """q (H, dof) at the times (H,) [s] in one batch: per row the same float operations
        as `evaluate` (the piece and offset found per time in plain floats, the polynomial
        evaluated for all rows at once), so the rows equal `evaluate(t)[0]` bit for bit."""
        n, dt, t0 = self._n, self.dt, self.t_start
        piece: list[int] = []
        offset: list[float] = []
        for t in np.asarray(times, dtype=np.float64).reshape(-1).tolist():
            tau = t - t0
            if tau >= n * dt:  # the hold: the last knot (set below), as in `evaluate`
                piece.append(-1)
                offset.append(0.0)
                continue
            tau = max(tau, 0.0)
            i = min(int(tau // dt), n - 1)
            piece.append(i)
            offset.append(tau - i * dt)
        idx = np.array(piece, dtype=np.intp)
        s = np.array(offset)[:, None]
        c3, c2, c1, c0 = self._c[:, idx]  # (H, dof) each
        q = ((c3 * s + c2) * s + c1) * s + c0
        held = idx < 0
        if held.any():
            q[held] = self.knots[-1]
        return np.asarray(q)


class FallbackReference(Reference):
    """Straight joint-space quintic from (q_start, dq_start, 0) to (q_goal, 0, 0).

    The duration starts at the minimum-jerk time for the joints' limits and grows by 20 %
    until the sampled peaks respect v_max and a_max (at most 40 times). With `q_goal` None
    it holds q_start.
    """

    def __init__(
        self,
        robot: Robot,
        t_start: float,
        q_start: ArrayLike,
        dq_start: ArrayLike,
        q_goal: ArrayLike | None,
    ) -> None:
        self.t_start = float(t_start)
        q0 = np.asarray(q_start, dtype=np.float64).reshape(robot.dof)
        v0 = np.asarray(dq_start, dtype=np.float64).reshape(robot.dof)
        if q_goal is None:
            qg, v0 = q0.copy(), np.zeros(robot.dof)
        else:
            qg = np.asarray(q_goal, dtype=np.float64).reshape(robot.dof)
            d = qg - q0
            qg = np.where(robot.continuous, q0 + (d + np.pi) % (2 * np.pi) - np.pi, qg)
        self.q_start, self.q_goal = q0, qg
        delta = qg - q0
        T = max(minimum_jerk_duration(delta, robot.v_max, robot.a_max), 1e-3)
        s = np.linspace(0.0, 1.0, 101)
        a_max = np.where(np.isfinite(robot.a_max), robot.a_max, np.inf)
        for _ in range(40):
            _, v, a = Quintic.to_rest(q0, v0, qg, T).evaluate(s * T)
            if np.all(np.abs(v) <= robot.v_max * (1 + 1e-9)) and np.all(np.abs(a) <= a_max):
                break
            T *= 1.2
        self.duration = T
        self._quintic = Quintic.to_rest(q0, v0, qg, T)

    @property
    def end_time(self) -> float:
        return self.t_start + self.duration

    def holding(self, t: float) -> bool:
        return t - self.t_start >= self.duration  # the test of `evaluate`, monotone in t

    def evaluate(self, t: float) -> RefTriple:
        if t - self.t_start >= self.duration:
            return self.q_goal.copy(), np.zeros_like(self.q_goal), np.zeros_like(self.q_goal)
        return self._quintic.evaluate(max(t - self.t_start, 0.0))


def _max_norm(d: FloatArray) -> float:
    """max over rows of |d_i| [m] for d (n, 3) (0 for n = 0)."""
    return float(np.sqrt(np.max(np.vecdot(d, d), initial=0.0)))


def _drop_repeated_tail(Q: FloatArray) -> FloatArray:
    """Q (n, dof) without the rows of its trailing run of rows equal to the last one, except
    the first row of that run (n >= 1 rows are kept)."""
    same = (Q == Q[-1]).all(axis=1)
    keep = Q.shape[0] - int(np.argmin(same[::-1])) + 1 if not same.all() else 1
    return Q[:keep]


# ---------------------------------------------------------------------------- the replanner
@dataclass
class ReplanStats:
    """Counters and the last outcome."""

    requests: int = 0
    plans: int = 0  # adopted plans
    failures: int = 0
    infeasible_goals: int = 0
    solve_times: list[float] = field(default_factory=list)  # [s]
    last_status: str = ""
    last_reason: str = ""
    triggers: dict[str, int] = field(default_factory=dict)
    statuses: dict[str, int] = field(default_factory=dict)  # result status -> solves
    iterations: list[int] = field(default_factory=list)  # CFS iterations per solve


@dataclass(frozen=True)
class _Request:
    t_request: float
    t_start: float
    goal: FloatArray
    human: Capsules  # the avoided parts when requested
    dq_start: FloatArray


class Replanner:
    """Keeps a joint reference toward the current goal, replanning with CFS when needed."""

    def __init__(
        self,
        planner: CFSPlanner,
        spec: SafetySpec | None = None,
        config: ReplanConfig | None = None,
    ) -> None:
        self.planner = planner
        self.robot = planner.robot
        self._continuous = tuple(bool(c) for c in np.asarray(self.robot.continuous).reshape(-1))
        self.spec = SafetySpec.default() if spec is None else spec
        self.config = ReplanConfig() if config is None else config
        self.stats = ReplanStats()
        self._executor: cf.ThreadPoolExecutor | None = None
        self.reset()

    def reset(self) -> None:
        """Forget plans and goals (a new episode)."""
        self._goal: FloatArray | None = None
        self._ref: Reference | None = None
        self._plan: PlanResult | None = None
        self._plan_req: _Request | None = None
        self._pending: tuple[_Request, PlanResult | cf.Future[PlanResult]] | None = None
        self._last_request = -np.inf
        self._failed = False
        self._dirty = False  # the goal changed and no plan was requested for it yet
        self._last_q_ref: tuple[Reference, float, FloatArray] | None = None
        # (knots, part names, a, b, radius + pos_bound, clearance) of the last computed
        # clearance (`_clearance_below`)
        self._clear_anchor: (
            tuple[FloatArray, tuple[str, ...] | None, FloatArray, FloatArray, FloatArray, float]
            | None
        ) = None
        self.stats = ReplanStats()

    def restart(self, t: float, q: ArrayLike, dq: ArrayLike) -> None:
        """Take over from (q, dq) at `t` [s] after another stage drove the arm (the fail-safe's
        retreat): the old plan and any plan in flight are dropped, the reference holds q, and
        the next `update` requests a plan to the goal from there."""
        q = np.asarray(q, dtype=np.float64).reshape(self.robot.dof)
        self._ref = FallbackReference(self.robot, t, q, np.asarray(dq, np.float64), None)
        self._plan, self._plan_req, self._pending = None, None, None
        self._failed = False
        self._dirty = self._goal is not None
        self._last_request = -np.inf

    def close(self) -> None:
        """Stop the background thread (thread mode)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    @property
    def plan(self) -> PlanResult | None:
        """The plan the reference follows now (None before the first or on the fallback)."""
        return self._plan

    @property
    def goal(self) -> FloatArray | None:
        return None if self._goal is None else self._goal.copy()

    # ---------------------------------------------------------------- reference
    def reference(self, t: float) -> RefTriple:
        """(q_ref, dq_ref, ddq_ref) (dof,) each at time t [s]; never blocks."""
        self._poll(t)
        if self._ref is None:
            raise RuntimeError("Replanner.reference: call update() with the robot state first")
        triple = self._ref.evaluate(t)
        # The next tick's `update` at this t (now + the control period) asks again for q.
        self._last_q_ref = (self._ref, t, triple[0].copy())
        return triple

    def _q_ref(self, t: float) -> FloatArray:
        """q (dof,) of the reference at `t` [s] (read only), from the last `reference` call
        when it asked for the same time of the same reference."""
        assert self._ref is not None
        last = self._last_q_ref
        if last is not None and last[0] is self._ref and last[1] == t:
            return last[2]
        return self._ref.evaluate(t)[0]

    # ---------------------------------------------------------------- tick
    def update(
        self,
        t: float,
        q: ArrayLike,
        dq: ArrayLike,
        goal: ArrayLike | None,
        human: HumanEstimate,
    ) -> None:
        """One control tick at time t [s]: the robot state (q, dq), the goal (dof,) or None
        (keep the current one) and the human estimate. Requests a plan when needed."""
        cfg = self.config
        q = np.asarray(q, dtype=np.float64).reshape(self.robot.dof)
        dq = np.asarray(dq, dtype=np.float64).reshape(self.robot.dof)
        if self._ref is None:
            self._ref = FallbackReference(self.robot, t, q, np.zeros_like(q), None)
        if goal is not None:
            g = np.asarray(goal, dtype=np.float64).reshape(self.robot.dof)
            if self._goal is None or self._angle_gap(g, self._goal) > cfg.goal_tolerance:
                self._goal = g
                self._dirty = True
                self._failed = False
                if self._plan is None:
                    q_r, dq_r, _ = self._ref.evaluate(t)
                    self._ref = FallbackReference(self.robot, t, q_r, dq_r, g)
        self._poll(t)
        if self._goal is None or not human.valid:
            return
        trigger = self._trigger(t, q, human)
        if trigger is None:
            return
        if self._pending is not None:
            if trigger == "goal" and cfg.mode == "deterministic":
                self._pending = None  # computed for the old goal: drop it
            else:
                return  # one plan in flight at a time; a goal change is retried on arrival
        if trigger != "goal" and t - self._last_request < cfg.min_interval:
            return
        self.stats.triggers[trigger] = self.stats.triggers.get(trigger, 0) + 1
        self._request(t, q, dq, human, warm=trigger != "goal")

    def _angle_gap(self, a: FloatArray, b: FloatArray) -> float:
        """max_j |a_j - b_j| [rad or m], continuous joints' differences wrapped to [-pi, pi).

        Plain floats (a handful of joints: cheaper than numpy's per-call cost); the same IEEE
        operations as the array form, so the same value bit for bit (NaN propagates)."""
        gap = 0.0
        for x, y, wrap in zip(a.tolist(), b.tolist(), self._continuous, strict=True):
            d = x - y
            if wrap:
                d = (d + math.pi) % _TWO_PI - math.pi
            g = abs(d)
            if g > gap or g != g:  # g != g: NaN, kept (nothing compares greater than it)
                gap = g
                if g != g:
                    break
        return gap

    def _trigger(self, t: float, q: FloatArray, human: HumanEstimate) -> str | None:
        """Why a plan is needed now, or None."""
        cfg = self.config
        assert self._goal is not None and self._ref is not None
        if self._dirty:
            return "goal"
        if self._plan is None:
            return "retry" if self._failed else "first"
        if self._plan is None or self._plan_req is None:
            return None
        q_r = self._q_ref(t)
        if self._angle_gap(q, q_r) > cfg.deviation_threshold:
            return "deviation"
        reached = self._angle_gap(self._plan.goal, self._goal) <= cfg.goal_tolerance
        remaining = self._ref.end_time - t
        if not reached and remaining < cfg.consumed_fraction * self._plan.duration:
            return "consumed"
        avoided, _ = avoided_obstacles(human, self.spec)
        now = avoided.capsules
        before = self._plan_req.human
        if len(now) != len(before) or now.names != before.names:
            return "human"
        if len(now):
            moved = max(
                float(np.max(np.linalg.norm(now.a - before.a, axis=1))),
                float(np.max(np.linalg.norm(now.b - before.b, axis=1))),
            )
            if moved > cfg.human_move_threshold:
                holding = reached and self._angle_gap(q, self._goal) < cfg.hold_tolerance
                if holding:
                    if self._clearance_below(t, avoided, cfg.hold_relevance_margin):
                        return "human"
                    return None
                if self._plan.min_clearance < cfg.relevance_margin:
                    return "human"
                if self._clearance_below(t, avoided, cfg.relevance_margin):
                    return "human"
        return None

    def _clearance_below(self, t: float, human: HumanEstimate, margin: float) -> bool:
        """Whether `_remaining_clearance(t, human)` < `margin` [m], the same answer, skipping
        the distance query when a Lipschitz bound decides it.

        The clearance is min over the plan's knots and the avoided parts of D - d_min, and D
        moves by at most delta = max over parts of max(|a - a0|, |b - b0|) + |r' - r0'|
        (a, b the axis end points, r' = radius + pos_bound the obstacle's radius) when the
        robot's knots are the same (a segment's points are convex combinations of its ends).
        So with the knots bit-equal to those of the last computed value c0 (the usual case:
        the robot holding at its goal) and the same parts, c0 - delta >= margin proves "not
        below" and c0 + delta < margin proves "below" (delta gets 1e-9 m against round-off);
        otherwise the clearance is computed and becomes the new c0.
        """
        Q = self._remaining_knots(t)
        caps = human.capsules
        r = caps.radius + human.pos_bound
        anchor = self._clear_anchor
        if (
            anchor is not None
            and anchor[0].shape == Q.shape
            and anchor[1] == caps.names
            and anchor[2].shape == caps.a.shape
            and bool((anchor[0] == Q).all())
        ):
            _, _, a0, b0, r0, c0 = anchor
            moved = max(_max_norm(caps.a - a0), _max_norm(caps.b - b0))
            delta = moved + float(np.max(np.abs(r - r0), initial=0.0)) + 1e-9
            if c0 - delta >= margin:
                return False
            if c0 + delta < margin:
                return True
        c = self._clearance_of(Q, human)
        self._clear_anchor = (Q.copy(), caps.names, caps.a.copy(), caps.b.copy(), r, c)
        return c < margin

    def _remaining_clearance(self, t: float, human: HumanEstimate) -> float:
        """min d - d_min [m] of the rest of the current plan against the human now (its
        avoided parts)."""
        return self._clearance_of(self._remaining_knots(t), human)

    def _remaining_knots(self, t: float) -> FloatArray:
        """The plan's configurations (k, dof) at t + dt .. t + horizon dt (`_clearance_of`).

        The human is held (no prediction), so every step sees the same obstacles and a run
        of equal configurations at the end (the reference holding its last knot, the usual
        case while the robot holds at its goal) has equal distances: only its first row is
        kept (the minimum is the same, bit for bit, and a held pose costs 1 row, not 20).
        """
        assert self._ref is not None and self._plan is not None
        dt = self._plan.dt
        times = t + dt * np.arange(1, self.planner.config.horizon + 1)
        if self._ref.holding(float(times[0])):  # every step is the hold pose
            return self._ref.evaluate(float(times[0]))[0][None, :]
        return _drop_repeated_tail(self._ref.positions(times))

    def _clearance_of(self, Q: FloatArray, human: HumanEstimate) -> float:
        """min d - d_min [m] of the knots Q (k, dof) against the held human (avoided parts)."""
        assert self._plan is not None
        dt = self._plan.dt
        caps, d_min = predict_human_obstacles(human, self.spec, 1, dt, prediction_time=0.0)
        if len(caps[0]) == 0:
            return float("inf")
        prob = PlanningProblem.create(self.robot, Q[0], None, Q[-1], caps[0], d_min, len(Q))
        return self.planner.clearance(Q, prob)

    # ---------------------------------------------------------------- planning
    def _start_state(
        self, t: float, t_s: float, q: FloatArray, dq: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        assert self._ref is not None
        q_r, _, _ = self._ref.evaluate(t)
        if self._angle_gap(q, q_r) > self.config.deviation_threshold:
            qs, vs = q + dq * (t_s - t), dq
        else:
            qs, vs, _ = self._ref.evaluate(t_s)
        vmax = self.robot.v_max
        return self.robot.clip(qs), np.clip(vs, -vmax, vmax)

    def _request(
        self, t: float, q: FloatArray, dq: FloatArray, human: HumanEstimate, *, warm: bool
    ) -> None:
        cfg = self.config
        assert self._goal is not None
        n, dt = self.planner.config.horizon, self.planner.config.dt
        t_s = t + cfg.latency
        q_s, v_s = self._start_state(t, t_s, q, dq)
        obstacles, d_min = predict_human_obstacles(
            human, self.spec, n, dt, prediction_time=cfg.prediction_time
        )
        problem = self.planner.problem(q_s, v_s, self._goal, obstacles, d_min)
        Q_init = None
        if warm and self._plan is not None and self._ref is not None:
            Q_init = np.stack([self._ref.evaluate(t_s + k * dt)[0] for k in range(1, n + 1)])
            # The warm start holds the old end; ramp it onto the (unwrapped) goal.
            Q_init[-1] = problem.q_goal
        req = _Request(
            t, t_s, self._goal.copy(), avoided_obstacles(human, self.spec)[0].capsules, v_s
        )
        self._last_request = t
        self._dirty = False
        self.stats.requests += 1
        if cfg.mode == "deterministic":
            self._pending = (req, self.planner.plan(problem, Q_init))
        else:
            if self._executor is None:
                self._executor = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix="cfs")
            self._pending = (req, self._executor.submit(self.planner.plan, problem, Q_init))

    def _poll(self, t: float) -> None:
        """Adopt a pending plan whose start time has come and which has arrived."""
        if self._pending is None:
            return
        req, item = self._pending
        if isinstance(item, cf.Future):
            if not item.done():
                return
            result = item.result()
        else:
            result = item
        if t < req.t_start:
            if isinstance(item, cf.Future):
                self._pending = (req, result)
            return
        self._pending = None
        self.stats.solve_times.append(result.solve_time)
        self.stats.statuses[result.status] = self.stats.statuses.get(result.status, 0) + 1
        self.stats.iterations.append(int(result.iterations))
        self.stats.last_status, self.stats.last_reason = result.status, result.reason
        if self._goal is None or self._angle_gap(req.goal, self._goal) > self.config.goal_tolerance:
            return  # planned for an old goal
        assert self._ref is not None
        if result.feasible and result.status in ("converged", "max_iterations"):
            self._plan, self._plan_req = result, req
            self._ref = SplineReference(req.t_start, result.dt, result.trajectory, req.dq_start)
            self._failed = False
            self.stats.plans += 1
            return
        self.stats.failures += 1
        self._failed = True
        self._plan, self._plan_req = None, None
        q_r, dq_r, _ = self._ref.evaluate(t)
        goal_bad = result.status == "infeasible" and "goal" in result.reason
        if goal_bad:
            self.stats.infeasible_goals += 1
        self._ref = FallbackReference(self.robot, t, q_r, dq_r, None if goal_bad else self._goal)
