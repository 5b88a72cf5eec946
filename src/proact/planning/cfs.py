"""Trajectory planning by the convex feasible set algorithm (CFS).

The problem (the paper's Eq. 1, outer part): find joint positions q_1..q_n at times k dt from
the current state (q_0, dq_0) to the goal q_G that minimise

    J = dt sum_{k=1..n} (w_goal |q_k - q_G|^2 + w_velocity |v_k|^2)
      + dt sum_{k=0..n} w_acceleration |a_k|^2 + w_terminal |q_n - q_G|^2

with finite differences v_k = (q_k - q_{k-1}) / dt, a_k = (q_{k+1} - 2 q_k + q_{k-1}) / dt^2,
q_{-1} = q_0 - dq_0 dt (the current velocity) and q_{n+1} = q_n (the plan ends at rest: the
last row a_n is the deceleration to a stop and is limited like the others), subject to

    q_min <= q_k <= q_max  (joints with finite limits only; continuous joints are free)
    |v_k| <= v_max,  |a_k| <= a_max,
    d_ij(q_k) >= d_min_j   for every robot capsule i, obstacle capsule j, step k = 1..n,

where d_ij is the capsule surface distance to the (predicted) human capsule j at step k.

CFS (Liu, Lin, Tomizuka, "The convex feasible set algorithm for real time optimization in
motion planning", SIAM J. Control Optim. 2018) replaces each non-convex distance constraint by
its linearisation at the current reference trajectory q^r,

    d_ij(q^r_k) + grad d_ij(q^r_k) (q_k - q^r_k) >= d_min_j,

solves the resulting QP (one quadprog call), takes its solution as the new reference and
repeats until the step max |q - q^r| falls below `tolerance`. A fixed point satisfies the KKT
conditions of the original problem, so CFS and SLSQP reach the same local optimum from the
same start (the benchmark and tests check the objective to 1e-4).

The iteration (`CFSPlanner.plan`), each step a method of a few lines:

1. goal check (once): a goal inside the forbidden zone ends the call (see below);
2. distances at the reference q^r and the convergence test on the objective (the relative
   change of J below `objective_tolerance` at a feasible reference);
3. screen: choose the (step, robot capsule, obstacle) pairs that get explicit rows;
4. linearise: their distance gradients at q^r;
5. solve the QP (`proact.planning.qp`), checking the left-out rows afterwards;
6. convergence test on the step max |q - q^r| < `tolerance`; q becomes the new q^r.

Building the QP is apart from solving it: `cost_matrices`, `limit_constraints` and
`distance_constraints` each return plain arrays in the convention
``min 1/2 x^T H x + f^T x  s.t.  G x <= h`` over x = [q_1; ...; q_n] (step-major), so each
piece is testable alone (`CFSPlanner.build_qp` assembles the full QP of one iteration). For
speed, `plan` never forms the full QP: distance rows (and their gradients) are formed only
for pairs near activity or within reach of a step like the last one; a row left out is
checked after the solve with a bound on the distance gradient
(`TrajectoryKinematics.gradient_bound`: slack >= bound |q_k - q_ref_k| proves it holds) and
added otherwise. `proact.planning.qp` solves each QP exactly over the rows passed (its
docstring states the QP and the KKT check), so each iterate is that of plain CFS with every
row (tests/planning/test_cfs_screening.py checks it).

`proact.planning.reference.solve_slsqp` states the identical problem for SciPy's SLSQP with
the exact (non-linearised) distance constraints: the reference for tests and benchmark.

A goal inside the forbidden zone of the human (some pair closer than d_min at the goal
against the last predicted human pose) is not an error: `plan` returns status "infeasible"
with the reason and a hold-in-place trajectory, feasible False.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from proact.config import Config
from proact.environment import (
    DEFAULT_ENVIRONMENT,
    EnvironmentConfig,
    trajectory_environment_constraints,
)
from proact.errors import PlanningError
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.planning import qp
from proact.planning.kinematics import (
    TrajectoryDistances,
    TrajectoryKinematics,
    TrajectoryPairGeometry,
)
from proact.planning.qp import CostAndLimits, QPInfeasible, SparseMatrix
from proact.robot.model import Robot
from proact.trajectory import minimum_jerk, minimum_jerk_duration

__all__ = [
    "CFSConfig",
    "CFSPlanner",
    "PlanResult",
    "PlanStatus",
    "PlanningProblem",
    "QPPieces",
    "avoided_obstacles",
    "cost_matrices",
    "cost_offset",
    "cost_operator",
    "cost_residuals",
    "distance_constraints",
    "initial_trajectory",
    "limit_bounds",
    "limit_constraints",
    "limit_rows",
    "objective",
    "predict_human_obstacles",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
PlanStatus = Literal["converged", "max_iterations", "infeasible", "failed"]


class CFSConfig(Config):
    """Settings of the CFS planner (weights are per unit of the term they multiply)."""

    horizon: int = Field(20, ge=2, le=1000)  # number of steps n
    dt: float = Field(0.1, gt=0.0, le=5.0)  # [s] between steps
    w_goal: float = Field(1.0, ge=0.0)  # [1/(rad^2 s)] tracking toward the goal, every step
    w_terminal: float = Field(10.0, ge=0.0)  # [1/rad^2] extra on the last step
    w_velocity: float = Field(0.1, ge=0.0)  # [s/rad^2] on |v_k|^2
    w_acceleration: float = Field(0.01, ge=0.0)  # [s^3/rad^2] on |a_k|^2
    tolerance: float = Field(1e-5, gt=0.0)  # [rad] stop when max |q - q_ref| is below this
    # ... or when the relative change of J is below this and the iterate is feasible. CFS
    # converges linearly and can plateau (measured: 3e-5 stopped one scene 6e-3 short of
    # its optimum; 1e-5 stays within 2e-5 on the demo scenes).
    objective_tolerance: float = Field(1e-5, ge=0.0)
    max_iterations: int = Field(30, ge=1)
    feasibility_tolerance: float = Field(1e-4, ge=0.0)  # [m] distance shortfall accepted
    screen_distance: float = Field(
        0.15, ge=0.0
    )  # [m] pairs nearer than d_min + this start in the QP
    max_push: float = Field(0.1, gt=0.0)  # [m] most a violated pair is asked to gain per iteration
    regularization: float = Field(1e-9, ge=0.0)  # added to the Hessian diagonal
    # the table and the floor: every step keeps `clearance` above them (None: no rows)
    environment: EnvironmentConfig | None = DEFAULT_ENVIRONMENT


class QPPieces(NamedTuple):
    """``min 1/2 x^T H x + f^T x  s.t.  G x <= h``."""

    H: FloatArray  # (N, N), N = n * dof
    f: FloatArray  # (N,)
    G: FloatArray  # (r, N)
    h: FloatArray  # (r,)


@dataclass(frozen=True)
class PlanningProblem:
    """One planning problem: the start state, the goal and the obstacles at each step.

    q0, dq0, q_goal: (dof,) [rad, rad/s]. The goal of a continuous joint is taken at its
    equivalent angle nearest q0 (use `PlanningProblem.create`, which does that).
    obs_a, obs_b: (n, m, 3) [m] obstacle (human) capsule axes at steps 1..n; obs_r (n, m) [m];
    d_min (m,) [m] per obstacle capsule; names: (m,) labels or None.
    """

    q0: FloatArray
    dq0: FloatArray
    q_goal: FloatArray
    obs_a: FloatArray
    obs_b: FloatArray
    obs_r: FloatArray
    d_min: FloatArray
    names: tuple[str, ...] | None = None

    @property
    def horizon(self) -> int:
        return int(self.obs_a.shape[0])

    @property
    def n_obstacles(self) -> int:
        return int(self.obs_a.shape[1])

    @classmethod
    def create(
        cls,
        robot: Robot,
        q0: ArrayLike,
        dq0: ArrayLike | None,
        q_goal: ArrayLike,
        obstacles: Capsules | Sequence[Capsules] | None,
        d_min: float | ArrayLike,
        horizon: int,
    ) -> PlanningProblem:
        """Validate and assemble a problem.

        `obstacles`: one `Capsules` (static, used at every step) or a sequence of `horizon`
        `Capsules` with the same number of capsules (the predicted human at steps 1..n), or
        None for no obstacles. `d_min`: one value or one per obstacle capsule [m].
        """
        dof = robot.dof
        q0_ = np.asarray(q0, dtype=np.float64).reshape(-1)
        dq0_ = np.zeros(dof) if dq0 is None else np.asarray(dq0, dtype=np.float64).reshape(-1)
        qg = np.asarray(q_goal, dtype=np.float64).reshape(-1)
        for name, v in (("q0", q0_), ("dq0", dq0_), ("q_goal", qg)):
            if v.shape != (dof,) or not np.isfinite(v).all():
                raise PlanningError(f"{name} must be {dof} finite values, got {v.shape}")
        cont = robot.continuous
        dg = qg - q0_
        qg = np.where(cont, q0_ + (dg - 2 * np.pi * np.round(dg / (2 * np.pi))), qg)
        if obstacles is None:
            caps: list[Capsules] = [Capsules.empty()] * horizon
        elif isinstance(obstacles, Capsules):
            caps = [obstacles] * horizon
        else:
            caps = list(obstacles)
            if len(caps) != horizon:
                raise PlanningError(
                    f"obstacles: need {horizon} capsule sets (steps 1..n), got {len(caps)}"
                )
        m = len(caps[0])
        if any(len(c) != m for c in caps):
            raise PlanningError("obstacles: every step needs the same number of capsules")
        dm = np.broadcast_to(np.asarray(d_min, dtype=np.float64), (m,)).copy()
        if not (np.isfinite(dm).all() and (dm >= 0).all()):
            raise PlanningError(f"d_min must be finite and >= 0, got {dm.tolist()}")
        a = np.stack([c.a for c in caps]) if m else np.zeros((horizon, 0, 3))
        b = np.stack([c.b for c in caps]) if m else np.zeros((horizon, 0, 3))
        r = np.stack([c.radius for c in caps]) if m else np.zeros((horizon, 0))
        return cls(q0_, dq0_, qg, a, b, r, dm, caps[0].names if m else None)


@dataclass(frozen=True)
class PlanResult:
    """Outcome of one planning call.

    trajectory: (n+1, dof) [rad] q_0 (the start) .. q_n at times 0, dt, .., n dt.
    objective: J of the trajectory. feasible: it meets every limit and distance constraint
    (to `feasibility_tolerance`). min_clearance: min over steps and pairs of d - d_min [m]
    (+inf without obstacles). status: "converged", "max_iterations" (no fixed point within the
    budget; the last iterate is returned), "infeasible" (goal in the forbidden zone or no QP
    solution), "failed" (numerical trouble). reason: a readable sentence.
    """

    trajectory: FloatArray
    dt: float
    iterations: int
    solve_time: float  # [s] wall time of the whole call
    objective: float
    feasible: bool
    status: PlanStatus
    min_clearance: float
    reason: str = ""
    qp_solves: int = 0

    @property
    def goal(self) -> FloatArray:
        """Last configuration (dof,) of the trajectory."""
        return self.trajectory[-1]

    @property
    def duration(self) -> float:
        """[s] time span of the trajectory."""
        return (self.trajectory.shape[0] - 1) * self.dt


# ---------------------------------------------------------------------------- the QP pieces
@lru_cache(maxsize=16)
def _difference_matrices(n: int, dof: int) -> tuple[FloatArray, FloatArray]:
    """V (n dof, n dof) and A ((n+1) dof, n dof): the x-parts of the finite differences
    q_k - q_{k-1} (k=1..n) and q_{k+1} - 2 q_k + q_{k-1} (k=0..n) over x = [q_1..q_n],
    with q_{n+1} = q_n. Read-only, cached."""
    D1 = np.eye(n) - np.eye(n, k=-1)
    D2 = np.zeros((n + 1, n))
    for k in range(n + 1):  # row k: q_{k+1} - 2 q_k + q_{k-1}; q_j is column j-1 when 1<=j<=n
        for j, w in ((k + 1, 1.0), (k, -2.0), (k - 1, 1.0)):
            jj = min(j, n)  # q_{n+1} = q_n
            if jj >= 1:
                D2[k, jj - 1] += w
    eye = np.eye(dof)
    V = np.asarray(np.kron(D1, eye), dtype=np.float64)
    A = np.asarray(np.kron(D2, eye), dtype=np.float64)
    V.flags.writeable = False
    A.flags.writeable = False
    return V, A


def _difference_offsets(
    n: int, q0: FloatArray, dq0: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray]:
    """cv (n dof,), ca ((n+1) dof,) with V x - cv = q_k - q_{k-1} and A x - ca = the second
    difference, where q_0 = q0 and q_{-1} = q0 - dq0 dt."""
    dof = q0.shape[0]
    cv = np.zeros((n, dof))
    cv[0] = q0
    ca = np.zeros((n + 1, dof))
    ca[0] = q0 + dq0 * dt
    ca[1] = -q0
    return cv.reshape(-1), ca.reshape(-1)


def _cost_scales(config: CFSConfig) -> tuple[float, float, float, float]:
    dt = config.dt
    return (
        float(np.sqrt(dt * config.w_goal)),
        float(np.sqrt(config.w_terminal)),
        float(np.sqrt(dt * config.w_velocity) / dt),
        float(np.sqrt(dt * config.w_acceleration) / dt**2),
    )


def cost_operator(n: int, dof: int, config: CFSConfig) -> FloatArray:
    """M of the objective J(x) = |M x - c|^2; it depends only on n, dof and the weights."""
    V, A = _difference_matrices(n, dof)
    N = n * dof
    term = np.zeros((dof, N))
    term[:, N - dof :] = np.eye(dof)
    sg, st, sv, sa = _cost_scales(config)
    parts = [(sg, np.eye(N)), (st, term), (sv, V), (sa, A)]
    return np.vstack([s * Mb for s, Mb in parts if s > 0])


def cost_offset(problem: PlanningProblem, config: CFSConfig) -> FloatArray:
    """c of the objective J(x) = |M x - c|^2 for this problem's start and goal."""
    n = problem.horizon
    cv, ca = _difference_offsets(n, problem.q0, problem.dq0, config.dt)
    qg = problem.q_goal
    sg, st, sv, sa = _cost_scales(config)
    parts = [(sg, np.tile(qg, n)), (st, qg), (sv, cv), (sa, ca)]
    return np.concatenate([s * cb for s, cb in parts if s > 0])


