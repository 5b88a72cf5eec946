"""SSA and robust SSA: the QP pieces, exact solutions, safe fallbacks and closed-loop safety."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import quadprog
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import minimize

from proact.config import config_from_mapping
from proact.control import (
    SSA,
    PDTracker,
    RobotState,
    RobustSSA,
    RobustSSAConfig,
    SafetyFilter,
    SSAConfig,
    braking_control,
    solve_projection,
)
from proact.control.safety_index import evaluate_pairs
from proact.control.ssa import hazard_rows
from proact.errors import ConfigError
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import PartRule, SafetySpec
from tests.control.scenes import (
    Q_HOME,
    avoided_distance,
    container_robot,
    estimate,
    simulate,
    worker_keypoints,
)

ROBOT = container_robot()
SPEC = SafetySpec.default()
DOF = ROBOT.dof
BIG = np.full(DOF, 50.0)
# Q_HOME holds the container partly below the table top: tests of the human rows alone use
# the filters without their table model (the table rows: tests/control/test_environment_rows.py).
HUMAN_ONLY = SSAConfig(environment=None)
ROBUST_HUMAN_ONLY = RobustSSAConfig(environment=None)


# ---------------------------------------------------------------------- solve_projection
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_closed_form_single_constraint_equals_quadprog(seed: int) -> None:
    """One violated row, box inactive: the closed-form projection equals quadprog's QP."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(1, DOF))
    u_nom = rng.normal(size=DOF)
    h = a @ u_nom - rng.uniform(0.1, 2.0, 1)  # violated at u_nom
    w = rng.uniform(0.5, 2.0, DOF)
    res = solve_projection(u_nom, a, h, -BIG, BIG, weights=w)
    assert res.solver == "closed_form" and res.status == "active"
    C = np.concatenate([-a, np.eye(DOF), -np.eye(DOF)]).T
    b = np.concatenate([-h, -BIG, -BIG])
    ref = quadprog.solve_qp(np.diag(w), w * u_nom, C, b, 0)[0]
    np.testing.assert_allclose(res.u, ref, atol=1e-9)
    assert a[0] @ res.u <= h[0] + 1e-9


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_several_rows_and_box_match_slsqp(seed: int) -> None:
    """Several rows with a binding box: the answer equals SciPy SLSQP on the same QP."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 6))
    G = rng.normal(size=(k, DOF))
    u_nom = rng.normal(scale=3.0, size=DOF)
    h = G @ u_nom - rng.uniform(0.0, 3.0, k)
    lo, hi = np.full(DOF, -2.0), np.full(DOF, 2.0)
    res = solve_projection(u_nom, G, h, lo, hi)
    assume(res.status == "active")
    ref = minimize(
        lambda x: float((x - u_nom) @ (x - u_nom)),
        np.zeros(DOF),
        jac=lambda x: 2 * (x - u_nom),
        bounds=list(zip(lo, hi, strict=True)),
        constraints=[{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}],
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 500},
    )
    assert ref.success
    f = float((res.u - u_nom) @ (res.u - u_nom))
    assert f <= ref.fun + 1e-6 * (1 + ref.fun)
    assert (G @ res.u <= h + 1e-7).all() and (res.u >= lo).all() and (res.u <= hi).all()


def test_nominal_that_meets_all_rows_passes() -> None:
    """Rows already met: the (box-clipped) nominal is returned, status idle."""
    u_nom = np.ones(DOF)
    res = solve_projection(u_nom, np.eye(DOF)[:2], np.array([5.0, 5.0]), -BIG, BIG)
    assert res.status == "idle" and np.array_equal(res.u, u_nom)


def test_contradictory_rows_take_the_least_violating_control() -> None:
    """a.u <= -1 and -a.u <= -1 cannot both hold: least violation splits the difference
    (u along a at 0), status infeasible; with fallback="brake" the braking control."""
    a = np.zeros(DOF)
    a[0] = 1.0
    G = np.stack([a, -a])
    h = np.array([-1.0, -1.0])
    u_nom = np.full(DOF, 0.5)
    res = solve_projection(u_nom, G, h, -BIG, BIG)
    assert res.status == "infeasible" and res.solver == "least_violation"
    assert abs(res.u[0]) < 1e-4 and np.allclose(res.u[1:], 0.5, atol=1e-4)
    assert res.violation == pytest.approx(1.0, abs=1e-3)
    brake = -np.full(DOF, 0.25)
    res_b = solve_projection(u_nom, G, h, -BIG, BIG, fallback="brake", brake=brake)
    assert res_b.status == "infeasible" and np.array_equal(res_b.u, brake)


def test_violated_row_without_gradient_is_degenerate() -> None:
    """A violated row with zero gradient: status degenerate; alone, the robot brakes."""
    brake = np.full(DOF, -0.3)
    res = solve_projection(
        np.ones(DOF), np.zeros((1, DOF)), np.array([-1.0]), -BIG, BIG, brake=brake
    )
    assert res.status == "degenerate" and np.array_equal(res.u, brake)
    # With another (satisfiable) row, that one is still enforced.
    G = np.stack([np.zeros(DOF), np.eye(DOF)[0]])
    res2 = solve_projection(np.ones(DOF), G, np.array([-1.0, 0.0]), -BIG, BIG, brake=brake)
    assert res2.status == "degenerate" and res2.u[0] <= 1e-12


def test_row_the_arm_cannot_affect_is_a_hazard_not_a_constraint() -> None:
    """A violated row with a gradient of 1e-6 (a shoulder-link row) normalised to unit norm
    demands ~2e5 rad/s^2 and swamps the least-violation fallback: the other row, which the box
    allows to meet, is left violated by 5. Reported as a hazard instead, it is dropped
    (status degenerate) and the other row is met exactly."""
    G = np.zeros((2, DOF))
    G[0, :2] = 1e-6
    G[1, :2] = (1.0, -1.0)
    h = np.array([-0.3, -5.0])
    box = np.full(DOF, 10.0)
    today = solve_projection(np.zeros(DOF), G, h, -box, box)
    assert today.status == "infeasible" and G[1] @ today.u - h[1] > 4.9
    hazard = hazard_rows(G, h, np.abs(G) @ box, box, min_authority=0.1)
    assert hazard.tolist() == [True, False]
    res = solve_projection(np.zeros(DOF), G, h, -box, box, hazard=hazard)
    assert res.status == "degenerate" and G[1] @ res.u <= h[1] + 1e-9
    np.testing.assert_allclose(res.u[:2], [-2.5, 2.5], atol=1e-9)


def test_hazard_rows_need_both_no_reach_and_low_authority() -> None:
    """A low-authority row that the arm can still meet, and a high-authority row it cannot
    (the arm does its best on that one in the fallback), are constraints, not hazards."""
    a_max = np.full(DOF, 5.0)
    G = np.zeros((3, DOF))
    G[0, 0] = 1e-3  # reach 5e-3
    G[1, 0] = 1e-3
    G[2, 0] = 1.0  # reach 5
    h = np.array([-1e-3, -1.0, -6.0])
    authority = np.array([0.005, 0.005, 5.0])  # [m/s^2]
    assert hazard_rows(G, h, authority, a_max, 0.1).tolist() == [False, True, False]
    assert not hazard_rows(G, h, authority, a_max, 0.0).any()  # min_authority 0: none


def _head_over_the_shoulder() -> tuple[RobotState, HumanEstimate]:
    """A head just above and behind the shoulder, sinking: its shoulder-link row has a
    gradient of ~8e-4 m/rad (joint 1 turns that link about the vertical) and cannot be met."""
    c = np.array([[-0.075, 0.286, 0.665]])
    head = Capsules(c, c + np.array([[0.0, 0.0, 0.1]]), [0.1], ("head",))
    v = np.array([[-0.15, 0.35, -0.41]])
    human = HumanEstimate(head, v, v.copy(), np.zeros(1), np.zeros(1), True, 0.0, 0.0)
    dq = np.array([0.009, 0.071, -0.122, -0.044, 0.198, 0.137, -0.206])
    return RobotState(Q_HOME, dq), human


def test_shoulder_row_is_reported_and_the_other_rows_are_met() -> None:
    """With the hazard test off (min_authority 0, the former fallback) the shoulder row drags
    the solution to the box corners and the half-arm rows stay violated; with it, the shoulder
    row is named as a hazard, counted, and every other row holds."""
    state, human = _head_over_the_shoulder()
    old = SSA(ROBOT, SPEC, SSAConfig(min_authority=0.0, environment=None))
    u_old, info_old = old.filter(state, human, np.zeros(DOF), 0.01)
    filt = SSA(ROBOT, SPEC, HUMAN_ONLY)
    prob = filt.build(state, human, 0.01)
    assert prob.hazard.sum() == 1 and prob.authority[prob.hazard][0] < 0.01
    others = ~prob.hazard
    assert info_old.status == "infeasible"
    assert (prob.G[others] @ u_old - prob.h[others]).max() > 0.05
    u, info = filt.filter(state, human, np.zeros(DOF), 0.01)
    assert info.status == "degenerate" and info.n_hazard == 1
    assert info.hazards == (("shoulder_link", "head"),)
    assert (prob.G[others] @ u - prob.h[others] <= 1e-7).all()
    assert filt.stats.hazard == 1 and filt.stats.degenerate == 1
    assert filt.stats.hazard_pairs == {("shoulder_link", "head"): 1}
    filt.filter(state, human, np.zeros(DOF), 0.01)
    assert filt.stats.hazard == 2 and filt.stats.hazard_rows == 2


# ---------------------------------------------------------------------- building the problem
def _near_scene(v: float = -0.5, x0: float = 1.02) -> tuple[RobotState, HumanEstimate]:
    state = RobotState(Q_HOME, np.zeros(DOF))
    return state, estimate(worker_keypoints(x0), np.array([v, 0.0, 0.0]))


def test_rows_are_the_safety_index_condition() -> None:
    """For every row, G u <= h holds exactly when phi_dot(u) <= bound(phi) for that pair."""
    filt = SSA(ROBOT, SPEC)
    state, human = _near_scene()
    dt = 0.01
    prob = filt.build(state, human, dt)
    index_rows = prob.kind == 0  # (approach-speed rows for the allowed hand have kind 1)
    assert index_rows.sum() > 0
    idx = filt.index
    caps, va, vb = human.capsules, human.vel_a, human.vel_b
    pairs = evaluate_pairs(ROBOT, state.q, state.dq, caps, va, vb)
    drift = idx.compute_drift(state.q, state.dq, caps, va, vb, pairs)
    d_min = np.full(len(caps), 0.35)
    phi = idx.compute_barrier(pairs.D, pairs.Ddot, d_min)
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = rng.uniform(-5, 5, DOF)
        phid = idx.phi_dot(pairs, drift, u)
        rows = zip(prob.rows[index_rows], prob.G[index_rows], prob.h[index_rows], strict=True)
        for (i, j), g, h in rows:
            cfg = filt.config
            bound = -cfg.eta - phi[i, j] / cfg.recovery_time if phi[i, j] >= 0 else -phi[i, j] / dt
            assert g @ u - h == pytest.approx(phid[i, j] - bound, abs=1e-9)
    G, h = filt.compute_qp_inequalities(state, human, dt)
    np.testing.assert_array_equal(G, prob.G)
    np.testing.assert_array_equal(h, prob.h)
    # Only avoided parts appear, and only pairs near or above phi = 0.
    names = caps.names or ()
    r = prob.rows[index_rows]
    assert {names[j] for j in r[:, 1]} <= set(SPEC.avoided_parts)
    assert {names[j] for j in prob.rows[prob.kind == 1, 1]} <= set(SPEC.allowed_parts)
    assert (phi[r[:, 0], r[:, 1]] >= -filt.config.activation_margin).all()


def test_far_human_gives_no_rows_and_passes_nominal() -> None:
    """Nothing near: no rows, the nominal passes, status idle."""
    filt = SSA(ROBOT, SPEC, HUMAN_ONLY)
    state, human = _near_scene(v=0.0, x0=2.5)
    u_nom = np.full(DOF, 0.1)
    u, info = filt.filter(state, human, u_nom, 0.01)
    assert info.status == "idle" and info.n_active == 0 and np.array_equal(u, u_nom)
    assert info.min_distance > 1.0 and info.phi_max < 0


def test_active_filter_decreases_the_index() -> None:
    """An approaching worker: the filtered u makes phi_dot <= -eta for every pair at phi >= 0."""
    filt = SSA(ROBOT, SPEC)
    state, human = _near_scene(v=-0.2, x0=1.05)
    u_nom = np.zeros(DOF)
    u, info = filt.filter(state, human, u_nom, 0.01)
    assert info.status == "active" and info.modified and info.phi_max >= 0
    caps, va, vb = human.capsules, human.vel_a, human.vel_b
    pairs = evaluate_pairs(ROBOT, state.q, state.dq, caps, va, vb)
    drift = filt.index.compute_drift(state.q, state.dq, caps, va, vb, pairs)
    phi = filt.index.compute_barrier(pairs.D, pairs.Ddot, np.full(len(caps), 0.35))
    phid = filt.index.phi_dot(pairs, drift, u)
    avoided = [j for j, n in enumerate(caps.names or ()) if n in SPEC.avoided_parts]
    sel = phi[:, avoided] >= 0
    bound = -filt.config.eta - phi[:, avoided][sel] / filt.config.recovery_time
    assert sel.any() and (phid[:, avoided][sel] <= bound + 1e-7).all()
    assert (np.abs(u) <= ROBOT.a_max + 1e-12).all()


def test_infeasible_tick_is_flagged_counted_and_not_nominal() -> None:
    """A worker already deep inside d_min and rushing in: infeasible, counted, u != nominal."""
    filt = SSA(ROBOT, SPEC)
    state, human = _near_scene(v=-1.5, x0=0.9)
    u_nom = np.full(DOF, 1.0)
    u, info = filt.filter(state, human, u_nom, 0.01)
    assert info.status == "infeasible" and info.solver == "least_violation"
    assert filt.stats.infeasible == 1 and filt.stats.ticks == 1
    assert not np.allclose(u, u_nom) and info.violation > 0
    brake_filt = SSA(ROBOT, SPEC, SSAConfig(fallback="brake"))
    moving = RobotState(Q_HOME, np.full(DOF, 0.2))
    u_b, info_b = brake_filt.filter(moving, human, u_nom, 0.01)
    assert info_b.status == "infeasible"
    np.testing.assert_array_equal(u_b, braking_control(ROBOT, moving.dq, 0.01))


def test_head_at_the_fixed_base_is_degenerate() -> None:
    """A part within d_min of the immovable base capsule only: degenerate, counted, brakes."""
    filt = SSA(ROBOT, SPEC, SSAConfig(fallback="brake"))
    head = Capsules(np.array([[-0.25, 0.0, 0.1]]), np.array([[-0.25, 0.0, 0.1]]), [0.05], ("head",))
    human = HumanEstimate.exact(head)
    state = RobotState(Q_HOME, np.full(DOF, 0.3))
    u, info = filt.filter(state, human, np.ones(DOF), 0.01)
    assert info.status == "degenerate" and filt.stats.degenerate == 1
    assert ("base_link", "head") in info.hazards and filt.stats.hazard == 1
    np.testing.assert_array_equal(u, braking_control(ROBOT, state.dq, 0.01))


def test_invalid_estimate_brakes_and_counts() -> None:
    """No human estimate: maximum braking, status no_human, counted."""
    filt = RobustSSA(ROBOT, SPEC)
    state = RobotState(Q_HOME, np.linspace(-1, 1, DOF))
    u, info = filt.filter(state, HumanEstimate.none(), np.ones(DOF), 0.01)
    assert info.status == "no_human" and filt.stats.no_human == 1
    np.testing.assert_array_equal(u, braking_control(ROBOT, state.dq, 0.01))


def test_approach_speed_toward_the_working_hand_is_capped() -> None:
    """Near the allowed right hand, the robot point's speed toward it after the step is at most
    the spec's max_approach_speed; without the cap the nominal would exceed it."""
    rules = dict(SPEC.rules)
    rules["r_hand"] = PartRule(avoid=False, max_approach_speed=0.05)
    spec = SafetySpec(rules=rules)
    ee = ROBOT.fk(Q_HOME)["end_effector_link"][:3, 3]
    hand_pt = ee + np.array([0.2, 0.0, 0.18])  # just beyond the container
    hand = Capsules(hand_pt[None], (hand_pt + np.array([0.1, 0, 0]))[None], [0.045], ("r_hand",))
    human = HumanEstimate.exact(hand)
    dt = 0.02
    zero = np.zeros((1, 3))
    pairs = evaluate_pairs(ROBOT, Q_HOME, np.zeros(DOF), hand, zero, zero)
    i = int(np.argmin(pairs.D[:, 0]))
    assert pairs.D[i, 0] < 0.15
    g = pairs.grad[i, 0]
    dq = -0.08 * g / (g @ g)  # the nearest robot point moves at 0.08 m/s toward the hand
    state = RobotState(Q_HOME, dq)
    u_nom = np.zeros(DOF)
    filt = SSA(ROBOT, spec, HUMAN_ONLY)
    u, info = filt.filter(state, human, u_nom, dt)
    near = pairs.D[:, 0] < filt.config.approach_distance
    speeds = -(pairs.grad[near, 0] @ (state.dq + u * dt))
    assert (speeds <= 0.05 + 1e-9).all() and info.approach_capped and info.modified
    off = SSA(ROBOT, spec, SSAConfig(approach_cap=False, environment=None))
    u_off, info_off = off.filter(state, human, u_nom, dt)
    assert info_off.status == "idle" and -(g @ (dq + u_off * dt)) > 0.075


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_robust_far_screen_is_an_upper_bound(seed: int) -> None:
    """RobustSSA skips its full worst-case terms for far workers; the cheap bound it reports
    then is never below the full robust index (so the screen cannot hide a row)."""
    rng = np.random.default_rng(seed)
    scale = rng.choice([0.1, 1.0])  # slow scenes trip the screen, fast ones do not
    state = RobotState(Q_HOME + rng.uniform(-0.3, 0.3, DOF), scale * rng.uniform(-1, 1, DOF))
    kp = worker_keypoints(rng.uniform(1.2, 2.5), rng.uniform(-0.5, 0.5))
    human = estimate(
        kp,
        scale * rng.uniform(-1, 1, 3),
        pos_bound=rng.uniform(0, 0.05),
        vel_bound=scale * rng.uniform(0, 0.3),
    )
    screened = RobustSSA(ROBOT, SPEC, ROBUST_HUMAN_ONLY).build(state, human, 0.005)
    full_cfg = RobustSSAConfig(activation_margin=1e9, environment=None)
    full = RobustSSA(ROBOT, SPEC, full_cfg).build(state, human, 0.005)
    assert (full.phi <= screened.phi + 1e-12).all()
    if screened.G.shape[0] == 0:
        assert full.phi.max() < -RobustSSAConfig().activation_margin


