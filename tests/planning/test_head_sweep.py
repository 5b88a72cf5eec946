"""The head's predicted sweep (a worker bending over the table) and the goals chosen clear of it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.container import robot_with_container as container_robot
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.human.motion import BodyDims, trunk_keypoints
from proact.planning.goals import (
    GoalConfig,
    GoalSolver,
    WorkerAnchor,
    flexion_to_reach,
    head_sweep,
)


@pytest.fixture(scope="module")
def robot():
    return container_robot()


def _shoulder_gap(f: float, forward: float, lateral: float, height: float, s: float) -> float:
    """|target - shoulder(f)| [m]: the shoulder `s` up a trunk flexed by f toward the target."""
    return math.sqrt(
        (forward - s * math.sin(f)) ** 2 + lateral**2 + (height - s * math.cos(f)) ** 2
    )


def test_flexion_closed_form_target_at_hip_height():
    """A target straight ahead at the pivot's height: sin f = (D^2 + s^2 - R^2) / (2 D s)."""
    D, s, R = 0.45, 0.55, 0.62
    f = flexion_to_reach(D, 0.0, 0.0, s, R)
    assert f == pytest.approx(math.asin((D * D + s * s - R * R) / (2 * D * s)), abs=1e-12)
    assert _shoulder_gap(f, D, 0.0, 0.0, s) == pytest.approx(R, abs=1e-12)


def test_flexion_upright_and_unreachable():
    """0 when the upright shoulder already reaches; the closest approach when nothing does."""
    assert flexion_to_reach(0.2, 0.0, 0.1, 0.5, 0.6) == 0.0
    D, h = 0.3, -0.9  # far below: the closest flexion points the trunk at it
    f = flexion_to_reach(D, 0.0, h, 0.5, 0.3)
    assert f == pytest.approx(0.5 * math.pi - math.atan2(h, D), abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    forward=st.floats(0.05, 1.0),
    lateral=st.floats(-0.4, 0.4),
    height=st.floats(-1.0, 0.6),
    s=st.floats(0.3, 0.7),
    reach=st.floats(0.4, 0.9),
)
def test_flexion_is_the_least_that_reaches(forward, lateral, height, s, reach):
    """Against a brute-force search over a fine grid of flexions: no smaller flexion reaches,
    and the returned one reaches whenever any flexion up to the closest approach does."""
    f = flexion_to_reach(forward, lateral, height, s, reach)
    closest = max(0.5 * math.pi - math.atan2(height, forward), 0.0)
    grid = np.linspace(0.0, closest, 4001)
    gaps = np.array([_shoulder_gap(g, forward, lateral, height, s) for g in grid])
    ok = gaps <= reach
    if ok.any():
        f_brute = float(grid[np.argmax(ok)])
        assert f == pytest.approx(f_brute, abs=closest / 4000 + 1e-9)
        assert _shoulder_gap(f, forward, lateral, height, s) <= reach + 1e-9
    else:
        assert f == pytest.approx(closest, abs=1e-12)


def test_head_sweep_closed_form_simple_pose():
    """One target straight ahead of the worker (facing -x) at the hip's height: the sweep runs
    from the upright head to the head at the closed-form flexion, in the sagittal plane; the
    capsules are the body model's head (axis from 35 % of the way neck -> nose, radius)."""
    hip = np.array([1.5, 0.0, 0.3])
    trunk = 0.29 * 1.8
    dims = BodyDims.from_stature(1.8, 0.0)
    D = 0.5
    target = hip + np.array([-D, 0.0, 0.0])
    nose_angle = 0.6
    sweep = head_sweep(hip, trunk, target[None], nose_angle=nose_angle, max_flexion=1.5, samples=5)
    s = 0.96 * trunk
    R = dims.reach
    f = math.asin((D * D + s * s - R**2) / (2 * D * s))
    assert 0.0 < f < 1.5
    body = BodyModel()
    for k, fk in enumerate(np.linspace(0.0, f, 5)):
        neck = hip + trunk * np.array([-math.sin(fk), 0.0, math.cos(fk)])
        a = fk + nose_angle  # the nose direction from the vertical, toward -x
        nose = neck + dims.neck_nose * np.array([-math.sin(a), 0.0, math.cos(a)])
        np.testing.assert_allclose(sweep.b[k], nose, atol=1e-12)
        start = neck + body.head_axis_start * (nose - neck)
        np.testing.assert_allclose(sweep.a[k], start, atol=1e-12)
    np.testing.assert_allclose(sweep.radius, body.head_radius)
    capped = head_sweep(hip, trunk, target[None], nose_angle=nose_angle, max_flexion=0.5 * f)
    assert capped.b[-1, 0] > sweep.b[-1, 0]  # the cap stops the head earlier (less far forward)