def cost_residuals(problem: PlanningProblem, config: CFSConfig) -> tuple[FloatArray, FloatArray]:
    """(M, c) with J(x) = |M x - c|^2 (see the module docstring)."""
    M = cost_operator(problem.horizon, problem.q0.shape[0], config)
    return M, cost_offset(problem, config)


def cost_matrices(problem: PlanningProblem, config: CFSConfig) -> tuple[FloatArray, FloatArray]:
    """(H, f) of the objective: J(x) = 1/2 x^T H x + f^T x + |c|^2."""
    M, c = cost_residuals(problem, config)
    H = 2.0 * M.T @ M
    H[np.diag_indices_from(H)] += config.regularization
    return H, -2.0 * M.T @ c


def objective(x: ArrayLike, problem: PlanningProblem, config: CFSConfig) -> float:
    """J of the trajectory x = [q_1..q_n] (n dof,) or (n, dof)."""
    M, c = cost_residuals(problem, config)
    r = M @ np.asarray(x, dtype=np.float64).reshape(-1) - c
    return float(r @ r)


def limit_rows(robot: Robot, n: int, dt: float) -> tuple[FloatArray, NDArray[np.intp]]:
    """The constant part of the limit constraints: G (r, n dof) and, per row, its kind
    (0 position max, 1 position min, 2/3 velocity +/-, 4/5 acceleration +/-)."""
    dof = robot.dof
    N = n * dof
    V, A = _difference_matrices(n, dof)
    Gs: list[FloatArray] = []
    kinds: list[NDArray[np.intp]] = []
    bounded = np.tile(robot.bounded, n)
    if bounded.any():
        I = np.eye(N)[bounded]
        Gs += [I, -I]
        kinds += [np.full(I.shape[0], 0), np.full(I.shape[0], 1)]
    Gs += [V, -V]
    kinds += [np.full(N, 2), np.full(N, 3)]
    fin = np.tile(np.isfinite(robot.a_max), n + 1)
    if fin.any():
        Gs += [A[fin], -A[fin]]
        kinds += [np.full(int(fin.sum()), 4), np.full(int(fin.sum()), 5)]
    return np.vstack(Gs), np.concatenate(kinds).astype(np.intp)