def test_robust_far_screen_takes_effect_for_a_still_far_worker() -> None:
    """A still worker 1 m away and a slow arm: the screen applies (phi is the cheap bound)."""
    state = RobotState(Q_HOME, np.full(DOF, 0.05))
    human = estimate(worker_keypoints(2.0), np.zeros(3), pos_bound=0.02, vel_bound=0.1)
    screened = RobustSSA(ROBOT, SPEC, ROBUST_HUMAN_ONLY).build(state, human, 0.005)
    full_cfg = RobustSSAConfig(activation_margin=1e9, environment=None)
    full = RobustSSA(ROBOT, SPEC, full_cfg).build(state, human, 0.005)
    assert screened.G.shape[0] == 0 and not np.allclose(screened.phi, full.phi)
    assert (full.phi <= screened.phi).all()


def test_config_rejects_unknown_keys_and_bad_weights() -> None:
    with pytest.raises(ConfigError, match="lamda"):
        config_from_mapping({"lamda": 0.1}, SSAConfig, source="ssa.yaml")
    with pytest.raises(ConfigError, match="weights"):
        SSA(ROBOT, SPEC, SSAConfig(weights=(1.0, 2.0)))


# ---------------------------------------------------------------------- closed loop
DT = 0.005  # [s] filter period of the closed-loop tests
TOL = 0.005  # [m] stated discrete-time tolerance on D >= d_min
V_BOUND = 0.5  # [m/s] human speed bound of the scenes
A_BOUND = 2.0  # [m/s^2] human acceleration bound (= RobustSSAConfig.a_h_max)


