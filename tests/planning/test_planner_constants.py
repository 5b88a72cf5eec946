"""The CFS planner's horizon/weight/robot constants are computed once a process and shared."""

from __future__ import annotations

import numpy as np
import pytest

from proact.errors import PlanningError
from proact.planning import cfs
from proact.planning.cfs import CFSConfig, CFSPlanner
from proact.planning.demo import crossing_scene


def _fresh(robot, config):  # type: ignore[no-untyped-def]
    """A planner whose constants are computed now (the process cache emptied first)."""
    cfs._CONSTANTS.clear()
    return CFSPlanner(robot, config)


def test_shared_constants_are_those_a_planner_computes() -> None:
    """A second planner of the same horizon, weights and robot gets the first one's arrays
    (the same objects, read-only but for R_inv), equal bit for bit to freshly computed
    ones, and plans bit for bit the same trajectory; another horizon gets its own."""
    sc = crossing_scene()
    cfg = CFSConfig(horizon=10)
    first = _fresh(sc.robot, cfg)
    again = CFSPlanner(sc.robot, cfg)
    assert again._R_inv is first._R_inv and again._M is first._M
    assert not again._M.flags.writeable and not again._GR_lim.flags.writeable
    cached = [again._M, again._R_inv, again._G_lim, again._lim_kind, again._GR_lim]
    fresh = _fresh(sc.robot, cfg)
    now = [fresh._M, fresh._R_inv, fresh._G_lim, fresh._lim_kind, fresh._GR_lim]
    for a, b in zip(cached, now, strict=True):
        assert a is not b and np.array_equal(a, b)
    prob = again.problem(sc.q_start, None, sc.q_goal, sc.obstacles)
    got, want = again.plan(prob), fresh.plan(prob)
    assert np.array_equal(got.trajectory, want.trajectory) and got.iterations == want.iterations
    other = CFSPlanner(sc.robot, CFSConfig(horizon=12))
    assert other._R_inv.shape == (12 * sc.robot.dof, 12 * sc.robot.dof)


def test_bad_weights_raise_at_every_construction() -> None:
    """A cost Hessian that is not positive definite is refused each time (never cached)."""
    sc = crossing_scene()
    # only the last step weighted, no regularization: H is singular
    bad = CFSConfig(horizon=5, w_goal=0.0, w_velocity=0.0, w_acceleration=0.0, regularization=0.0)
    for _ in range(2):
        with pytest.raises(PlanningError, match="positive definite"):
            CFSPlanner(sc.robot, bad)