def limit_bounds(robot: Robot, problem: PlanningProblem, dt: float) -> FloatArray:
    """h of the limit constraints G x <= h, rows as in `limit_rows`."""
    n = problem.horizon
    cv, ca = _difference_offsets(n, problem.q0, problem.dq0, dt)
    hs: list[FloatArray] = []
    bounded = np.tile(robot.bounded, n)
    if bounded.any():
        hs += [np.tile(robot.q_max, n)[bounded], -np.tile(robot.q_min, n)[bounded]]
    vlim = np.tile(robot.v_max * dt, n)
    hs += [vlim + cv, vlim - cv]
    fin = np.tile(np.isfinite(robot.a_max), n + 1)
    if fin.any():
        alim = np.tile(robot.a_max * dt**2, n + 1)[fin]
        hs += [alim + ca[fin], alim - ca[fin]]
    return np.concatenate(hs)


def limit_constraints(
    robot: Robot, problem: PlanningProblem, config: CFSConfig
) -> tuple[FloatArray, FloatArray]:
    """(G, h) of the position, velocity and acceleration limits: G x <= h.

    Position rows only for joints with finite limits; acceleration rows only where a_max is
    finite. Velocity and acceleration are the finite differences of the module docstring.
    """
    G, _ = limit_rows(robot, problem.horizon, config.dt)
    return G, limit_bounds(robot, problem, config.dt)