def _worker_motion(x0: float, y0: float, direction: np.ndarray, v0: float, a: float, T: float):
    """Rigid worker moving along `direction` at v0 + a t (<= V_BOUND) until T, then still."""

    def at(t: float) -> tuple[np.ndarray, np.ndarray]:
        tt = min(t, T)
        t_sat = (V_BOUND - v0) / a if a > 0 else np.inf
        if tt <= t_sat:
            s, v = v0 * tt + 0.5 * a * tt**2, v0 + a * tt
        else:
            s = v0 * t_sat + 0.5 * a * t_sat**2 + V_BOUND * (tt - t_sat)
            v = V_BOUND
        return worker_keypoints(x0, y0) + direction * s, direction * (v if t < T else 0.0)

    return at


@st.composite
def _scenes(draw: st.DrawFn, accelerate: bool) -> dict:
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    d = np.array([-1.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.1)])
    return {
        "x0": rng.uniform(1.05, 1.3),
        "y0": rng.uniform(-0.15, 0.15),
        "direction": d / np.linalg.norm(d),
        "v0": rng.uniform(0.0, V_BOUND),
        "a": rng.uniform(0.0, A_BOUND) if accelerate else 0.0,
        "T": rng.uniform(0.2, 0.6),
        "q0": Q_HOME + rng.uniform(-0.2, 0.2, DOF),
        "q_goal": Q_HOME + rng.uniform(-0.4, 0.4, DOF),
    }


