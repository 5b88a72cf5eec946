"""The replanner's fast paths equal the array forms they replace, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.geometry import Capsules
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.planning.cfs import CFSConfig, CFSPlanner, avoided_obstacles
from proact.planning.demo import crossing_scene, leaning_worker_keypoints
from proact.planning.replan import ReplanConfig, Replanner, SplineReference


@pytest.fixture(scope="module")
def replanner() -> Replanner:
    scene = crossing_scene(0.3, swing=0.6, fixtures=False)
    return Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=15, dt=0.1)))


def _angle_gap_array(continuous: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The numpy form `_angle_gap` had."""
    d = a - b
    d = np.where(continuous, (d + np.pi) % (2 * np.pi) - np.pi, d)
    return float(np.max(np.abs(d)))


_angles = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    a=st.lists(_angles, min_size=7, max_size=7),
    b=st.lists(_angles, min_size=7, max_size=7),
    wrap=st.lists(st.booleans(), min_size=7, max_size=7),
)
def test_angle_gap_equals_the_array_form(
    replanner: Replanner, a: list[float], b: list[float], wrap: list[bool]
) -> None:
    """Plain-float `_angle_gap` gives the numpy formula's value exactly, for any mix of
    continuous and limited joints."""
    replanner._continuous = tuple(wrap)
    try:
        got = replanner._angle_gap(np.array(a), np.array(b))
    finally:
        replanner._continuous = tuple(bool(c) for c in replanner.robot.continuous)
    assert got == _angle_gap_array(np.array(wrap), np.array(a), np.array(b))


def test_angle_gap_propagates_nan(replanner: Replanner) -> None:
    """A NaN joint gives NaN, as np.max does."""
    a = np.zeros(7)
    b = np.zeros(7)
    b[3] = np.nan
    assert np.isnan(replanner._angle_gap(a, b))
    assert np.isnan(_angle_gap_array(np.asarray(replanner.robot.continuous), a, b))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 12), t0=st.floats(-2.0, 2.0))
def test_spline_positions_equal_evaluate_row_by_row(seed: int, n: int, t0: float) -> None:
    """`SplineReference.positions` at times before, inside and after the plan equals
    `evaluate(t)[0]` per time, bit for bit (the hold included)."""
    rng = np.random.default_rng(seed)
    dt = float(rng.uniform(0.02, 0.2))
    ref = SplineReference(t0, dt, rng.normal(size=(n + 1, 7)), rng.normal(size=7))
    times = t0 + rng.uniform(-0.5, (n + 2) * dt, size=25)
    times[:3] = [t0, t0 + n * dt, t0 + dt * np.floor(n / 2)]  # piece ends, the hold's start
    want = np.stack([ref.evaluate(float(t))[0] for t in times])
    assert np.array_equal(ref.positions(times), want)


def test_avoided_obstacles_reuses_only_the_same_estimate() -> None:
    """The kept answer of `avoided_obstacles` is handed out for the same estimate and spec
    objects only (d_min as a fresh copy); another estimate gets its own answer."""
    from proact.human.body import BodyModel
    from proact.human.estimate import HumanEstimate
    from proact.human.safety_spec import SafetySpec
    from proact.planning.cfs import _avoided_obstacles, avoided_obstacles
    from proact.planning.demo import leaning_worker_keypoints

    spec = SafetySpec.default()
    h1 = HumanEstimate.exact(BodyModel().capsules(leaning_worker_keypoints(0.3, hip_x=1.32)))
    h2 = HumanEstimate.exact(BodyModel().capsules(leaning_worker_keypoints(0.5, hip_x=1.20)))
    s1, d1 = avoided_obstacles(h1, spec)
    d1[:] = -1.0  # a caller writing into its d_min does not change the kept one
    s1b, d1b = avoided_obstacles(h1, spec)
    assert s1b is s1 and np.array_equal(d1b, _avoided_obstacles(h1, spec)[1])
    s2, d2 = avoided_obstacles(h2, spec)
    f2, g2 = _avoided_obstacles(h2, spec)
    assert np.array_equal(s2.capsules.a, f2.capsules.a) and np.array_equal(d2, g2)


