"""The fail-safe stage alone (`proact.control.failsafe`) and how plain SSA consumes stale
estimates (`proact.control.base.stale_inflated`, `SafetyFilter.safety_view`)."""

from __future__ import annotations

import math

import numpy as np

from proact.container import robot_with_container
from proact.control import SSA, RobotState, RobustSSA, SSAConfig
from proact.control.base import stale_inflated
from proact.control.failsafe import FailSafe, FailSafeConfig, FailSafeMode, retreat_pose
from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec

ROBOT = robot_with_container()
HOME = np.array([0.8, 0.3, 0.0, 1.8, 0.0, 1.0, 0.0])[: ROBOT.dof]


def _est(
    x: float, y: float, *, lost: bool, bound: float = 0.05, age: float = 0.05
) -> HumanEstimate:
    a = np.array([[x, y, 0.5]])
    b = np.array([[x, y, 0.0]])
    return HumanEstimate(
        Capsules(a, b, np.array([0.15]), ("torso",)),
        np.zeros((1, 3)),
        np.zeros((1, 3)),
        np.array([bound]),
        np.zeros(1),
        True,
        0.0,
        age,
        lost=lost,
    )


def _arm_bearing(q: np.ndarray) -> float:
    kin = ROBOT.capsule_kinematics(q)
    pts = np.concatenate([kin.a, kin.b])
    far = pts[int(np.argmax(np.hypot(pts[:, 0], pts[:, 1])))]
    return math.atan2(far[1], far[0])


def test_retreat_pose_points_away_from_the_worker() -> None:
    """The retreat pose's arm direction is opposite the worker's bearing."""
    for bearing in (0.0, 0.7, -2.0):
        q = retreat_pose(ROBOT, HOME, bearing)
        gap = (_arm_bearing(q) - bearing) % (2 * math.pi)
        assert abs(gap - math.pi) < 1e-4


def test_modes_unseen_normal_retreat_hold_confirm_normal() -> None:
    """Nothing seen: UNSEEN (no goal); seen: NORMAL; lost: RETREAT to the retreat pose, HOLD
    at its end; re-acquired: CONFIRM, NORMAL only after confirm_time without a break."""
    fs = FailSafe(ROBOT, HOME, FailSafeConfig(confirm_time=0.3))
    st = RobotState(HOME, np.zeros(ROBOT.dof), 0.0)
    assert fs.update(0.0, HumanEstimate.none(), st) is None and fs.mode == FailSafeMode.UNSEEN
    assert fs.update(0.1, _est(1.2, 0.0, lost=False), st) is None
    assert fs.mode == FailSafeMode.NORMAL
    goal = fs.update(0.2, _est(1.2, 0.0, lost=True), st)
    assert goal is not None and fs.mode == FailSafeMode.RETREAT
    assert abs(((_arm_bearing(goal) - 0.0) % (2 * math.pi)) - math.pi) < 1e-4
    fs.update(100.0, _est(1.2, 0.0, lost=True), st)
    assert fs.mode == FailSafeMode.HOLD
    np.testing.assert_allclose(fs.reference(100.0)[0], goal)
    fs.update(100.1, _est(1.2, 0.0, lost=False), st)
    assert fs.mode == FailSafeMode.CONFIRM
    fs.update(100.2, _est(1.2, 0.0, lost=True), st)  # a break: confirmation starts over
    fs.update(100.3, _est(1.2, 0.0, lost=False), st)
    fs.update(100.5, _est(1.2, 0.0, lost=False), st)
    assert fs.mode == FailSafeMode.CONFIRM
    assert fs.update(100.65, _est(1.2, 0.0, lost=False), st) is None
    assert fs.mode == FailSafeMode.NORMAL
    assert fs.retreats == 1


def test_stale_inflated_grows_by_the_excess_and_the_whole_bound_when_lost() -> None:
    """radius + pos_bound is kept; the radius takes the part above the fresh level (all of
    it when lost), at most the cap; nothing above the level: the same object."""
    e = _est(1.0, 0.0, lost=False, bound=0.3)
    v = stale_inflated(e, 0.1)
    np.testing.assert_allclose(v.capsules.radius, [0.15 + 0.2])
    np.testing.assert_allclose(v.pos_bound, [0.1])
    lost = stale_inflated(_est(1.0, 0.0, lost=True, bound=0.3), 0.1, cap=0.25)
    np.testing.assert_allclose(lost.capsules.radius, [0.15 + 0.25])
    fresh = _est(1.0, 0.0, lost=False, bound=0.05)
    assert stale_inflated(fresh, 0.1) is fresh


def test_plain_ssa_inflates_only_stale_data_robust_ssa_never() -> None:
    """Plain SSA: fresh data (age <= fresh_age) as given; stale data inflated. Robust SSA:
    the safety balls with the bounds untouched (its rows cover them)."""
    spec = SafetySpec.default()
    ssa = SSA(ROBOT, spec, SSAConfig(fresh_age=0.15, fresh_bound=0.1))
    fresh = _est(1.0, 0.0, lost=False, bound=0.3, age=0.05)
    assert ssa.safety_view(fresh) is fresh
    stale = ssa.safety_view(_est(1.0, 0.0, lost=False, bound=0.3, age=0.3))
    np.testing.assert_allclose(stale.capsules.radius, [0.35])
    robust = RobustSSA(ROBOT, spec)
    view = robust.safety_view(_est(1.0, 0.0, lost=True, bound=0.3, age=1.0))
    np.testing.assert_allclose(view.capsules.radius, [0.15])
    np.testing.assert_allclose(view.pos_bound, [0.3])


def test_robust_ssa_that_only_holds_inflates_stale_data_like_plain_ssa() -> None:
    """Robust SSA with the "hold" reading and no decrease rows of its bound layer (the
    scenario default) only stops the arm approaching a grown region; stale or lost data are
    then inflated as for plain SSA, so its nominal layer backs away (a lunge through a 1 s
    dropout came to 0.002 m before). Fresh data: the safety balls, untouched."""
    from proact.control import RobustSSAConfig

    spec = SafetySpec.default()
    cfg = RobustSSAConfig(
        unseen_speed="hold", hold_decrease=False, nominal_layer=True, v_h_max=2.0,
        fresh_age=0.15, fresh_bound=0.1,
    )  # fmt: skip
    robust = RobustSSA(ROBOT, spec, cfg)
    fresh = robust.safety_view(_est(1.0, 0.0, lost=False, bound=0.3, age=0.05))
    np.testing.assert_allclose(fresh.capsules.radius, [0.15])
    np.testing.assert_allclose(fresh.pos_bound, [0.3])
    stale = robust.safety_view(_est(1.0, 0.0, lost=False, bound=0.3, age=0.3))
    np.testing.assert_allclose(stale.capsules.radius, [0.35])  # grown by the excess 0.2
    np.testing.assert_allclose(stale.pos_bound, [0.1])  # radius + bound still cover
    lost = robust.safety_view(_est(1.0, 0.0, lost=True, bound=0.3, age=1.0))
    np.testing.assert_allclose(lost.capsules.radius, [0.45])
    decreasing = RobustSSA(ROBOT, spec, cfg.model_copy(update={"hold_decrease": True}))
    kept = decreasing.safety_view(_est(1.0, 0.0, lost=True, bound=0.3, age=1.0))
    np.testing.assert_allclose(kept.capsules.radius, [0.15])