def _run_closed_loop(filt, scene: dict, steps: int = 160) -> np.ndarray:
    motion = _worker_motion(
        scene["x0"], scene["y0"], scene["direction"], scene["v0"], scene["a"], scene["T"]
    )
    kp, v = motion(0.0)
    start = filt.build(RobotState(scene["q0"], np.zeros(DOF)), estimate(kp, v), DT)
    assume(start.phi.size and start.phi.max() <= 0.0)  # the robot starts safe
    tracker = PDTracker(ROBOT)
    trace = simulate(
        filt,
        scene["q0"],
        motion,
        lambda s: tracker.control(s, scene["q_goal"], dt=DT),
        dt=DT,
        steps=steps,
        true_distance=lambda q, kp: avoided_distance(ROBOT, SPEC.avoided_parts, q, kp),
    )
    return trace.true_min_distance


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(scene=_scenes(accelerate=False))
def test_ssa_keeps_d_min_against_constant_velocity_workers(scene: dict) -> None:
    """Plain SSA, worker moving at constant speed <= 0.5 m/s toward the robot for up to 0.6 s
    while PD pulls the arm to a random goal: D never falls below d_min - 5 mm."""
    d = _run_closed_loop(SSA(ROBOT, SPEC), scene)
    assert d.min() >= 0.35 - TOL


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(scene=_scenes(accelerate=True))
def test_robust_ssa_keeps_d_min_against_accelerating_workers(scene: dict) -> None:
    """Robust SSA (a_h_max = 2 m/s^2), worker accelerating at <= 2 m/s^2 up to 0.5 m/s toward
    the robot: D never falls below d_min - 5 mm."""
    d = _run_closed_loop(RobustSSA(ROBOT, SPEC, RobustSSAConfig(a_h_max=A_BOUND)), scene)
    assert d.min() >= 0.35 - TOL


