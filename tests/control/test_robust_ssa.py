"""Robust SSA's per-end bounds (`split_per_end`) and its "hold" reading of the unseen speed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from proact.control import (
    SSA,
    NoFilter,
    PDTracker,
    RobotState,
    RobustSSA,
    RobustSSAConfig,
    SSAConfig,
)
from proact.control.base import SafetyFilter
from proact.control.ssa import ROW_HOLD, ROW_INDEX, split_per_end
from proact.errors import PerceptionError
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from tests.control.scenes import (
    Q_HOME,
    Trace,
    avoided_distance,
    container_robot,
    estimate,
    simulate,
    worker_keypoints,
)

ROBOT = container_robot()
SPEC = SafetySpec.default()
DOF = ROBOT.dof


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Reference: distance [m] from point p to segment a-b (projection, clamped)."""
    d = b - a
    L2 = float(d @ d)
    t = 0.0 if L2 < 1e-18 else min(max(float((p - a) @ d) / L2, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * d)))


def _per_end(caps: Capsules, ea: np.ndarray, eb: np.ndarray, vel: float = 0.0) -> HumanEstimate:
    n = len(caps)
    v = np.full((n, 3), vel)
    return HumanEstimate(
        caps, v, v.copy(), np.maximum(ea, eb), np.full(n, 0.1), True, 0.0, 0.0,
        bound_a=ea, bound_b=eb,
    )  # fmt: skip


def _toward_still_worker(
    filt: SafetyFilter, x0: float, lift: float, *, dt: float, steps: int, perceived: bool = True
) -> Trace:
    """PD from Q_HOME toward Q_HOME with joint 2 raised by `lift` [rad] (toward the worker),
    a still worker `x0` [m] in front, seen with bound 0.1 m and velocity bound 2 m/s (exactly
    when not `perceived`), under `filt`; the true distance to the avoided parts monitored."""
    kp = worker_keypoints(x0)
    tracker = PDTracker(ROBOT)
    goal = Q_HOME.copy()
    goal[1] += lift
    return simulate(
        filt,
        Q_HOME,
        lambda t: (kp, np.zeros(3)),
        lambda s: tracker.control(s, goal, dt=dt),
        dt=dt,
        steps=steps,
        perceive=(
            (lambda t, k, v: estimate(k, v, pos_bound=0.1, vel_bound=2.0, stamp=t))
            if perceived
            else None
        ),
        true_distance=lambda q, k: avoided_distance(ROBOT, SPEC.avoided_parts, q, k),
    )


# ---------------------------------------------------------------------- the estimate fields
def test_per_end_bounds_are_checked_and_kept_by_parts_and_for_safety() -> None:
    caps = Capsules(np.zeros((2, 3)), np.ones((2, 3)), np.array([0.05, 0.05]), ("head", "torso"))
    with pytest.raises(PerceptionError, match="bound_b exceeds pos_bound"):
        z = np.zeros((2, 3))
        HumanEstimate(
            caps, z, z, np.array([0.1, 0.1]), np.zeros(2), True, bound_b=np.array([0.1, 0.2])
        )
    est = _per_end(caps, np.array([0.02, 0.1]), np.array([0.1, 0.03]))
    sub = est.parts(["torso"])
    assert sub.bound_a is not None and sub.bound_b is not None
    np.testing.assert_array_equal(sub.bound_a, [0.1])
    np.testing.assert_array_equal(sub.bound_b, [0.03])
    safe = HumanEstimate(
        caps, est.vel_a, est.vel_b, est.pos_bound, est.vel_bound, True,
        safe_a=caps.a + 0.01, safe_b=caps.b, bound_a=est.bound_a, bound_b=est.bound_b,
    ).for_safety()  # fmt: skip
    assert safe.bound_a is not None and safe.bound_b is not None
    np.testing.assert_array_equal(safe.bound_a, est.bound_a)
    np.testing.assert_array_equal(safe.bound_b, est.bound_b)


