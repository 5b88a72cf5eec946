"""Replanner: references, triggers, latency, determinism and the threaded mode."""

from __future__ import annotations

import time

import numpy as np
import pytest

from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.planning.cfs import CFSConfig, CFSPlanner
from proact.planning.demo import crossing_scene, leaning_worker_keypoints
from proact.planning.replan import FallbackReference, ReplanConfig, Replanner, SplineReference


@pytest.fixture(scope="module")
def scene():
    return crossing_scene(0.3, swing=0.6, fixtures=False)


def _human(flexion=0.3, hip_x=1.32):
    return HumanEstimate.exact(BodyModel().capsules(leaning_worker_keypoints(flexion, hip_x=hip_x)))


def _run(scene, config, steps=250, dt=0.01, human_at=None, sleep=0.0):
    """Closed loop with an ideal double-integrator robot under PD tracking; returns the states."""
    rp = Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=15, dt=0.1)), config=config)
    q, dq = scene.q_start.copy(), np.zeros(7)
    log = []
    try:
        for k in range(steps):
            t = k * dt
            human = _human() if human_at is None else human_at(t)
            rp.update(t, q, dq, scene.q_goal, human)
            qr, dqr, ddqr = rp.reference(t)
            u = ddqr + 100.0 * (qr - q) + 20.0 * (dqr - dq)
            dq = dq + u * dt
            q = q + dq * dt
            log.append(np.concatenate([q, qr]))
            if sleep:
                time.sleep(sleep)
    finally:
        rp.close()
    return np.asarray(log), rp


def test_spline_reference_passes_the_knots_and_is_consistent():
    """q_ref hits every knot, dq_ref/ddq_ref are the derivatives (finite differences), the
    start velocity is the given one and the end is held at rest."""
    rng = np.random.default_rng(0)
    knots = np.cumsum(rng.normal(0, 0.1, (11, 3)), axis=0)
    v0 = np.array([0.3, -0.2, 0.1])
    ref = SplineReference(2.0, 0.1, knots, v0)
    for k in range(11):
        np.testing.assert_allclose(ref.evaluate(2.0 + 0.1 * k)[0], knots[k], atol=1e-12)
    np.testing.assert_allclose(ref.evaluate(2.0)[1], v0, atol=1e-12)
    h = 1e-6
    for t in (2.03, 2.47, 2.91):
        _, dq1, ddq1 = ref.evaluate(t)
        qp, dqp, _ = ref.evaluate(t + h)
        qm, dqm, _ = ref.evaluate(t - h)
        np.testing.assert_allclose(dq1, (qp - qm) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(ddq1, (dqp - dqm) / (2 * h), atol=1e-5)
    q_end, dq_end, ddq_end = ref.evaluate(10.0)
    np.testing.assert_array_equal(q_end, knots[-1])
    assert not dq_end.any() and not ddq_end.any()


def test_fallback_respects_limits_and_reaches_the_goal(scene):
    """The straight quintic starts at the given state, ends at rest on the goal and stays
    within v_max and a_max."""
    robot = scene.robot
    v0 = 0.5 * robot.v_max
    ref = FallbackReference(robot, 1.0, scene.q_start, v0, scene.q_goal)
    q, dq, _ = ref.evaluate(1.0)
    np.testing.assert_allclose(q, scene.q_start)
    np.testing.assert_allclose(dq, v0)
    ts = np.linspace(1.0, ref.end_time, 400)
    vals = [ref.evaluate(float(t)) for t in ts]
    assert max(np.max(np.abs(v[1]) / robot.v_max) for v in vals) <= 1.0 + 1e-9
    assert max(np.max(np.abs(v[2]) / robot.a_max) for v in vals) <= 1.0 + 1e-9
    q_end, dq_end, _ = ref.evaluate(ref.end_time + 1.0)
    np.testing.assert_allclose(robot.wrap(q_end - scene.q_goal), 0.0, atol=1e-12)
    assert not dq_end.any()
    hold = FallbackReference(robot, 0.0, scene.q_start, v0, None)
    np.testing.assert_array_equal(hold.evaluate(5.0)[0], scene.q_start)


def test_deterministic_mode_repeats_bit_for_bit(scene):
    """Two runs of the same closed loop give identical states and references."""
    cfg = ReplanConfig(mode="deterministic", latency=0.05)
    a, rp_a = _run(scene, cfg)
    b, _ = _run(scene, cfg)
    np.testing.assert_array_equal(a, b)
    assert rp_a.stats.plans >= 1 and rp_a.stats.failures == 0


def test_plan_is_adopted_after_the_latency(scene):
    """Before t = latency the reference is the fallback; from then on the plan."""
    cfg = ReplanConfig(mode="deterministic", latency=0.08)
    rp = Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=15)), config=cfg)
    human = _human()
    q, dq = scene.q_start, np.zeros(7)
    rp.update(0.0, q, dq, scene.q_goal, human)
    assert rp.stats.requests == 1 and rp.plan is None
    rp.update(0.07, q, dq, None, human)
    assert rp.plan is None
    rp.update(0.08, q, dq, None, human)
    assert rp.plan is not None and rp.plan.feasible
    assert isinstance(rp._ref, SplineReference) and rp._ref.t_start == pytest.approx(0.08)