def test_robust_ssa_holds_under_perception_error_where_ssa_fails() -> None:
    """The estimate lags the truth (6 cm too far, velocity seen as zero; bounds 6 cm, 0.4 m/s):
    plain SSA trusts it and lets the true distance drop well below d_min; robust SSA, acting on
    the bounds, keeps D >= d_min - 5 mm."""
    velocity = np.array([-0.4, 0.0, 0.0])

    def truth(t: float) -> tuple[np.ndarray, np.ndarray]:
        tt = min(t, 0.6)
        return worker_keypoints(1.2) + velocity * tt, velocity if t < 0.6 else np.zeros(3)

    def perceive(t: float, kp: np.ndarray, v: np.ndarray) -> HumanEstimate:
        return estimate(
            kp + np.array([0.0599, 0, 0]), np.zeros(3), pos_bound=0.06, vel_bound=0.4, stamp=t
        )

    results = {
        "ssa": _held_min_distance(SSA(ROBOT, SPEC), truth, perceive, steps=250),
        "robust": _held_min_distance(RobustSSA(ROBOT, SPEC), truth, perceive, steps=250),
    }
    assert results["ssa"] < 0.35 - 0.03
    assert results["robust"] >= 0.35 - TOL


@pytest.mark.parametrize("robust", [False, True])
@pytest.mark.parametrize(("x0", "v"), [(1.02, -0.5), (1.06, -0.3), (0.98, -0.3)])
def test_analytic_and_finite_difference_drift_build_the_same_problem(
    robust: bool, x0: float, v: float
) -> None:
    """The default closed-form drift and drift="finite_difference" give the same rows, the
    same G and h up to lambda times the difference's truncation error, and the same status."""
    rng = np.random.default_rng(int(100 * x0))
    state = RobotState(Q_HOME + rng.uniform(-0.2, 0.2, DOF), rng.uniform(-0.8, 0.8, DOF))
    human = estimate(worker_keypoints(x0), np.array([v, 0.0, 0.0]), pos_bound=0.02, vel_bound=0.1)
    cls, cfg_cls = (RobustSSA, RobustSSAConfig) if robust else (SSA, SSAConfig)
    ana = cls(ROBOT, SPEC)
    fd = cls(ROBOT, SPEC, cfg_cls(drift="finite_difference"))
    assert ana.config.drift == "analytic"
    pa, pf = ana.build(state, human, 0.001), fd.build(state, human, 0.001)
    assert pa.G.shape[0] > 0 and (pa.kind == 0).any()
    np.testing.assert_array_equal(pa.rows, pf.rows)
    np.testing.assert_array_equal(pa.kind, pf.kind)
    np.testing.assert_array_equal(pa.G, pf.G)
    np.testing.assert_allclose(pa.h, pf.h, atol=ana.index.lam * 1e-3)
    assert np.abs(pa.h - pf.h).max() > 0  # the two drifts are computed differently
    u_nom = np.full(DOF, 0.5)
    ua, ia = ana.filter(state, human, u_nom, 0.001)
    uf, i_f = fd.filter(state, human, u_nom, 0.001)
    assert ia.status == i_f.status and ia.n_active == i_f.n_active
    np.testing.assert_allclose(ua, uf, atol=1e-3)


# ---------------------------------------------------------------------- robust SSA's layers
def test_robust_nominal_layer_adds_plain_ssa_rows() -> None:
    """With `nominal_layer`, every row of plain SSA (same lambda, the centres) is a row of the
    robust problem, and its index is the larger of the two layers'."""
    rng = np.random.default_rng(3)
    state = RobotState(Q_HOME + rng.uniform(-0.2, 0.2, DOF), rng.uniform(-0.5, 0.5, DOF))
    human = estimate(worker_keypoints(1.0), np.array([-0.3, 0, 0]), pos_bound=0.05, vel_bound=0.3)
    plain = SSA(ROBOT, SPEC, HUMAN_ONLY).build(state, human, 0.03)
    cfg = RobustSSAConfig(environment=None, nominal_layer=True, robust_d_min=0.2)
    both = RobustSSA(ROBOT, SPEC, cfg).build(state, human, 0.03)
    assert plain.G.shape[0] > 0
    for g, h in zip(plain.G, plain.h, strict=True):
        match = np.all(np.isclose(both.G, g), axis=1) & np.isclose(both.h, h)
        assert match.any()
    assert (both.phi >= plain.phi - 1e-12).all()


def test_robust_d_min_and_lambda_set_the_bound_layer() -> None:
    """The bound layer's index is d_r^2 - (D - eps_p)^2 - lambda_r Ddot_lo: a smaller margin
    or lambda gives a smaller index, and robust_d_min above the spec's d_min changes nothing."""
    state = RobotState(Q_HOME, np.zeros(DOF))
    human = estimate(worker_keypoints(1.0), np.array([-0.3, 0, 0]), pos_bound=0.05, vel_bound=0.3)
    far = 1e9  # every pair evaluated in full

    def phi(**kw: float) -> np.ndarray:
        cfg = RobustSSAConfig(environment=None, activation_margin=far, **kw)
        return RobustSSA(ROBOT, SPEC, cfg).build(state, human, 0.03).phi

    base = phi()
    np.testing.assert_allclose(phi(robust_d_min=1.0), base)
    small = phi(robust_d_min=0.2)
    np.testing.assert_allclose(small, base - (0.35**2 - 0.2**2), rtol=0, atol=1e-12)
    # an approaching worker, a still arm: Ddot_lo <= 0 on every pair, so lambda only adds
    no_lam = phi(robust_lam=0.0)
    assert (no_lam <= base + 1e-12).all() and (no_lam < base).any()