# ---------------------------------------------------------------------- split_per_end
@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_split_pieces_contain_every_true_capsule(seed: int) -> None:
    """Property: true end points within bound_a of a and bound_b of b, any point p: the true
    distance from p to the true capsule is >= the smallest piece distance minus its bound, and
    the pieces are never wider than the single capsule with the larger bound."""
    rng = np.random.default_rng(seed)
    A, B = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
    r = rng.uniform(0.02, 0.08)
    ea, eb = rng.uniform(0.0, 0.5, 2)
    caps = Capsules(A[None], B[None], np.array([r]), ("torso",))
    est = _per_end(caps, np.array([ea]), np.array([eb]))
    cut = split_per_end(est, step=float(rng.choice([0.02, 0.05, 0.2])), max_pieces=4)
    assert cut.bound_a is None and cut.bound_b is None
    assert (cut.pos_bound <= max(ea, eb) + 1e-15).all()
    for _ in range(20):
        da, db = rng.normal(size=3), rng.normal(size=3)
        a_true = A + da / np.linalg.norm(da) * ea * rng.uniform() ** (1 / 3)
        b_true = B + db / np.linalg.norm(db) * eb * rng.uniform() ** (1 / 3)
        p = rng.uniform(-1.0, 1.0, 3)
        true = _seg_dist(p, a_true, b_true) - r
        c = cut.capsules
        lower = min(
            _seg_dist(p, c.a[i], c.b[i]) - c.radius[i] - cut.pos_bound[i] for i in range(len(c))
        )
        assert true >= lower - 1e-12
        assert lower >= _seg_dist(p, A, B) - r - max(ea, eb) - 1e-12