def test_closed_loop_reaches_the_goal_outside_d_min(scene):
    """Following the reference, the robot reaches the goal and keeps the avoided parts at d_min."""
    from proact.robot import pair_distances

    log, rp = _run(scene, ReplanConfig(mode="deterministic"), steps=300)
    q_final = log[-1, :7]
    assert np.max(np.abs(scene.robot.wrap(q_final - scene.q_goal))) < 0.05
    avoided = _human().parts(rp.spec.avoided_parts).capsules
    d = min(pair_distances(scene.robot, q, avoided).dist.min() for q in log[::5, :7])
    assert d > 0.35 - 0.02  # tracking error of the PD loop only


def test_goal_change_and_human_motion_trigger_replanning(scene):
    """A new goal requests a plan at once; a worker stepping into the plan's way does too."""
    cfg = ReplanConfig(mode="deterministic", latency=0.0, min_interval=0.0)

    def human_at(t):
        return _human(0.3 if t < 0.5 else 0.6, hip_x=1.32 if t < 0.5 else 1.2)

    _, rp = _run(scene, cfg, steps=120, human_at=human_at)
    assert rp.stats.triggers.get("goal", 0) == 1
    assert rp.stats.triggers.get("human", 0) >= 1


def test_invalid_human_estimate_requests_no_plan(scene):
    rp = Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=10)))
    rp.update(0.0, scene.q_start, np.zeros(7), scene.q_goal, HumanEstimate.none())
    assert rp.stats.requests == 0
    q_ref, _, _ = rp.reference(0.0)
    np.testing.assert_allclose(q_ref, scene.q_start)


def test_reference_before_update_is_an_error(scene):
    rp = Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=10)))
    with pytest.raises(RuntimeError, match="update"):
        rp.reference(0.0)


def test_thread_mode_plans_in_the_background(scene):
    """In thread mode update() returns at once and the plan is adopted when it arrives."""
    cfg = ReplanConfig(mode="thread", latency=0.0)
    rp = Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=15)), config=cfg)
    human = _human()
    try:
        rp.update(0.0, scene.q_start, np.zeros(7), scene.q_goal, human)
        assert rp.stats.requests == 1
        deadline = time.monotonic() + 30.0
        while rp.plan is None and time.monotonic() < deadline:
            time.sleep(0.01)
            rp.reference(0.01)
        assert rp.plan is not None and rp.plan.feasible
    finally:
        rp.close()


def test_holding_at_the_goal_replans_only_when_the_human_comes_inside_d_min(scene):
    """At its goal the robot is not chased away by a worker moving outside d_min (the
    worker reaching in to insert); coming inside d_min of the held pose triggers a plan."""
    cfg = ReplanConfig(mode="deterministic", latency=0.0, min_interval=0.0)

    def far_then_moving(t):  # moves 0.1 m but stays well clear of the held pose
        return _human(0.0, hip_x=1.6 if t < 3.0 else 1.5)

    log, rp = _run(scene, cfg, steps=500, human_at=far_then_moving)
    assert np.abs(log[-1, :7] - scene.q_goal).max() < 0.02
    assert rp.stats.triggers.get("human", 0) == 0
    # Same run with hold_relevance_margin large enough to count the move as mattering.
    eager = cfg.with_changes({"hold_relevance_margin": 5.0})
    _, rp2 = _run(scene, eager, steps=500, human_at=far_then_moving)
    assert rp2.stats.triggers.get("human", 0) >= 1