def test_capsule_spin_ignores_the_turn_about_the_capsule_axis() -> None:
    """`capsule_spin` is |w x d| / |d| <= |w| <= sum|dq|, and a link turning about its own
    capsule axis has no spin (its axis points do not move)."""
    from proact.control.safety_index import capsule_spin

    idx = SSA(ROBOT, SPEC).index
    caps = Capsules(np.array([[1.0, 0, 0.3]]), np.array([[1.0, 0, 0.6]]), np.array([0.1]), None)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = Q_HOME + rng.uniform(-0.3, 0.3, DOF)
        dq = rng.uniform(-1, 1, DOF)
        _, geo = idx.evaluate(q, dq, caps, np.zeros((1, 3)), np.zeros((1, 3)))
        s = capsule_spin(geo, dq)
        w = geo.support @ (geo.J[3:] * dq).T
        assert (s <= np.linalg.norm(w, axis=1) + 1e-12).all()
        assert (s <= np.abs(dq).sum() + 1e-12).all()
    # the last joint alone: the capsules of the links it moves whose axis is that joint's axis
    q = Q_HOME
    dq = np.zeros(DOF)
    dq[-1] = 2.0
    _, geo = idx.evaluate(q, dq, caps, np.zeros((1, 3)), np.zeros((1, 3)))
    axis = geo.J[3:, -1] / np.linalg.norm(geo.J[3:, -1])
    d = geo.d1 / np.maximum(np.linalg.norm(geo.d1, axis=1), 1e-12)[:, None]
    along = (geo.support[:, -1] > 0) & (np.abs(d @ axis) > 1 - 1e-9)
    s = capsule_spin(geo, dq)
    assert along.any()
    np.testing.assert_allclose(s[along], 0.0, atol=1e-9)


def test_robust_terms_cap_the_human_approach_at_the_speed_envelope() -> None:
    """v_h_max caps the human's worst approach speed: with a velocity bound far above the
    envelope, Ddot_lo is n . v_r - turn - shift - v_h_max; without it, the bound's value."""
    from proact.control.safety_index import robust_terms

    state = RobotState(Q_HOME, np.zeros(DOF))
    human = estimate(worker_keypoints(1.0), np.zeros(3), pos_bound=0.0, vel_bound=5.0)
    pairs = SSA(ROBOT, SPEC).index.pairs(
        state.q, state.dq, human.capsules, human.vel_a, human.vel_b
    )
    args = (pairs, state.dq, human.vel_a, human.vel_b, human.pos_bound, human.vel_bound)
    free = robust_terms(*args)
    capped = robust_terms(*args, v_h_max=2.0)
    np.testing.assert_allclose(free.Ddot_lo, pairs.Ddot - 5.0)
    np.testing.assert_allclose(capped.Ddot_lo, -2.0)


def test_layered_robust_ssa_keeps_its_margin_under_perception_error() -> None:
    """The lagging estimate of `test_robust_ssa_holds_under_perception_error_where_ssa_fails`
    with the shipped layered settings: the true distance stays >= the bound layer's margin
    (and plain SSA's layer keeps the centres at d_min)."""
    velocity = np.array([-0.4, 0.0, 0.0])

    def truth(t: float) -> tuple[np.ndarray, np.ndarray]:
        tt = min(t, 1.0)
        return worker_keypoints(1.2) + velocity * tt, velocity if t < 1.0 else np.zeros(3)

    def perceive(t: float, kp: np.ndarray, v: np.ndarray) -> HumanEstimate:
        return estimate(
            kp + np.array([0.27, 0, 0]), np.zeros(3), pos_bound=0.27, vel_bound=0.5, stamp=t
        )

    cfg = RobustSSAConfig(
        nominal_layer=True, robust_d_min=0.22, robust_lam=0.03, exact_spin=True, v_h_max=2.0
    )
    out = {
        "ssa": _held_min_distance(SSA(ROBOT, SPEC), truth, perceive, steps=300),
        "robust": _held_min_distance(RobustSSA(ROBOT, SPEC, cfg), truth, perceive, steps=300),
    }
    assert out["ssa"] < 0.22 - 0.02
    assert out["robust"] >= 0.22 - TOL


def _held_min_distance(
    filt: SafetyFilter,
    truth: Callable[[float], tuple[NDArray[np.float64], NDArray[np.float64]]],
    perceive: Callable[[float, NDArray[np.float64], NDArray[np.float64]], HumanEstimate],
    *,
    steps: int,
) -> float:
    """[m] the closest true distance to the avoided parts while PD holds Q_HOME through `filt`
    (5 ms steps) and the human moves as `truth`, perceived through `perceive`."""
    tracker = PDTracker(ROBOT)
    trace = simulate(
        filt,
        Q_HOME,
        truth,
        lambda s: tracker.control(s, Q_HOME, dt=0.005),
        dt=0.005,
        steps=steps,
        perceive=perceive,
        true_distance=lambda q, kp: avoided_distance(ROBOT, SPEC.avoided_parts, q, kp),
    )
    return float(trace.true_min_distance.min())


# ---------------------------------------------------------------------- per-part lambda
def _spec_with_lam(lams: dict[str, float]) -> SafetySpec:
    return SPEC.with_changes({"rules": {p: {"lam": v} for p, v in lams.items()}})