def test_split_pieces_interpolate_ends_velocities_and_names() -> None:
    """k pieces at t = i / k with linearly interpolated end points and velocities, each with
    the larger interpolated bound of its ends; parts with equal ends stay one capsule."""
    a = np.array([[0.0, 0, 0], [1.0, 1, 1]])
    b = np.array([[1.0, 0, 0], [1.0, 1, 2]])
    caps = Capsules(a, b, np.array([0.05, 0.04]), ("r_upper_arm", "head"))
    est = HumanEstimate(
        caps, np.array([[0.0, 0, 0], [0, 0, 0]]), np.array([[1.0, 0, 0], [0, 0, 0]]),
        np.array([0.3, 0.1]), np.array([0.2, 0.1]), True, person=np.array([0, 1]),
        bound_a=np.array([0.1, 0.1]), bound_b=np.array([0.3, 0.1]),
    )  # fmt: skip
    cut = split_per_end(est, step=0.05, max_pieces=4)
    assert cut.capsules.names == ("r_upper_arm",) * 4 + ("head",)
    np.testing.assert_allclose(cut.capsules.a[:4, 0], [0, 0.25, 0.5, 0.75])
    np.testing.assert_allclose(cut.capsules.b[:4, 0], [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(cut.vel_a[:4, 0], [0, 0.25, 0.5, 0.75])
    np.testing.assert_allclose(cut.vel_b[:4, 0], [0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(cut.pos_bound, [0.15, 0.2, 0.25, 0.3, 0.1])
    np.testing.assert_array_equal(cut.vel_bound, [0.2] * 4 + [0.1])
    assert cut.person is not None
    np.testing.assert_array_equal(cut.person, [0, 0, 0, 0, 1])
    plain = HumanEstimate.exact(caps)
    assert split_per_end(plain) is plain


def test_per_end_bounds_never_raise_the_robust_index() -> None:
    """Robust SSA on per-end bounds: every robot capsule's largest index over a part is at most
    the one with the part's larger bound on both ends, and lower where the ends differ. With
    lambda = 0 the index is d^2 - D_lo^2, so this is the covering distance D_lo; the velocity
    term of a piece's index has its own normal and may differ either way."""
    kp = worker_keypoints(0.95)
    base = estimate(kp, np.array([-0.2, 0, 0]), pos_bound=0.3, vel_bound=0.3)
    n = len(base.capsules)
    ea = np.full(n, 0.3)
    eb = np.full(n, 0.05)
    per_end = HumanEstimate(
        base.capsules, base.vel_a, base.vel_b, base.pos_bound, base.vel_bound, True,
        bound_a=ea, bound_b=eb,
    )  # fmt: skip
    state = RobotState(Q_HOME, np.zeros(DOF))
    cfg = RobustSSAConfig(environment=None, activation_margin=1e9, robust_lam=0.0)
    filt = RobustSSA(ROBOT, SPEC, cfg)
    whole = filt.build(state, base, 0.03)
    cut = filt.build(state, per_end, 0.03)
    names = base.capsules.names or ()
    cut_names = np.array([names.index(x) for x in split_per_end(per_end).capsules.names or ()])
    for j_av, j in enumerate(whole.avoid):
        cols = [k for k, jc in enumerate(cut.avoid) if cut_names[jc] == j]
        assert (cut.phi[:, cols].max(axis=1) <= whole.phi[:, j_av] + 1e-12).all()
    assert cut.phi.max() < whole.phi.max()
    off = RobustSSA(ROBOT, SPEC, cfg.model_copy(update={"per_end_bounds": False}))
    np.testing.assert_array_equal(off.build(state, per_end, 0.03).phi, whole.phi)


# ---------------------------------------------------------------------- the "hold" reading
HOLD = RobustSSAConfig(
    environment=None,
    unseen_speed="hold",
    v_h_max=1.0,
    robust_d_min=0.22,
    exact_spin=True,
    hold_margin=0.0,  # the zone itself (the shipped margin: SETTLE)
)


def test_hold_index_drops_the_velocity_bound_and_adds_hold_rows() -> None:
    """With "hold", the index is the robust one without the velocity bound (never above the
    "retreat" index), and every pair whose index with the velocity bound is >= 0 gets a
    "do not close in" row -g.(dq + u dt) <= max(0, v - a_b dt)."""
    rng = np.random.default_rng(5)
    state = RobotState(Q_HOME + rng.uniform(-0.1, 0.1, DOF), rng.uniform(-0.4, 0.4, DOF))
    human = estimate(worker_keypoints(0.95), np.zeros(3), pos_bound=0.1, vel_bound=2.0)
    retreat_cfg = HOLD.model_copy(update={"unseen_speed": "retreat"})
    retreat = RobustSSA(ROBOT, SPEC, retreat_cfg).build(state, human, 0.03)
    hold = RobustSSA(ROBOT, SPEC, HOLD).build(state, human, 0.03)
    assert (hold.phi <= retreat.phi + 1e-12).all() and (hold.phi < retreat.phi).any()
    rows = hold.kind == ROW_HOLD
    assert rows.any()
    # the hold rows are exactly the pairs with the retreat index >= 0
    want = {(i, int(retreat.avoid[j])) for i, j in zip(*np.nonzero(retreat.phi >= 0), strict=True)}
    assert {tuple(map(int, r)) for r in hold.rows[rows]} == want
    assert hold.pairs is not None
    g = hold.pairs.grad[hold.rows[rows, 0], hold.rows[rows, 1]]
    v = -(g @ state.dq)
    dt = 0.03
    np.testing.assert_allclose(hold.G[rows], -dt * g)
    np.testing.assert_allclose(hold.h[rows], -v + np.maximum(0.0, v - HOLD.hold_deceleration * dt))


def test_hold_without_decrease_keeps_only_the_nominal_index_rows() -> None:
    """`hold_decrease=False` with `nominal_layer`: the index rows are plain SSA's on the
    centres, the bound layer adds only hold rows."""
    state = RobotState(Q_HOME, np.zeros(DOF))
    human = estimate(worker_keypoints(0.9), np.zeros(3), pos_bound=0.1, vel_bound=2.0)
    cfg = HOLD.model_copy(update={"nominal_layer": True, "hold_decrease": False})
    prob = RobustSSA(ROBOT, SPEC, cfg).build(state, human, 0.03)
    assert (prob.kind == ROW_HOLD).any()
    idx = prob.kind == ROW_INDEX
    ssa = SSA(ROBOT, SPEC, SSAConfig(environment=None)).build(state, human, 0.03)
    sdx = ssa.kind == ROW_INDEX
    assert sdx.any()
    np.testing.assert_array_equal(prob.rows[idx], ssa.rows[sdx])
    np.testing.assert_allclose(prob.G[idx], ssa.G[sdx])
    np.testing.assert_allclose(prob.h[idx], ssa.h[sdx])


def test_hold_stops_the_arm_short_of_a_still_worker_with_a_large_velocity_bound() -> None:
    """PD pulls the arm toward a still worker (true = estimated centres, bound 0.1 m, velocity
    bound 2 m/s): with "hold" the arm is held off and the true distance stays above the bound
    layer's margin; the worker never moves, so nothing asks for a retreat."""
    cfg = HOLD.model_copy(update={"nominal_layer": True, "hold_decrease": False})
    # the PD leans the arm forward by 0.5 rad on joint 2, toward the worker
    trace = _toward_still_worker(RobustSSA(ROBOT, SPEC, cfg), 0.95, 0.5, dt=0.01, steps=300)
    free = _toward_still_worker(
        NoFilter(ROBOT, SPEC), 0.95, 0.5, dt=0.01, steps=300, perceived=False
    )
    assert trace.true_min_distance.min() >= 0.22
    assert any(i.n_active for i in trace.infos)
    assert free.true_min_distance.min() < trace.true_min_distance.min()


# ---------------------------------------------------------------------- the two views
def _two_centres(age: float = 0.0, shift: float = 0.08) -> HumanEstimate:
    """A worker 0.95 m in front of the arm whose safety balls sit `shift` [m] closer to the
    robot than the planning centres (as for an occluded part placed on its neighbour), with
    per-end bounds (the b ends worse) and data `age` [s] old."""
    base = estimate(worker_keypoints(0.95), np.zeros(3), pos_bound=0.15, vel_bound=2.0)
    n = len(base.capsules)
    toward = np.array([-shift, 0.0, 0.0])
    return HumanEstimate(
        base.capsules, base.vel_a, base.vel_b, base.pos_bound, base.vel_bound, True, 0.0, age,
        safe_a=base.capsules.a + toward, safe_b=base.capsules.b + toward,
        bound_a=np.full(n, 0.05), bound_b=np.full(n, 0.15),
    )  # fmt: skip


TWO_VIEWS = HOLD.model_copy(
    update={"nominal_layer": True, "hold_decrease": False, "nominal_centres": True}
)


def test_nominal_centres_needs_the_nominal_layer() -> None:
    with pytest.raises(ValueError, match="nominal_centres needs nominal_layer"):
        RobustSSAConfig(nominal_centres=True)


@pytest.mark.parametrize("age", [0.0, 1.0])
def test_nominal_centres_gives_plain_ssas_rows_on_its_view_and_hold_rows_on_the_balls(
    age: float,
) -> None:
    """With `nominal_centres` the problem is two independent ones stacked: plain SSA's rows
    (index and approach rows), exactly as plain SSA builds them on what it acts on (the
    planning centres; the inflated safety balls once the data are stale), and the hold rows
    of the bound layer alone on the safety balls cut per end, each naming its part."""
    state = RobotState(Q_HOME + 0.05, np.full(DOF, 0.1))
    human = _two_centres(age)
    robust = RobustSSA(ROBOT, SPEC, TWO_VIEWS)
    assert robust.safety_view(human) is human
    prob = robust.build(state, robust.safety_view(human), 0.03)
    plain = SSA(ROBOT, SPEC, SSAConfig(environment=None))
    ssa = plain.build(state, plain.safety_view(human), 0.03)
    mine = prob.kind != ROW_HOLD
    assert (ssa.kind == ROW_INDEX).any() and (prob.kind == ROW_HOLD).any()
    np.testing.assert_array_equal(prob.rows[mine], ssa.rows)
    np.testing.assert_array_equal(prob.kind[mine], ssa.kind)
    np.testing.assert_array_equal(prob.G[mine], ssa.G)
    np.testing.assert_array_equal(prob.h[mine], ssa.h)
    # the bound layer alone (no nominal layer) on the safety balls: the same hold rows
    alone_cfg = HOLD.model_copy(update={"hold_decrease": False})
    balls = human.for_safety()
    alone = RobustSSA(ROBOT, SPEC, alone_cfg).build(state, balls, 0.03)
    hold = alone.kind == ROW_HOLD
    pieces = split_per_end(balls, alone_cfg.per_end_step, alone_cfg.per_end_pieces)
    assert len(pieces.capsules) > len(balls.capsules)  # the per-end cut is in play
    names = list(human.capsules.names or ())
    assert pieces.capsules.names is not None
    part = [names.index(pieces.capsules.names[j]) for j in alone.rows[hold, 1]]
    np.testing.assert_array_equal(prob.rows[~mine, 0], alone.rows[hold, 0])
    np.testing.assert_array_equal(prob.rows[~mine, 1], part)
    np.testing.assert_array_equal(prob.G[~mine], alone.G[hold])
    np.testing.assert_array_equal(prob.h[~mine], alone.h[hold])
    # phi per (robot capsule, part): plain SSA's, or a piece's if larger
    assert prob.phi.shape == ssa.phi.shape
    assert (prob.phi >= ssa.phi).all()


def test_nominal_centres_changes_nothing_where_the_two_views_coincide() -> None:
    """Safety balls on the planning centres, no per-end bounds, fresh data: the two views are
    the same estimate, and the closed loop (PD toward the worker) is the one without the
    option, up to the order the QP sees the rows in."""
    kp = worker_keypoints(0.95)
    tracker = PDTracker(ROBOT)
    goal = Q_HOME.copy()
    goal[1] += 0.5
    runs = []
    for on in (False, True):
        cfg = TWO_VIEWS.model_copy(update={"nominal_centres": on})
        runs.append(
            simulate(
                RobustSSA(ROBOT, SPEC, cfg),
                Q_HOME,
                lambda t: (kp, np.zeros(3)),
                lambda s: tracker.control(s, goal, dt=0.01),
                dt=0.01,
                steps=200,
                perceive=lambda t, k, v: estimate(k, v, pos_bound=0.1, vel_bound=2.0, stamp=t),
            )
        )
    assert any(i.n_active for i in runs[1].infos)
    np.testing.assert_allclose(runs[1].q, runs[0].q, atol=1e-9)


@settings(max_examples=40, deadline=None)
# a case with zero-gradient rows (h ~ -1e-19) that the normalised check once failed
@example(x0=0.75, shift=0.25, age=0.0, seed=9, settle=False, dq=0.5, u_scale=5.0)
@given(
    x0=st.floats(0.7, 1.2),
    shift=st.floats(0.0, 0.25),
    age=st.sampled_from([0.0, 0.1, 0.5, 2.0]),
    seed=st.integers(0, 2**31 - 1),
    settle=st.booleans(),
    dq=st.sampled_from([0.5, 0.01, 0.0]),
    u_scale=st.sampled_from([5.0, 0.5]),
)
def test_nominal_centres_is_never_less_careful_than_plain_ssa(
    x0: float, shift: float, age: float, seed: int, settle: bool, dq: float, u_scale: float
) -> None:
    """Whatever the nominal: when the filter solves its problem (status idle or active), the
    command meets every row plain SSA would have imposed on its own view and every hold row
    of the bound layer on the safety balls (rows normalised to unit gradient, 1e-7); also
    with the shipped "rest, not creep" and "hold, not fight" options (`settle`), for nearly
    still arms (`dq` [rad/s]) and small nominals, where rest replaces the projection."""
    rng = np.random.default_rng(seed)
    state = RobotState(Q_HOME + rng.uniform(-0.2, 0.2, DOF), rng.uniform(-dq, dq, DOF))
    base = estimate(worker_keypoints(x0), rng.uniform(-0.5, 0.5, 3), pos_bound=0.12,
                    vel_bound=1.5)  # fmt: skip
    n = len(base.capsules)
    off = np.array([-shift, 0.0, 0.0])
    human = HumanEstimate(
        base.capsules, base.vel_a, base.vel_b, base.pos_bound, base.vel_bound, True, 0.0, age,
        safe_a=base.capsules.a + off, safe_b=base.capsules.b + off,
        bound_a=np.full(n, 0.12), bound_b=np.full(n, 0.03),
    )  # fmt: skip
    robust = RobustSSA(ROBOT, SPEC, SETTLE if settle else TWO_VIEWS)
    u_nom = rng.uniform(-u_scale, u_scale, DOF)
    u, info = robust.filter(state, human, u_nom, 0.03)
    if info.status not in ("idle", "active"):
        return
    plain = SSA(ROBOT, SPEC, SSAConfig(environment=None))
    ssa = plain.build(state, plain.safety_view(human), 0.03)
    alone = RobustSSA(ROBOT, SPEC, HOLD.model_copy(update={"hold_decrease": False}))
    bounds = alone.build(state, human.for_safety(), 0.03)
    hold = bounds.kind == ROW_HOLD
    G = np.concatenate([ssa.G, bounds.G[hold]])
    h = np.concatenate([ssa.h, bounds.h[hold]])
    # A row without gradient (|G_i| <= 1e-9: the arm cannot act on it) is met when its
    # absolute violation is within the solver's 1e-9 (it drops such rows, h_i ~ -1e-19 here);
    # normalising it would turn 1e-19 into a "violation" of 1e-7.
    norm = np.linalg.norm(G, axis=1)
    live = norm > 1e-9
    assert ((G[live] @ u - h[live]) / norm[live] <= 1e-7).all()
    assert (G[~live] @ u - h[~live] <= 1e-9).all()


# ---------------------------------------------------------------------- rest, not creep
# the shipped "rest, not creep" / "hold, not fight" settings (RobustSSAConfig's defaults)
SETTLE = TWO_VIEWS.model_copy(
    update={"hold_rest_speed": 0.02, "hold_no_fight": True, "hold_margin": 0.02}
)
_TOWARD = Q_HOME + np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])  # leans toward the worker


def _settle_scene(x0: float, dq: float = 0.0) -> tuple[RobotState, HumanEstimate, np.ndarray]:
    """The arm at Q_HOME moving at `dq` [rad/s] on every joint, a still worker `x0` [m] in
    front (bound 0.1 m, velocity bound 2 m/s), and the PD command toward `_TOWARD`."""
    state = RobotState(Q_HOME.copy(), np.full(DOF, dq))
    human = estimate(worker_keypoints(x0), np.zeros(3), pos_bound=0.1, vel_bound=2.0)
    return state, human, PDTracker(ROBOT).control(state, _TOWARD, dt=0.03)


def test_rest_replaces_a_creep_along_the_hold_rows_by_an_exact_zero() -> None:
    """Arm at rest, only hold rows bind (plain SSA's rows are met, x0 = 1.05 m): with
    `hold_rest_speed` the command is exactly 0 (solver "rest"), it meets every row, and
    without the option it is the projection, which moves the arm."""
    state, human, u_nom = _settle_scene(1.05)
    u, info = RobustSSA(ROBOT, SPEC, SETTLE).filter(state, human, u_nom, 0.03)
    assert info.solver == "rest" and info.status == "active" and info.modified
    assert (u == 0.0).all()
    prob = RobustSSA(ROBOT, SPEC, SETTLE).build(state, human, 0.03)
    assert (prob.kind == ROW_HOLD).any() and info.fight is False  # the hold rows bind
    assert (prob.G @ u <= prob.h + 1e-12).all()
    off = SETTLE.model_copy(update={"hold_rest_speed": None})
    u_p, info_p = RobustSSA(ROBOT, SPEC, off).filter(state, human, u_nom, 0.03)
    assert info_p.solver != "rest" and np.abs(u_p).max() > 0.1


def test_rest_is_not_used_for_a_moving_arm_or_a_real_sideways_motion() -> None:
    """A moving arm (0.1 rad/s per joint), or, without `hold_rest_slide`, a projection that
    would move the arm faster than `hold_rest_speed` (x0 = 1.15 m: a large sideways part
    left), keeps the projection."""
    no_slide = SETTLE.model_copy(update={"hold_rest_slide": False})
    for x0, dq, cfg in ((1.05, 0.1, SETTLE), (1.05, 0.1, no_slide), (1.15, 0.0, no_slide)):
        state, human, u_nom = _settle_scene(x0, dq)
        u, info = RobustSSA(ROBOT, SPEC, cfg).filter(state, human, u_nom, 0.03)
        off = cfg.model_copy(update={"hold_rest_speed": None})
        u_p, _ = RobustSSA(ROBOT, SPEC, off).filter(state, human, u_nom, 0.03)
        assert info.solver != "rest" and info.modified
        np.testing.assert_array_equal(u, u_p)


def test_rest_replaces_a_slide_along_the_hold_rows_of_a_still_arm() -> None:
    """Rest, not slide: a still arm whose nominal the hold rows cut and whose projection
    would slide it sideways faster than `hold_rest_speed` (x0 = 1.15 m) rests (an exact 0,
    solver "rest") with `hold_rest_slide` (the default), and the rest meets every row of the
    problem; without the option it slides (the projection moves a joint faster than
    `hold_rest_speed` within one tick)."""
    assert RobustSSAConfig().hold_rest_slide
    state, human, u_nom = _settle_scene(1.15)
    u, info = RobustSSA(ROBOT, SPEC, SETTLE).filter(state, human, u_nom, 0.03)
    assert info.solver == "rest" and info.status == "active" and (u == 0.0).all()
    prob = RobustSSA(ROBOT, SPEC, SETTLE).build(state, human, 0.03)
    assert (prob.kind == ROW_HOLD).any()
    assert (prob.G @ u <= prob.h + 1e-12).all()
    no_slide = SETTLE.model_copy(update={"hold_rest_slide": False})
    u_s, info_s = RobustSSA(ROBOT, SPEC, no_slide).filter(state, human, u_nom, 0.03)
    assert info_s.solver != "rest"
    assert float(np.abs(u_s * 0.03).max()) > 0.02  # [rad/s] after one tick


def test_rest_keeps_a_settling_arm_still_in_closed_loop() -> None:
    """PD toward a goal 0.02 rad inside the hold zone of a still worker, from rest: with
    the option the arm never moves (it is the container the worker inserts into: it must
    count as still), without it the projection lets it creep; either way no plain-SSA row
    is broken and the true distance never falls below the bound layer's margin."""
    speeds = []
    for rest in (0.02, None):
        cfg = SETTLE.model_copy(update={"hold_rest_speed": rest})
        trace = _toward_still_worker(RobustSSA(ROBOT, SPEC, cfg), 1.05, 0.02, dt=0.03, steps=60)
        assert trace.true_min_distance.min() >= 0.22
        speeds.append(float(np.abs(np.diff(trace.q, axis=0)).max()) / 0.03)
    assert speeds[0] == 0.0
    assert speeds[1] > 0.0


def test_hold_rows_alone_are_not_a_fight_over_the_goal() -> None:
    """`hold_no_fight`: a change made by the hold rows alone (x0 = 1.15 m) is modified but
    not a fight; one that plain SSA's rows also make (x0 = 0.95 m) is both. Without the
    option and for plain SSA every change is a fight (`FilterInfo.fights` is `modified`)."""
    state, human, u_nom = _settle_scene(1.15)
    _, info = RobustSSA(ROBOT, SPEC, SETTLE).filter(state, human, u_nom, 0.03)
    assert info.modified and info.fight is False and not info.fights
    off = SETTLE.model_copy(update={"hold_no_fight": False})
    _, info = RobustSSA(ROBOT, SPEC, off).filter(state, human, u_nom, 0.03)
    assert info.modified and info.fight is None and info.fights
    state, human, u_nom = _settle_scene(0.95)
    _, info = RobustSSA(ROBOT, SPEC, SETTLE).filter(state, human, u_nom, 0.03)
    plain = SSA(ROBOT, SPEC, SSAConfig(environment=None))
    _, p_info = plain.filter(state, plain.safety_view(human), u_nom, 0.03)
    assert p_info.modified and info.fight is True
    assert p_info.fight is None and p_info.fights


@settings(max_examples=40, deadline=None)
@given(
    x0=st.floats(0.8, 1.3),
    dq=st.sampled_from([0.0, 0.003, 0.01, 0.3]),
    scale=st.floats(0.0, 3.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_fight_is_exactly_a_change_plain_ssas_rows_or_the_box_would_make(
    x0: float, dq: float, scale: float, seed: int
) -> None:
    """Reference: the nominal breaks a row of plain SSA's own problem on its view (normalised,
    the solver's tolerance) or leaves the box iff robust SSA (views coincide here: fresh data,
    no per-end bounds) reports a fight, whenever it modified the command."""
    rng = np.random.default_rng(seed)
    state = RobotState(Q_HOME + rng.uniform(-0.1, 0.1, DOF), rng.uniform(-dq, dq, DOF))
    human = estimate(worker_keypoints(x0), np.zeros(3), pos_bound=0.1, vel_bound=2.0)
    u_nom = scale * rng.uniform(-1.0, 1.0, DOF)
    _, info = RobustSSA(ROBOT, SPEC, SETTLE).filter(state, human, u_nom, 0.03)
    if not info.modified:
        assert info.fight is False
        return
    plain = SSA(ROBOT, SPEC, SSAConfig(environment=None))
    ssa = plain.build(state, plain.safety_view(human), 0.03)
    norm = np.linalg.norm(ssa.G, axis=1)
    live = (norm > 1e-9) & ~ssa.hazard
    broken = bool(((ssa.G[live] @ u_nom - ssa.h[live]) / norm[live] > 1e-9).any())
    boxed = bool((u_nom < ssa.lo).any() or (u_nom > ssa.hi).any())
    assert info.fight is (broken or boxed)


@settings(max_examples=30, deadline=None)
@given(
    x0=st.floats(0.8, 1.5),
    margin=st.floats(0.005, 0.1),
    seed=st.integers(0, 2**31 - 1),
)
def test_hold_margin_only_adds_hold_rows_at_the_grown_distance(
    x0: float, margin: float, seed: int
) -> None:
    """`hold_margin` m: the hold rows are a superset of those without it, the other rows are
    the same, and a pair has a hold row iff its lower distance D_lo is within the zone's
    radius Z + m (reference: Z = sqrt(d_r^2 - lambda Ddot_lo) from the retreat index, whose
    hold rows are the pairs with D_lo <= Z)."""
    rng = np.random.default_rng(seed)
    state = RobotState(Q_HOME + rng.uniform(-0.2, 0.2, DOF), rng.uniform(-0.3, 0.3, DOF))
    human = estimate(worker_keypoints(x0), rng.uniform(-0.3, 0.3, 3), pos_bound=0.1,
                     vel_bound=2.0)  # fmt: skip
    base = RobustSSA(ROBOT, SPEC, HOLD).build(state, human, 0.03)
    grown_cfg = HOLD.model_copy(update={"hold_margin": margin})
    grown = RobustSSA(ROBOT, SPEC, grown_cfg).build(state, human, 0.03)
    rows = lambda p: {tuple(map(int, r)) for r in p.rows[p.kind == ROW_HOLD]}  # noqa: E731
    assert rows(base) <= rows(grown)
    np.testing.assert_array_equal(grown.G[grown.kind != ROW_HOLD], base.G[base.kind != ROW_HOLD])
    np.testing.assert_array_equal(grown.h[grown.kind != ROW_HOLD], base.h[base.kind != ROW_HOLD])
    retreat = RobustSSA(ROBOT, SPEC, HOLD.model_copy(update={"unseen_speed": "retreat"}))
    ref = retreat.build(state, human, 0.03)
    # the retreat index phi = d^2 - D_lo^2 - lambda Ddot_lo: Z^2 = phi + D_lo^2, D_lo from the
    # pair distances less the bound (the estimate has one bound per part, no per-end cut)
    assert ref.pairs is not None
    D_lo = np.maximum(ref.pairs.D[:, ref.avoid] - human.pos_bound[ref.avoid][None, :], 0.0)
    Z = np.sqrt(np.maximum(ref.phi + D_lo**2, 0.0))
    gap = D_lo - (Z + margin)
    # (round-off: pairs within 1e-9 m of the grown edge may go either way)
    want = {(i, int(ref.avoid[j])) for i, j in zip(*np.nonzero(gap <= 1e-9), strict=True)}
    sure = {(i, int(ref.avoid[j])) for i, j in zip(*np.nonzero(gap <= -1e-9), strict=True)}
    assert sure <= rows(grown) <= want


def test_hold_margin_lets_an_arm_stopped_at_the_zone_edge_rest() -> None:
    """PD toward a goal inside the hold zone of a still worker, from rest outside it: without
    a margin the arm is stopped at the zone's edge and let go again (it keeps moving in and
    out of 0.02 rad/s, the container's settle speed) unless it rests instead of sliding
    (`hold_rest_slide`, the default); with `hold_margin` 0.02 m and rest it ends at rest, for
    the rest of the run, with or without the slide rule."""
    moving = []
    for m, slide in ((0.0, False), (0.02, False), (0.0, True), (0.02, True)):
        cfg = SETTLE.model_copy(update={"hold_margin": m, "hold_rest_slide": slide})
        trace = _toward_still_worker(RobustSSA(ROBOT, SPEC, cfg), 1.2, 0.6, dt=0.03, steps=150)
        assert trace.true_min_distance.min() >= 0.22
        speed = np.abs(np.diff(trace.q, axis=0)).max(axis=1) / 0.03
        moving.append(speed[-60:] > 0.02)  # the last 1.8 s
    assert moving[0].any()
    assert not any(m.any() for m in moving[1:])


def test_settle_keys_are_defaults_kept_out_of_the_dump_and_read_back_when_set() -> None:
    """The "rest, not creep" / "hold, not fight" keys: on by default (no effect without hold
    rows), absent from a default dump (episode metas stay as before), written and read back
    when changed."""
    cfg = RobustSSAConfig()
    assert cfg.hold_no_fight and cfg.hold_rest_speed == 0.02 and cfg.hold_margin == 0.02
    assert cfg.hold_rest_slide
    keys = ("hold_no_fight", "hold_rest_speed", "hold_margin", "hold_rest_slide")
    assert not set(keys) & set(cfg.model_dump())
    changed = RobustSSAConfig(
        hold_no_fight=False, hold_rest_speed=None, hold_margin=0.01, hold_rest_slide=False
    )
    dump = changed.model_dump()
    assert {k: dump[k] for k in keys} == {
        "hold_no_fight": False, "hold_rest_speed": None, "hold_margin": 0.01,
        "hold_rest_slide": False,
    }  # fmt: skip
    assert RobustSSAConfig.model_validate(dump) == changed
    assert RobustSSAConfig.model_validate(cfg.model_dump()) == cfg