def test_head_sweep_rejects_bad_input():
    with pytest.raises(ValueError, match="finite"):
        head_sweep([np.nan, 0.0, 0.0], 0.5, [[1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="trunk > 0"):
        head_sweep([1.5, 0.0, 0.0], 0.0, [[1.0, 0.0, 0.0]])


def _worker(stature: float, table: float) -> tuple[HumanEstimate, WorkerAnchor]:
    """An upright simulated-worker body (`BodyDims`) at the default stance, arms hanging."""
    dims = BodyDims.from_stature(stature, table)
    hip = np.array([1.5, 0.0, dims.hip_height])
    nose, neck, sh_w, sh_f = trunk_keypoints(dims, hip, 0.06, 0.0, 0.0, 0.35)
    kp = np.zeros((9, 3))
    kp[0], kp[1], kp[8] = nose, neck, hip
    for i, sh in ((2, sh_w), (5, sh_f)):
        kp[i] = sh
        kp[i + 1] = sh + np.array([0.0, 0.0, -dims.upper_arm])
        kp[i + 2] = kp[i + 1] + np.array([-dims.forearm, 0.0, 0.0])
    human = HumanEstimate.exact(BodyModel().capsules(kp))
    return human, WorkerAnchor.from_estimate(human, GoalConfig())


def _candidates(solver: GoalSolver, anchor: WorkerAnchor, q0: np.ndarray) -> list[float]:
    """Sweep clearance of every presentation the solver may choose (axis x backoff)."""
    cfg = solver.config
    out = []
    for axis in ("down", "up"):
        for b in np.arange(0.0, cfg.max_backoff + 1e-9, cfg.backoff_step):
            T_wc = solver.container_pose(1, anchor, float(b), axis)  # type: ignore[arg-type]
            q, ok, _, _ = solver._solve(T_wc, [q0, solver._seed], q0, None)
            if ok:
                out.append(solver.sweep_clearance(q, solver.head_sweep(anchor)))
    return out


def test_tall_worker_goal_clear_of_the_head_sweep(robot):
    """A 2.00 m worker at a 0.95 m table: the presentation the solver used to choose lies
    inside the predicted head sweep; the one it chooses now is d_min(head) + margin from it."""
    human, anchor = _worker(2.00, 0.95)
    solver = GoalSolver(robot)
    q0 = solver.home().q
    sweep = solver.head_sweep(anchor)
    assert len(sweep) > 0
    margin = solver.config.clearance_margin
    old = GoalSolver(robot, config=GoalConfig(head_sweep=False)).display_surface(1, q0, human)
    assert old.success and solver.sweep_clearance(old.q, sweep) < margin
    goal = solver.display_surface(1, q0, human)
    assert goal.success
    assert solver.sweep_clearance(goal.q, sweep) >= margin
    assert goal.clearance >= margin  # and clear of the worker as it stands


def test_tallest_worker_lowest_table_goal_is_the_widest(robot):
    """The 2.00 m worker at the 0.75 m table bends the head into every presentation the
    solver can reach (each axis and backoff): the goal is the one farthest from the sweep, and
    says so."""
    human, anchor = _worker(2.00, 0.75)
    solver = GoalSolver(robot)
    q0 = solver.home().q
    cands = _candidates(solver, anchor, q0)
    margin = solver.config.clearance_margin
    assert cands and max(cands) < margin  # none clears it
    goal = solver.display_surface(1, q0, human)
    assert goal.success
    got = solver.sweep_clearance(goal.q, solver.head_sweep(anchor))
    assert got == pytest.approx(max(cands), abs=1e-6)
    assert "none clears it" in goal.reason
    old = GoalSolver(robot, config=GoalConfig(head_sweep=False)).display_surface(1, q0, human)
    assert got > solver.sweep_clearance(old.q, solver.head_sweep(anchor)) + 0.2


def test_default_worker_goal_moves_at_most_one_step(robot):
    """The default 1.75 m worker at the 0.95 m bench, leaning to the outer blocks: the goal is
    clear of the sweep and at most one backoff step (5 cm) farther back than without it."""
    human, anchor = _worker(1.75, 0.95)
    solver = GoalSolver(robot)
    q0 = solver.home().q
    a = solver.display_surface(1, q0, human)
    b = GoalSolver(robot, config=GoalConfig(head_sweep=False)).display_surface(1, q0, human)
    assert a.success and b.success
    step = solver.config.backoff_step
    assert b.backoff - 1e-9 <= a.backoff <= b.backoff + step + 1e-9
    assert solver.sweep_clearance(a.q, solver.head_sweep(anchor)) >= solver.config.clearance_margin
