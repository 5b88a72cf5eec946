"""Shared control helpers: the spec split of a human estimate, braking, counters."""

from __future__ import annotations

import numpy as np

from proact.control.base import (
    FilterInfo,
    FilterStats,
    braking_control,
    human_columns,
    split_human,
)
from proact.geometry import Capsules
from proact.human.body import PARTS
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import PartRule, SafetySpec
from tests.control.scenes import container_robot, estimate, worker_keypoints

ROBOT = container_robot()


def test_split_follows_the_spec_and_its_mirror() -> None:
    """Right-handed spec: r_forearm and r_hand allowed (with ISO caps), the rest avoided;
    the mirrored spec swaps sides."""
    human = estimate(worker_keypoints(1.2))
    split = split_human(SafetySpec.default(), human)
    assert set(split.allowed.names or ()) == {"r_forearm", "r_hand"}
    assert set(split.avoided.names or ()) == set(PARTS) - {"r_forearm", "r_hand"}
    assert np.isfinite(split.allowed_speed_cap).all()
    np.testing.assert_allclose(split.d_min, 0.35)
    left = split_human(SafetySpec.default("left"), human)
    assert set(left.allowed.names or ()) == {"l_forearm", "l_hand"}


def test_per_part_d_min_and_unnamed_capsules() -> None:
    """d_min comes per part from the spec; unnamed capsules are avoided with the largest d_min."""
    rules = dict(SafetySpec.default().rules)
    rules["head"] = PartRule(avoid=True, d_min=0.5)
    spec = SafetySpec(rules=rules)
    cols = human_columns(spec, ("torso", "head", "r_hand"), 3)
    assert cols.avoid.tolist() == [0, 1] and cols.allow.tolist() == [2]
    np.testing.assert_allclose(cols.d_min, [0.35, 0.5])
    unnamed = human_columns(spec, None, 2)
    assert unnamed.avoid.tolist() == [0, 1] and unnamed.allow.size == 0
    np.testing.assert_allclose(unnamed.d_min, 0.5)
    sphere = Capsules(np.zeros((1, 3)), np.zeros((1, 3)), [0.1])
    assert len(split_human(spec, HumanEstimate.exact(sphere)).avoided) == 1


def test_braking_never_reverses_a_joint() -> None:
    """Braking decelerates each joint toward rest within a_max and does not overshoot zero."""
    dq = np.array([1.0, -1.0, 0.001, 0.0, 0.5, -0.002, 2.0])
    dt = 0.01
    u = braking_control(ROBOT, dq, dt)
    assert (np.abs(u) <= ROBOT.a_max).all()
    after = dq + u * dt
    assert (after * dq >= -1e-15).all() and (np.abs(after) <= np.abs(dq)).all()


def test_stats_count_each_status() -> None:
    stats = FilterStats()
    for status in ("idle", "active", "infeasible", "degenerate", "no_human", "braking", "active"):
        stats.count(FilterInfo(status, modified=status != "idle"))
    assert (stats.ticks, stats.active, stats.infeasible, stats.degenerate) == (7, 2, 1, 1)
    assert (stats.no_human, stats.braking, stats.modified) == (1, 1, 6)
