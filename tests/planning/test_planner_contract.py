"""The planner contract (`proact.sim.system.Planner`), checked for every implementation.

A planner is told the robot state, the goal (or None: keep the current one) and the human
estimate once per control tick (`update(t, q, dq, goal, human)`) and serves the joint
reference `reference(t) -> (q_ref, dq_ref, ddq_ref)`. Each implementation the system can be
built with (`Replanner` over `CFSPlanner`, and `InterpolationPlanner`) passes the same checks:
the reference holds the state while there is no goal; it reaches a goal at rest within the
position and velocity limits; it is finite and deterministic; an invalid human estimate or
one with no parts is planned around, not an error; asking before the first update is one.

The rollouts follow the system's protocol (`System.tick`): the goal is given once, then None;
the reference is read one control tick ahead and tracked perfectly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from proact.geometry import Capsules
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.planning import CFSPlanner, Replanner
from proact.planning.demo import crossing_scene, upright_worker_keypoints
from proact.robot.model import Robot
from proact.sim.interpolate import InterpolationPlanner
from proact.sim.system import Planner

SCENE = crossing_scene(0.3, swing=0.6, fixtures=False)
ROBOT = SCENE.robot
DT = 0.05  # [s] control tick of the rollouts
TICKS = 160  # 8 s: every planner reaches the scene's goal well within it

PLANNERS: dict[str, Callable[[Robot], Planner]] = {
    "replanner-cfs": lambda robot: Replanner(CFSPlanner(robot)),
    "interpolation": lambda robot: InterpolationPlanner(robot),
}
HUMANS: dict[str, Callable[[], HumanEstimate]] = {
    "upright worker": lambda: HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints())),
    "invalid": lambda: HumanEstimate.none(),
    "no parts": lambda: HumanEstimate.exact(Capsules.empty()),
}
# The CFS plan limits the speed of its knots' finite differences; the C2 cubic spline the
# Replanner draws through them overshoots v_max between knots by up to 2.5 % (measured).
V_SLACK = 1.05


def _rollout(
    name: str, human: HumanEstimate, dq0: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_ref, dq_ref, ddq_ref) (TICKS, dof) of a rollout from the scene's start to its goal."""
    planner = PLANNERS[name](ROBOT)
    q, dq = SCENE.q_start.copy(), np.full(ROBOT.dof, dq0)
    out = []
    for k in range(TICKS):
        t = k * DT
        planner.update(t, q, dq, SCENE.q_goal if k == 0 else None, human)
        q, dq, ddq = planner.reference(t + DT)
        out.append((q, dq, ddq))
    if isinstance(planner, Replanner):
        planner.close()
    return tuple(np.array(x) for x in zip(*out, strict=True))  # type: ignore[return-value]


@pytest.mark.parametrize("name", PLANNERS)
def test_without_a_goal_the_reference_holds_the_state(name):
    """Updates without a goal give the measured position at rest, at every later time."""
    planner = PLANNERS[name](ROBOT)
    q = SCENE.q_start + 0.01
    for k in range(5):
        planner.update(1.0 + k * DT, q, np.full(ROBOT.dof, 0.2), None, HUMANS["upright worker"]())
        for t in (1.0 + k * DT, 1.0 + (k + 1) * DT, 30.0):
            q_ref, dq_ref, ddq_ref = planner.reference(t)
            np.testing.assert_array_equal(q_ref, q)
            np.testing.assert_array_equal(dq_ref, np.zeros(ROBOT.dof))
            np.testing.assert_array_equal(ddq_ref, np.zeros(ROBOT.dof))


@pytest.mark.parametrize("human", HUMANS)
@pytest.mark.parametrize("name", PLANNERS)
def test_reference_reaches_the_goal_at_rest_within_the_limits(name, human):
    """Whatever the human estimate (a worker, invalid, no parts): the reference stays inside
    [q_min, q_max] and |dq| <= v_max (to the spline's overshoot), and ends at the goal
    (within the replanner's goal tolerance, 1e-3 rad) at rest."""
    Q, dQ, _ = _rollout(name, HUMANS[human](), dq0=0.2)
    b = ROBOT.bounded
    assert np.all(Q[:, b] >= ROBOT.q_min[b]) and np.all(Q[:, b] <= ROBOT.q_max[b])
    assert np.all(np.abs(dQ) <= V_SLACK * ROBOT.v_max)
    assert np.max(np.abs(ROBOT.wrap(Q[-1] - SCENE.q_goal))) < 1e-3
    np.testing.assert_array_equal(dQ[-1], np.zeros(ROBOT.dof))
    assert np.max(np.abs(dQ)) > 0.3 * np.max(ROBOT.v_max)  # it did move


@pytest.mark.parametrize("name", PLANNERS)
def test_reference_is_finite_and_deterministic(name):
    """Two planners fed the same ticks give the same references, bit for bit, all finite;
    so do queries far before and after the ticks."""
    runs = [_rollout(name, HUMANS["upright worker"]()) for _ in range(2)]
    for a, b in zip(*runs, strict=True):
        assert np.isfinite(a).all()
        np.testing.assert_array_equal(a, b)
    planner = PLANNERS[name](ROBOT)
    planner.update(2.0, SCENE.q_start, np.zeros(ROBOT.dof), SCENE.q_goal, HUMANS["invalid"]())
    for t in (-10.0, 0.0, 2.0, 2.01, 1e4):
        assert all(np.isfinite(x).all() for x in planner.reference(t))


@pytest.mark.parametrize("name", PLANNERS)
def test_reference_before_the_first_update_is_an_error(name):
    """There is no state to hold before the first update: RuntimeError, not a made-up pose."""
    with pytest.raises(RuntimeError, match="update"):
        PLANNERS[name](ROBOT).reference(0.0)