def distance_constraints(
    Q_ref: FloatArray,
    distances: TrajectoryDistances,
    d_min: FloatArray,
    max_push: float = np.inf,
) -> tuple[FloatArray, FloatArray]:
    """(G, h) of the linearised distance constraints at the reference Q_ref (n, dof).

    One row per (step k, robot capsule i, obstacle j), in that order:
    ``d + g (q_k - q_ref_k) >= d_req``  <=>  ``-g q_k <= d - d_req - g q_ref_k`` with
    ``d_req = min(d_min, d + max_push)``: a reference deep inside the forbidden zone is asked
    to come out by at most `max_push` [m] per iteration (the linearisation is only trusted
    that far); rows of a feasible reference are the plain CFS constraints.
    """
    n, dof = Q_ref.shape
    _, nc, m = distances.dist.shape
    g = distances.grad.reshape(n, nc * m, dof)
    d_req = np.minimum(d_min[None, None, :], distances.dist + max_push)
    rhs = (distances.dist - d_req).reshape(n, nc * m)
    rhs = rhs - np.einsum("kpd,kd->kp", g, Q_ref)
    G = np.zeros((n, nc * m, n, dof))
    idx = np.arange(n)
    G[idx, :, idx, :] = -g
    return G.reshape(n * nc * m, n * dof), rhs.reshape(-1)


def initial_trajectory(robot: Robot, problem: PlanningProblem, dt: float) -> FloatArray:
    """Straight joint-space line q0 -> q_goal with a minimum-jerk time law at the joints'
    limits (`proact.trajectory.minimum_jerk_duration`), sampled at steps 1..n: (n, dof)."""
    n = problem.horizon
    delta = problem.q_goal - problem.q0
    T = minimum_jerk_duration(delta, robot.v_max, robot.a_max)
    s = np.ones(n) if T <= 0 else np.arange(1, n + 1) * dt / T
    p, _, _ = minimum_jerk(s)
    return problem.q0[None, :] + p[:, None] * delta[None, :]


# ---------------------------------------------------------------------------- human prediction
def predict_human_obstacles(
    human: HumanEstimate,
    spec: SafetySpec,
    horizon: int,
    dt: float,
    *,
    prediction_time: float = 0.5,  # [s] extrapolate velocities this far, then hold
) -> tuple[list[Capsules], FloatArray]:
    """The avoided human parts at steps 1..n, by constant-velocity prediction.

    Each avoided capsule's end points move with their estimated velocities for up to
    `prediction_time`, then hold; the radius grows by the estimate's position bound
    (`pos_bound`) plus `vel_bound` times the extrapolated time. Returns the capsules per
    step and d_min (m,) per capsule from the safety specification. An invalid estimate or no
    avoided parts gives no obstacles.
    """
    if not human.valid or len(human.capsules) == 0:
        return [Capsules.empty()] * horizon, np.zeros(0)
    sub, d_min = avoided_obstacles(human, spec)
    caps = sub.capsules
    if len(caps) == 0:
        return [Capsules.empty()] * horizon, np.zeros(0)
    names = caps.names or tuple(f"part{i}" for i in range(len(caps)))
    out = []
    for k in range(1, horizon + 1):
        tk = min(k * dt, prediction_time)
        out.append(
            Capsules(
                caps.a + tk * sub.vel_a,
                caps.b + tk * sub.vel_b,
                caps.radius + sub.pos_bound + tk * sub.vel_bound,
                names,
            )
        )
    return out, d_min


def avoided_obstacles(human: HumanEstimate, spec: SafetySpec) -> tuple[HumanEstimate, FloatArray]:
    """The parts of `human` to keep away from and their d_min (m,) [m]: the worker's avoided
    parts (`spec.avoided_parts`) with the spec's d_min, and every part of any other person
    (names ``part#k``: the spec's allowed contact is the worker's only) with its largest d_min.
    One person: ``human.parts(spec.avoided_parts)``, as before.

    The last answer is kept (the replanner, its clearance check and the goal solver ask about
    the same estimate in one tick): the same `human` and `spec` objects (both immutable) give
    the same restricted estimate object back (read it, never write) and a copy of d_min."""
    global _last_avoided
    last = _last_avoided
    if last is not None and last[0] is human and last[1] is spec:
        return last[2], last[3].copy()
    sub, d_min = _avoided_obstacles(human, spec)
    _last_avoided = (human, spec, sub, d_min.copy())
    return sub, d_min


_last_avoided: tuple[HumanEstimate, SafetySpec, HumanEstimate, FloatArray] | None = None


def _avoided_obstacles(human: HumanEstimate, spec: SafetySpec) -> tuple[HumanEstimate, FloatArray]:
    """`avoided_obstacles` computed."""
    names = human.capsules.names
    if names is None:
        return human, np.full(len(human.capsules), 0.35)
    avoided = set(spec.avoided_parts)
    idx = [i for i, n in enumerate(names) if "#" in n or n in avoided]
    worst = max(spec.d_min(p) for p in spec.avoided_parts) if spec.avoided_parts else 0.35
    if not any("#" in n for n in names):
        sub = human.parts(spec.avoided_parts)
    else:
        sub = _subset(human, idx)
    sub_names = sub.capsules.names or ()
    d_min = np.asarray([worst if "#" in n else spec.d_min(n) for n in sub_names], dtype=np.float64)
    return sub, d_min.reshape(-1)


def _subset(e: HumanEstimate, idx: list[int]) -> HumanEstimate:
    """`e` restricted to the capsules `idx`."""
    assert e.safe_a is not None and e.safe_b is not None and e.person is not None
    return HumanEstimate(
        e.capsules.subset(idx),
        e.vel_a[idx],
        e.vel_b[idx],
        e.pos_bound[idx],
        e.vel_bound[idx],
        e.valid,
        e.stamp,
        e.age,
        e.safe_a[idx],
        e.safe_b[idx],
        e.lost,
        e.person[idx],
    )


# ---------------------------------------------------------------------------- the planner
# Distance pairs within this many times the last CFS step (times the gradient bound) of
# activity get explicit rows; any other row is verified after the solve (exactness does not
# depend on it; measured: 0, 0.5, 1 and 2 give the same times within noise).
_REACH_FACTOR = 2.0
# Solves of one iteration's QP, the push shrinking by 4 each time, before it counts as failed.
_PUSH_ATTEMPTS = 6