# ---------------------------------------------------------------- the clearance trigger's skip
@pytest.fixture(scope="module")
def planned() -> tuple[Replanner, float, float]:
    """A deterministic replanner with a plan toward the crossing scene's goal, driven to the
    goal by an ideal PD loop; returns it, a time while the plan moves and one while it holds."""
    scene = crossing_scene(0.3, swing=0.6, fixtures=False)
    cfg = ReplanConfig(mode="deterministic", latency=0.0, min_interval=0.0)
    rp = Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=15, dt=0.1)), config=cfg)
    q, dq, dt = scene.q_start.copy(), np.zeros(7), 0.01
    human = _human(0.0, 1.6)
    for k in range(400):
        rp.update(k * dt, q, dq, scene.q_goal, human)
        qr, dqr, ddqr = rp.reference(k * dt)
        u = ddqr + 100.0 * (qr - q) + 20.0 * (dqr - dq)
        dq = dq + u * dt
        q = q + dq * dt
    assert rp.plan is not None and rp._ref is not None
    t_hold = 400 * dt
    assert rp._ref.holding(t_hold + rp.plan.dt)
    t_move = float(rp._ref.end_time) - 1.0  # the plan still moves over the next second
    return rp, t_move, t_hold


def _human(flexion: float, hip_x: float) -> HumanEstimate:
    return HumanEstimate.exact(BodyModel().capsules(leaning_worker_keypoints(flexion, hip_x=hip_x)))


def _moved(human: HumanEstimate, da: np.ndarray, db: np.ndarray, dr: np.ndarray) -> HumanEstimate:
    c = human.capsules
    r = np.maximum(c.radius + dr, 0.0)
    return HumanEstimate.exact(Capsules(c.a + da, c.b + db, r, c.names))


_shift = st.floats(-0.3, 0.3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    data=st.data(),
    holding=st.booleans(),
    flexion=st.floats(0.0, 0.6),
    hip_x=st.floats(1.1, 1.8),
    scale=st.sampled_from([1e-4, 1e-2, 0.1, 1.0]),
    margin=st.floats(-0.2, 0.6),
)
def test_clearance_skip_gives_the_computed_decision(
    planned: tuple[Replanner, float, float],
    data: st.DataObject,
    holding: bool,
    flexion: float,
    hip_x: float,
    scale: float,
    margin: float,
) -> None:
    """`_clearance_below` after an anchor at another human answers exactly as the computed
    clearance `_remaining_clearance(t, human) < margin`, whether its Lipschitz bound decided
    (the human moved less than the clearance's distance to the margin) or not."""
    rp, t_move, t_hold = planned
    t = t_hold if holding else t_move
    base, _ = avoided_obstacles(_human(flexion, hip_x), rp.spec)
    n = len(base.capsules)
    arr = st.lists(_shift, min_size=3 * n, max_size=3 * n)
    da = scale * np.asarray(data.draw(arr)).reshape(n, 3)
    db = scale * np.asarray(data.draw(arr)).reshape(n, 3)
    dr = scale * np.asarray(data.draw(st.lists(_shift, min_size=n, max_size=n)))
    now = _moved(base, da, db, dr)
    rp._clear_anchor = None
    rp._clearance_below(t, base, margin)  # the anchor: computed at `base`
    assert rp._clear_anchor is not None
    assert rp._clearance_below(t, now, margin) == (rp._remaining_clearance(t, now) < margin)


def test_clearance_skip_skips_small_moves(planned: tuple[Replanner, float, float]) -> None:
    """A human moving 1 mm from the anchor, far from the margin, is decided by the bound:
    the anchor (the last computed clearance) stays as it was."""
    rp, _, t_hold = planned
    base, _ = avoided_obstacles(_human(0.0, 1.6), rp.spec)
    rp._clear_anchor = None
    assert not rp._clearance_below(t_hold, base, 0.0)
    anchor = rp._clear_anchor
    assert anchor is not None and anchor[-1] > 0.1
    n = len(base.capsules)
    now = _moved(base, np.full((n, 3), 1e-3), np.zeros((n, 3)), np.zeros(n))
    assert not rp._clearance_below(t_hold, now, 0.0)
    assert rp._clear_anchor is anchor  # decided without computing
    assert rp._clearance_below(t_hold, now, anchor[-1] + 1.0)  # far below the margin: bound
    assert rp._clear_anchor is anchor
    near = anchor[-1] + 1e-4  # within the move of the anchor's value: computed
    assert rp._clearance_below(t_hold, now, near) == (rp._remaining_clearance(t_hold, now) < near)
    assert rp._clear_anchor is not anchor