def _rows_of(prob, names: tuple[str, ...], parts: set[str]) -> list[tuple]:
    """Sorted (robot capsule, human capsule, h, G row) of the index and hold rows of `parts`."""
    sel = (prob.kind != 1) & np.isin([names[j] for j in prob.rows[:, 1]], sorted(parts))
    rows = zip(prob.rows[sel], prob.G[sel], prob.h[sel], strict=True)
    return sorted((int(i), int(j), float(h), tuple(g)) for (i, j), g, h in rows)


@pytest.mark.parametrize("robust", [False, True])
def test_part_lambda_rows_equal_a_filter_with_that_lambda(robust: bool) -> None:
    """A part with its own lambda (`PartRule.lam`) gets exactly the rows that a filter whose
    lambda is that value gives it; the other parts keep the filter's own (a second
    implementation: one filter per lambda)."""
    rng = np.random.default_rng(7)
    state = RobotState(Q_HOME + rng.uniform(-0.1, 0.1, DOF), rng.uniform(-0.4, 0.4, DOF))
    human = estimate(worker_keypoints(1.0), np.array([-0.6, 0, 0]), pos_bound=0.04, vel_bound=0.2)
    far = 1.0  # [m^2] every pair near enough gets a row
    kind, Cfg = (RobustSSA, RobustSSAConfig) if robust else (SSA, SSAConfig)
    extra = {"nominal_layer": True, "robust_d_min": 0.22} if robust else {}
    base = {"environment": None, "activation_margin": far, "lam": 0.05, **extra}
    mixed = kind(ROBOT, _spec_with_lam({"head": 0.4, "l_hand": 0.3}), Cfg(**base))
    prob = mixed.build(state, human, 0.03)
    names = human.capsules.names or ()
    assert prob.G.shape[0] > 0
    for lam, parts in ((0.4, {"head"}), (0.3, {"l_hand"}), (0.05, {"torso", "l_forearm"})):
        ref = kind(ROBOT, SPEC, Cfg(**{**base, "lam": lam})).build(state, human, 0.03)
        got, want = _rows_of(prob, names, parts), _rows_of(ref, names, parts)
        assert got and len(got) == len(want)
        for x, y in zip(got, want, strict=True):
            assert x[:2] == y[:2] and x[2] == pytest.approx(y[2], rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(x[3], y[3], rtol=1e-12, atol=1e-15)
    if not robust:  # the index of a part with its own lambda is that filter's index
        ref_head = SSA(ROBOT, SPEC, SSAConfig(**{**base, "lam": 0.4}))
        j = list(SPEC.avoided_parts).index("head")
        np.testing.assert_allclose(
            prob.phi[:, j], ref_head.build(state, human, 0.03).phi[:, j], rtol=1e-12
        )


def test_uniform_part_lambda_is_the_paper_index_bit_for_bit() -> None:
    """Parts without a lambda of their own, or all with the filter's, build the same problem
    bit for bit as the paper's spec (the default scenarios' episodes stay identical)."""
    state, human = _near_scene()
    a = SSA(ROBOT, SPEC, HUMAN_ONLY).build(state, human, 0.03)
    same = {p: HUMAN_ONLY.lam for p in SPEC.avoided_parts}
    b = SSA(ROBOT, _spec_with_lam(same), HUMAN_ONLY).build(state, human, 0.03)
    np.testing.assert_array_equal(a.G, b.G)
    np.testing.assert_array_equal(a.h, b.h)
    np.testing.assert_array_equal(a.phi, b.phi)


def test_kappa_index_and_rows_follow_the_closing_speed() -> None:
    """With `PartRule.kappa`, phi = d^2 - D^2 - lambda Ddot + kappa max(-Ddot, 0)^2 and each
    row's lambda is lambda + 2 kappa max(-Ddot, 0); the derivative formula behind the rows
    matches a central difference of phi along a smooth D(t) (approach and retreat)."""
    state, human = _near_scene(v=-0.8)
    kappa, lam = 0.45, HUMAN_ONLY.lam
    spec = SPEC.with_changes({"rules": {"head": {"kappa": kappa}}})
    cfg = SSAConfig(environment=None, activation_margin=1.0)
    prob = SSA(ROBOT, spec, cfg).build(state, human, 0.03)
    names = human.capsules.names or ()
    pairs = evaluate_pairs(ROBOT, state.q, state.dq, human.capsules, human.vel_a, human.vel_b)
    jh = names.index("head")
    col = list(SPEC.avoided_parts).index("head")
    closing = np.maximum(-pairs.Ddot[:, jh], 0.0)
    want = 0.35**2 - pairs.D[:, jh] ** 2 - lam * pairs.Ddot[:, jh] + kappa * closing**2
    np.testing.assert_allclose(prob.phi[:, col], want, rtol=1e-12, atol=1e-14)
    rows = np.flatnonzero((prob.kind == 0) & (prob.rows[:, 1] == jh))
    assert rows.size and closing.max() > 0.3
    for r in rows:
        i = prob.rows[r, 0]
        g = pairs.grad[i, jh]
        np.testing.assert_allclose(prob.G[r], -(lam + 2 * kappa * closing[i]) * g, atol=1e-14)

    def phi_of(t: float) -> float:
        D, Dd = 0.5 + 0.3 * np.cos(2 * t), -0.6 * np.sin(2 * t)
        return 0.35**2 - D**2 - lam * Dd + kappa * max(-Dd, 0.0) ** 2

    for t in (0.3, 1.2, 2.0):  # closing, closing, opening
        D, Dd, Ddd = 0.5 + 0.3 * np.cos(2 * t), -0.6 * np.sin(2 * t), -1.2 * np.cos(2 * t)
        formula = -2 * D * Dd - (lam + 2 * kappa * max(-Dd, 0.0)) * Ddd
        h = 1e-6
        assert (phi_of(t + h) - phi_of(t - h)) / (2 * h) == pytest.approx(formula, abs=1e-6)


def _robust_cfg(**kw: object) -> RobustSSAConfig:
    base = {
        "environment": None,
        "lam": 0.05,
        "nominal_layer": True,
        "robust_d_min": 0.22,
        "v_h_max": 2.0,
        "exact_spin": True,
        "unseen_speed": "hold",
        "hold_decrease": False,
    }
    return RobustSSAConfig.model_validate({**base, **kw})


def test_part_envelope_caps_each_part_at_its_own_speed() -> None:
    """`part_envelope`: the bound layer caps each part's approach at its spec speed (head 1.0,
    hand 2.0 m/s): the same index as one robust_terms call per part with that scalar cap."""
    from proact.control.safety_index import robust_terms

    state = RobotState(Q_HOME, np.zeros(DOF))
    human = estimate(worker_keypoints(1.0), np.array([-0.3, 0, 0]), pos_bound=0.05, vel_bound=2.5)
    filt = RobustSSA(ROBOT, SPEC, _robust_cfg(part_envelope=True))
    caps = filt._v_h_max(human)
    names = human.capsules.names or ()
    av = [j for j, n in enumerate(names) if n in SPEC.avoided_parts]
    assert isinstance(caps, np.ndarray)
    assert list(caps) == [SPEC.rule(names[j]).speed for j in av]
    pairs = evaluate_pairs(ROBOT, state.q, state.dq, human.capsules, human.vel_a, human.vel_b)
    sub = pairs.columns(np.asarray(av))
    args = (sub, state.dq, human.vel_a[av], human.vel_b[av], human.pos_bound[av])
    together = robust_terms(*args, human.vel_bound[av], v_h_max=caps).Ddot_lo
    for k, j in enumerate(av):
        one = robust_terms(*args, human.vel_bound[av], v_h_max=float(caps[k])).Ddot_lo[:, k]
        np.testing.assert_array_equal(together[:, k], one, err_msg=names[j])


def test_separation_hold_zone_is_the_protective_distance() -> None:
    """hold_zone "separation": a pair gets a "do not close in" row exactly when the lower bound
    of its distance is within d_r + S_p(v_h, v_r) (ISO/TS 15066, `protective_separation`),
    grown by `hold_margin` m (0.02 m by default)."""
    from proact.control.separation import protective_separation
    from proact.control.ssa import ROW_HOLD

    rng = np.random.default_rng(5)
    state = RobotState(Q_HOME + rng.uniform(-0.1, 0.1, DOF), rng.uniform(-0.3, 0.3, DOF))
    human = estimate(worker_keypoints(0.92), np.zeros(3), pos_bound=0.04, vel_bound=2.5)
    cfg = _robust_cfg(part_envelope=True, hold_zone="separation", hold_deceleration=2.5)
    filt = RobustSSA(ROBOT, SPEC, cfg)
    prob = filt.build(state, human, 0.03)
    names = human.capsules.names or ()
    pairs = evaluate_pairs(ROBOT, state.q, state.dq, human.capsules, human.vel_a, human.vel_b)
    v_rob = pairs.robot_velocity(state.dq)
    want = set()
    for j, n in enumerate(names):
        if n not in SPEC.avoided_parts:
            continue
        for i in range(pairs.D.shape[0]):
            v_r = max(-float(pairs.normal[i, j] @ v_rob[i, j]), 0.0)
            s_p = protective_separation(SPEC.rule(n).speed or 2.0, v_r, 0.03, 2.5)
            if pairs.D[i, j] - 0.04 <= 0.22 + s_p + cfg.hold_margin:
                want.add((i, j))
    got = {(int(i), int(j)) for i, j in prob.rows[prob.kind == ROW_HOLD]}
    assert want and got == want
    with pytest.raises(ValueError, match="v_h_max"):
        RobustSSAConfig(hold_zone="separation")


def test_hold_allowance_lets_a_point_approach_at_the_separation_speed() -> None:
    """hold_allowance "separation": the same hold rows, each allowing the robot witness
    point's approach speed up to v_s(D_lo) (`separation_speed`) instead of 0; the rows differ
    only in h, by max(v_s, v - a dt) - max(0, v - a dt) >= 0 (never tighter)."""
    from proact.control.separation import separation_speed
    from proact.control.ssa import ROW_HOLD

    rng = np.random.default_rng(7)
    state = RobotState(Q_HOME + rng.uniform(-0.1, 0.1, DOF), rng.uniform(-0.3, 0.3, DOF))
    human = estimate(worker_keypoints(0.92), np.zeros(3), pos_bound=0.04, vel_bound=2.5)
    cfg = _robust_cfg(part_envelope=True, hold_zone="separation", hold_deceleration=2.5)
    dt = 0.03
    plain = RobustSSA(ROBOT, SPEC, cfg).build(state, human, dt)
    allow_cfg = cfg.model_copy(update={"hold_allowance": "separation"})
    allow = RobustSSA(ROBOT, SPEC, allow_cfg).build(state, human, dt)
    hp, ha = plain.kind == ROW_HOLD, allow.kind == ROW_HOLD
    assert hp.any()
    np.testing.assert_array_equal(plain.rows[hp], allow.rows[ha])
    np.testing.assert_array_equal(plain.G[hp], allow.G[ha])
    names = human.capsules.names or ()
    assert allow.pairs is not None
    i, j = allow.rows[ha, 0], allow.rows[ha, 1]
    g = allow.pairs.grad[i, j]
    v = -(g @ state.dq)
    speeds = np.array([SPEC.rule(names[k]).speed or 2.0 for k in j])
    v_s = separation_speed(allow.pairs.D[i, j] - 0.04, 0.22, speeds, 0.03, 2.5)
    np.testing.assert_allclose(allow.h[ha], -v + np.maximum(v_s, v - 2.5 * dt), atol=1e-12)
    assert (allow.h[ha] >= plain.h[hp] - 1e-15).all()
    with pytest.raises(ValueError, match="v_h_max"):
        RobustSSAConfig(hold_allowance="separation")