def _distance_bounds(
    Q_ref: FloatArray,
    dist: FloatArray,
    d_min: FloatArray,
    max_push: float,
    pair: IntArray,
    g: FloatArray,
) -> FloatArray:
    """h (K,) of `distance_constraints`' rows for the flat pairs `pair` (K,) with their
    gradients g (K, dof); dist (n, nc, m) at the reference Q_ref (n, dof)."""
    _, nc, m = dist.shape
    k, rest = np.divmod(pair, nc * m)
    d = dist.reshape(-1)[pair]
    d_req = np.minimum(d_min[rest % m], d + max_push)
    return d - d_req - np.vecdot(g, Q_ref[k])


@dataclass(frozen=True)
class _Iterate:
    """A reference trajectory q^r and its distances: where CFS linearises."""

    Q: FloatArray  # (n, dof) [rad] q^r_1..q^r_n
    geo: TrajectoryPairGeometry | None  # None without obstacles
    short: FloatArray  # (n, nc, m) [m] d - d_min at Q; empty without obstacles
    env: _EnvironmentRows | None = None  # the table/floor rows at Q (None: no environment)


@dataclass(frozen=True)
class _EnvironmentRows:
    """The linearised table/floor rows at a reference Q (n, dof), from
    `proact.environment.trajectory_environment_constraints`: one per (step k, constrained
    capsule c), flat index k * nce + c; the height gradient g (n nce, dof) and the room
    D - clearance (n nce,) [m] at Q. The row is D - clearance + g (q_k - q_ref_k) >= 0, like a
    distance row with d_min = clearance (and the same `max_push` cap when it is violated)."""

    step: IntArray  # (n nce,)
    g: FloatArray  # (n nce, dof) [m/rad]
    room: FloatArray  # (n nce,) [m]
    gq: FloatArray  # (n nce,) g . q_ref_k

    def bounds(self, push: float) -> FloatArray:
        """h of the rows -g q_k <= h for the push cap `push` [m]."""
        return np.asarray(self.room - np.minimum(0.0, self.room + push) - self.gq)


@dataclass
class _DistanceRows:
    """The linearised distance rows of one iteration: flat pairs k * nc * m + i * m + j and
    their gradients at the reference. Rows found unsafe to leave out are appended."""

    pair: IntArray  # (K,)
    g: FloatArray  # (K, dof)

    def add(self, pair: IntArray, g: FloatArray) -> None:
        self.pair = np.concatenate([self.pair, pair])
        self.g = np.concatenate([self.g, g])


@dataclass
class _Run:
    """What one `plan` call carries from iteration to iteration."""

    problem: PlanningProblem
    f: FloatArray  # (N,) linear cost term
    limits: CostAndLimits  # the limit rows (bounds of this start) and the objective
    active: IntArray  # rows active in the last QP: limit rows, then n_lim + flat pair
    last_step: float = np.inf  # [rad] largest |q_k - q^r_k| (2-norm over joints) so far
    J_prev: float = np.inf  # objective of the last reference
    J_change: float = np.inf  # |J - J_prev| at the current reference
    qp_solves: int = 0


_Constants = tuple[
    FloatArray, FloatArray, FloatArray, IntArray, FloatArray, SparseMatrix, SparseMatrix
]
_CONSTANTS: dict[tuple[object, ...], _Constants] = {}
_CONSTANTS_KEPT = 8  # distinct horizons / weights / robots kept a process


def _planner_constants(robot: Robot, config: CFSConfig) -> _Constants:
    """(M, R_inv, G_lim, lim_kind, G_lim R_inv, sparse G_lim, sparse M) of a horizon, weights
    and robot limits: the cost operator M, the inverse Cholesky factor R_inv of H = 2 M^T M +
    regularization I, and the limit rows. Computed once a process for each distinct M, limit
    rows and regularization (the dictionary key is their bytes, so a planner gets the arrays it
    would compute, bit for bit) and shared read-only: the Cholesky factor and the inverse of a
    (7 n)-square matrix are most of a planner's construction (0.4 s with threaded BLAS on a
    loaded machine; each episode builds a planner)."""
    n, dof = config.horizon, robot.dof
    M = cost_operator(n, dof, config)
    G_lim, lim_kind = limit_rows(robot, n, config.dt)
    key = (M.shape, G_lim.shape, M.tobytes(), G_lim.tobytes(), lim_kind.tobytes(),
           float(config.regularization))  # fmt: skip
    hit = _CONSTANTS.get(key)
    if hit is not None:
        return hit
    H = 2.0 * M.T @ M
    H[np.diag_indices_from(H)] += config.regularization
    try:
        L = np.linalg.cholesky(H)  # H = L L^T = R^T R with R = L^T
    except np.linalg.LinAlgError:
        raise PlanningError(
            "CFSConfig: the cost Hessian is not positive definite (are all weights 0?)"
        ) from None
    R_inv = np.linalg.inv(L.T)
    GR_lim = G_lim @ R_inv  # limit rows in the active-set metric
    out: _Constants = (M, R_inv, G_lim, lim_kind, GR_lim, SparseMatrix(G_lim), SparseMatrix(M))
    # Shared by every planner of the process: read-only, but for R_inv, which quadprog takes
    # as a writable buffer (it reads it: it copies its matrix argument).
    for arr in (M, G_lim, lim_kind, GR_lim, out[5].cols, out[5].w, out[6].cols, out[6].w):
        arr.flags.writeable = False
    while len(_CONSTANTS) >= _CONSTANTS_KEPT:
        del _CONSTANTS[next(iter(_CONSTANTS))]  # the oldest
    _CONSTANTS[key] = out
    return out


class CFSPlanner:
    """Plans joint trajectories for `robot` by CFS (see the module docstring).

    One planner per thread: it owns its kinematics workspace.
    """

    def __init__(self, robot: Robot, config: CFSConfig | None = None) -> None:
        self.robot = robot
        self.config = CFSConfig() if config is None else config
        self.kinematics = TrajectoryKinematics(robot)
        # Everything that depends only on the horizon, the weights and the robot: built once
        # a process (`_planner_constants`).
        k = _planner_constants(robot, self.config)
        self._M, self._R_inv, self._G_lim, self._lim_kind, self._GR_lim = k[:5]
        self._G_lim_sp, self._M_sp = k[5], k[6]

    def problem(
        self,
        q0: ArrayLike,
        dq0: ArrayLike | None,
        q_goal: ArrayLike,
        obstacles: Capsules | Sequence[Capsules] | None,
        d_min: float | ArrayLike = 0.35,
    ) -> PlanningProblem:
        """A `PlanningProblem` over this planner's horizon."""
        return PlanningProblem.create(
            self.robot, q0, dq0, q_goal, obstacles, d_min, self.config.horizon
        )

    def _distances(
        self, Q: FloatArray, problem: PlanningProblem, grad: bool
    ) -> TrajectoryDistances:
        return self.kinematics.distances(
            Q, problem.obs_a, problem.obs_b, problem.obs_r, gradients=grad
        )

    def _pair_gradients(self, geo: TrajectoryPairGeometry, pair: NDArray[np.intp]) -> FloatArray:
        """Gradients (K, dof) of the flat pairs k * nc * m + i * m + j."""
        _, nc, m = geo.dist.shape
        k, rest = np.divmod(pair, nc * m)
        i, j = np.divmod(rest, m)
        return self.kinematics.pair_gradients(geo, k, i, j)

    def clearance(self, Q: FloatArray, problem: PlanningProblem) -> float:
        """min over steps and pairs of d - d_min [m] for Q (n, dof); +inf without obstacles."""
        if problem.n_obstacles == 0:
            return float("inf")
        td = self._distances(Q, problem, False)
        return float(np.min(td.dist - problem.d_min[None, None, :]))

    def _objective(self, Q: FloatArray, problem: PlanningProblem) -> float:
        r = self._M @ Q.reshape(-1) - cost_offset(problem, self.config)
        return float(r @ r)

    def build_qp(
        self, problem: PlanningProblem, Q_ref: FloatArray, distances: TrajectoryDistances | None
    ) -> QPPieces:
        """The full QP of one CFS iteration at reference Q_ref (n, dof)."""
        H, f = cost_matrices(problem, self.config)
        G, h = limit_constraints(self.robot, problem, self.config)
        if distances is not None and problem.n_obstacles:
            Gd, hd = distance_constraints(Q_ref, distances, problem.d_min)
            G, h = np.vstack([G, Gd]), np.concatenate([h, hd])
        if self.config.environment is not None:
            Ge, he = trajectory_environment_constraints(self.robot, Q_ref, self.config.environment)
            G, h = np.vstack([G, Ge]), np.concatenate([h, he])
        return QPPieces(H, f, G, h)

    def _hold(
        self, problem: PlanningProblem, t0: float, status: PlanStatus, reason: str
    ) -> PlanResult:
        n = problem.horizon
        Q = np.repeat(problem.q0[None, :], n, axis=0)
        return PlanResult(
            np.vstack([problem.q0, Q]),
            self.config.dt,
            0,
            time.perf_counter() - t0,
            self._objective(Q, problem),
            False,
            status,
            self.clearance(Q, problem),
            reason,
            0,
        )

    def goal_clearance(self, problem: PlanningProblem) -> tuple[float, str]:
        """min of d - d_min [m] at the goal against the last predicted obstacles, and the
        nearest pair as "robot capsule / obstacle"."""
        if problem.n_obstacles == 0:
            return float("inf"), ""
        td = self.kinematics.distances(
            problem.q_goal[None, :],
            problem.obs_a[-1:],
            problem.obs_b[-1:],
            problem.obs_r[-1:],
            gradients=False,
        )
        return self._nearest(td.dist[0] - problem.d_min[None, :], problem)

    def _nearest(self, short: FloatArray, problem: PlanningProblem) -> tuple[float, str]:
        """min of short (nc, m) [m] and its pair as "robot capsule / obstacle"."""
        i, j = np.unravel_index(int(np.argmin(short)), short.shape)
        obs = problem.names[j] if problem.names else f"obstacle {j}"
        return float(short[i, j]), f"{self.robot.capsule_names[i]} / {obs}"

    def plan(self, problem: PlanningProblem, Q_init: ArrayLike | None = None) -> PlanResult:
        """Run CFS on `problem` from the initial reference Q_init (n, dof) (default: the
        straight line, `initial_trajectory`).

        The goal is checked once; then each iteration takes the distances at the reference,
        tests convergence by the objective, screens the distance pairs, linearises them,
        solves the QP and tests convergence by the step (see the module docstring).
        """
        t0 = time.perf_counter()
        cfg = self.config
        Q = self._initial_reference(problem, Q_init)
        ref, refusal = self._check_goal(problem, Q)
        if refusal:
            return self._hold(problem, t0, "infeasible", refusal)
        run = self._start(problem)
        status: PlanStatus = "max_iterations"
        reason = f"no fixed point within {cfg.max_iterations} iterations"
        iterations, clearance = 0, None
        for it in range(1, cfg.max_iterations + 1):
            if it > 1:
                ref = self._iterate(Q, problem)
            if self._objective_converged(ref, run):
                status = "converged"
                reason = f"objective change {run.J_change:.2e} below tolerance"
                clearance = float(ref.short.min())  # of this Q: no re-evaluation
                break
            rows = self._linearise(ref, self._screen(ref, run))
            iterations = it
            x, failure = self._solve(ref, rows, run)
            if x is None:
                res = self._hold(
                    problem,
                    t0,
                    "infeasible",
                    f"CFS iteration {it}: the QP has no solution ({failure})",
                )
                return replace(res, iterations=it, qp_solves=run.qp_solves)
            step = self._step(ref, x, run)
            Q = x.reshape(Q.shape)
            if step < cfg.tolerance:
                status, reason = "converged", f"step {step:.2e} rad below tolerance"
                break
        return self._result(problem, Q, t0, run, iterations, status, reason, clearance)

    # ---------------------------------------------------------------- the steps of `plan`
    def _initial_reference(self, problem: PlanningProblem, Q_init: ArrayLike | None) -> FloatArray:
        """The first reference (n, dof): Q_init, or the straight line."""
        n, dof = problem.horizon, self.robot.dof
        if n != self.config.horizon:
            raise PlanningError(
                f"problem horizon {n} differs from the planner's {self.config.horizon}"
            )
        if Q_init is None:
            return initial_trajectory(self.robot, problem, self.config.dt)
        return np.array(Q_init, dtype=np.float64).reshape(n, dof)

    def _check_goal(self, problem: PlanningProblem, Q: FloatArray) -> tuple[_Iterate, str]:
        """The first iterate at Q and, when the goal is inside the forbidden zone against the
        last predicted obstacles, the reason to refuse it ("" otherwise).

        The goal is one more configuration in the same distance pass as the reference."""
        if not problem.n_obstacles:
            return self._iterate(Q, problem), ""
        env = self._environment(Q)
        geo_all = self.kinematics.pair_geometry(
            np.vstack([Q, problem.q_goal]),
            np.concatenate([problem.obs_a, problem.obs_a[-1:]]),
            np.concatenate([problem.obs_b, problem.obs_b[-1:]]),
            np.concatenate([problem.obs_r, problem.obs_r[-1:]]),
        )
        geo = TrajectoryPairGeometry(*(v[:-1] for v in geo_all))
        first = _Iterate(Q, geo, geo.dist - problem.d_min[None, None, :], env)
        gap, pair = self._nearest(geo_all.dist[-1] - problem.d_min[None, :], problem)
        if gap < -self.config.feasibility_tolerance:
            return first, (
                f"the goal is inside the forbidden zone: {pair} is {-gap:.3f} m closer than d_min"
            )
        return first, ""

    def _start(self, problem: PlanningProblem) -> _Run:
        """The per-problem parts of the QP: the linear cost term and the limit bounds."""
        c_off = cost_offset(problem, self.config)
        h_lim = limit_bounds(self.robot, problem, self.config.dt)
        return _Run(
            problem,
            -2.0 * self._M.T @ c_off,
            CostAndLimits(self._G_lim_sp, h_lim, self._M_sp, c_off),
            np.zeros(0, dtype=np.intp),
        )

    def _iterate(self, Q: FloatArray, problem: PlanningProblem) -> _Iterate:
        """The distances of every (step, robot capsule, obstacle) pair at the reference Q,
        and the table/floor rows there."""
        env = self._environment(Q)
        if not problem.n_obstacles:
            return _Iterate(Q, None, np.zeros((Q.shape[0], self.robot.n_capsules, 0)), env)
        geo = self.kinematics.pair_geometry(Q, problem.obs_a, problem.obs_b, problem.obs_r)
        return _Iterate(Q, geo, geo.dist - problem.d_min[None, None, :], env)

    def _environment(self, Q: FloatArray) -> _EnvironmentRows | None:
        """The table/floor rows at the reference Q (n, dof) (`_EnvironmentRows`)."""
        env = self.config.environment
        if env is None:
            return None
        n, dof = Q.shape
        G, h = trajectory_environment_constraints(self.robot, Q, env)
        nce = h.size // n
        if nce == 0:
            return None
        G4 = G.reshape(n, nce, n, dof)
        k = np.arange(n)
        g = -G4[k, :, k, :].reshape(n * nce, dof)  # the height gradients, block k of row k
        step = np.repeat(k, nce)
        gq = np.vecdot(g, Q[step])
        return _EnvironmentRows(step, g, h + gq, gq)  # h = D - clearance - g q_ref

    def _objective_converged(self, ref: _Iterate, run: _Run) -> bool:
        """Converged by the objective: the reference is feasible and J changed by less than
        `objective_tolerance` (relative) since the last one. Only with obstacles (without,
        the first QP is the optimum and the step test ends the loop)."""
        if ref.geo is None:
            return False
        cfg = self.config
        J = run.limits.objective(ref.Q.reshape(-1))
        run.J_change = abs(run.J_prev - J)
        if (
            run.J_change <= cfg.objective_tolerance * max(abs(J), 1e-12)
            and ref.short.min() >= -cfg.feasibility_tolerance
        ):
            return True
        run.J_prev = J
        return False

    def _screen(self, ref: _Iterate, run: _Run) -> IntArray:
        """The distance pairs that get explicit rows (flat indices): those near activity,
        those within reach of a step twice the last one (|row change| <= bound |dq_k|), and
        those active in the last QP. Every other row is verified after the solve."""
        if ref.geo is None:
            return np.zeros(0, dtype=np.intp)
        reach = (
            np.full(ref.geo.bound.shape, np.inf)
            if np.isinf(run.last_step)
            else (_REACH_FACTOR * run.last_step) * ref.geo.bound
        )  # (n, nc) [m]
        limit = np.maximum(reach, self.config.screen_distance)[:, :, None]
        want = (ref.short < limit).reshape(-1)
        n_lim = run.limits.size
        pairs = run.active[run.active >= n_lim] - n_lim
        want[pairs[pairs < want.size]] = True  # (environment rows are numbered after)
        return np.flatnonzero(want)

    def _linearise(self, ref: _Iterate, pair: IntArray) -> _DistanceRows:
        """The distance gradients of the chosen pairs at the reference."""
        if ref.geo is None:
            return _DistanceRows(pair, np.zeros((0, self.robot.dof)))
        return _DistanceRows(pair, self._pair_gradients(ref.geo, pair))

    def _solve(
        self, ref: _Iterate, rows: _DistanceRows, run: _Run
    ) -> tuple[FloatArray | None, str]:
        """The QP optimum x (n dof,), or None and why there is none.

        A reference inside the forbidden zone asks each violated pair to gain at most
        `max_push` (`distance_constraints`); when that QP has no solution the push shrinks
        by 4, up to `_PUSH_ATTEMPTS` solves (a feasible reference has nothing to shrink)."""
        push = self.config.max_push
        failure = ""
        for _ in range(_PUSH_ATTEMPTS):
            try:
                return self._solve_verified(ref, rows, run, push), ""
            except QPInfeasible as exc:
                run.qp_solves += 1
                failure = str(exc)
                env_ok = ref.env is None or ref.env.room.min() >= 0.0
                if (ref.short.size == 0 or ref.short.min() >= 0.0) and env_ok:
                    break
                push *= 0.25
        return None, failure

    def _solve_verified(
        self, ref: _Iterate, rows: _DistanceRows, run: _Run, push: float
    ) -> FloatArray:
        """The optimum of the QP over every limit row and every distance row.

        Solves over the explicit rows (`proact.planning.qp.solve`, warm-started from the last
        QP's active rows), then checks the left-out distance rows by the gradient bound; any
        that may be violated are linearised, added, and the QP is solved again."""
        problem = run.problem
        n_lim = run.limits.size
        n_pairs = ref.short.size
        n_env = ref.env.step.size if ref.env is not None else 0
        env_ids = n_pairs + np.arange(n_env)  # environment rows after every distance pair
        while True:
            G = self._rows(ref, rows, run, push)
            ids = np.concatenate([rows.pair, env_ids])  # local row n_lim + r is pair ids[r]
            local = np.full(n_pairs + n_env, -1, dtype=np.intp)
            local[ids] = np.arange(ids.size)
            act = run.active.copy()
            act = act[(act < n_lim) | (act - n_lim < n_pairs + n_env)]
            act[act >= n_lim] = n_lim + local[act[act >= n_lim] - n_lim]
            act = act[act >= 0]
            sol = qp.solve(
                self._R_inv, run.f, G, act, lambda act: self._cold_start(ref, rows, run, act)
            )
            run.qp_solves += sol.solves
            run.active = sol.active.copy()
            d_rows = sol.active >= n_lim
            run.active[d_rows] = n_lim + ids[sol.active[d_rows] - n_lim]
            if not problem.n_obstacles:
                return sol.x
            risky = self._unverified(ref, rows, sol.x)
            if risky.size == 0:
                return sol.x
            assert ref.geo is not None
            rows.add(risky, self._pair_gradients(ref.geo, risky))

    def _cold_start(
        self, ref: _Iterate, rows: _DistanceRows, run: _Run, act: IntArray
    ) -> NDArray[np.bool_]:
        """The rows quadprog starts from when the warm start fails (a mask over the local
        rows): limit rows near activity at the reference, pairs near d_min, the guess `act`."""
        slack_lim = -run.limits.residual(ref.Q.reshape(-1))
        near_lim = slack_lim < 0.5 * np.maximum(np.abs(run.limits.h), 1e-12)
        near_d = ref.short.reshape(-1)[rows.pair] < self.config.screen_distance
        near_e = (
            ref.env.room < self.config.screen_distance if ref.env is not None else np.zeros(0, bool)
        )
        start = np.concatenate([near_lim, near_d, near_e])
        start[act] = True
        return start

    def _rows(self, ref: _Iterate, rows: _DistanceRows, run: _Run, push: float) -> qp.QPRows:
        """G x <= h of the limit rows, the explicit distance rows and every table/floor row
        (after the distance rows; they are few: one per step and constrained capsule)."""
        problem = run.problem
        nc, m = self.robot.n_capsules, problem.n_obstacles
        h_dist = (
            _distance_bounds(ref.Q, ref.geo.dist, problem.d_min, push, rows.pair, rows.g)
            if ref.geo is not None
            else np.zeros(0)
        )
        step = rows.pair // (nc * m) if m else np.zeros(0, dtype=np.intp)
        pair, g = rows.pair, rows.g
        if ref.env is not None:
            n_pairs = ref.short.size
            pair = np.concatenate([pair, n_pairs + np.arange(ref.env.step.size)])
            step = np.concatenate([step, ref.env.step])
            g = np.concatenate([g, ref.env.g])
            h_dist = np.concatenate([h_dist, ref.env.bounds(push)])
        return qp.QPRows(self._G_lim, run.limits.h, run.limits, pair, step, g, h_dist, self._GR_lim)

    def _unverified(self, ref: _Iterate, rows: _DistanceRows, x: FloatArray) -> IntArray:
        """The left-out pairs not proven to hold at x: a row holds when its slack
        d - d_min >= bound |dq_k| (d_req = d_min for them, as they are clear by more than
        any push)."""
        assert ref.geo is not None
        n, dof = ref.Q.shape
        dx = (x - ref.Q.reshape(-1)).reshape(n, dof)
        dq = np.sqrt(np.vecdot(dx, dx))  # (n,) [rad]
        risky = ref.short < (ref.geo.bound * dq[:, None])[:, :, None]
        risky = risky.reshape(-1)
        risky[rows.pair] = False
        return np.flatnonzero(risky)

    def _step(self, ref: _Iterate, x: FloatArray, run: _Run) -> float:
        """max |x - q^r| [rad] (the convergence test's measure); records the largest
        per-step 2-norm for the next screening."""
        n, dof = ref.Q.shape
        dx = (x - ref.Q.reshape(-1)).reshape(n, dof)
        run.last_step = float(np.sqrt(np.vecdot(dx, dx).max()))
        return float(np.abs(dx).max())

    def _result(
        self,
        problem: PlanningProblem,
        Q: FloatArray,
        t0: float,
        run: _Run,
        iterations: int,
        status: PlanStatus,
        reason: str,
        clearance: float | None,
    ) -> PlanResult:
        """The outcome for the last iterate Q (n, dof); `clearance` when already known."""
        cfg = self.config
        if clearance is None:
            clearance = self.clearance(Q, problem)
        lim_ok = bool(np.all(run.limits.residual(Q.reshape(-1)) <= 1e-7))
        feasible = lim_ok and clearance >= -cfg.feasibility_tolerance
        if not feasible:
            reason += (
                f"; the result violates the constraints (clearance {clearance:.4f} m, "
                f"limits {'ok' if lim_ok else 'violated'})"
            )
        return PlanResult(
            np.vstack([problem.q0, Q]),
            cfg.dt,
            iterations,
            time.perf_counter() - t0,
            self._objective(Q, problem),
            feasible,
            status,
            clearance,
            reason,
            run.qp_solves,
        )
