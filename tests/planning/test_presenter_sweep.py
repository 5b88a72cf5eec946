"""The presenter re-solves a goal that lies inside the head sweep of where the worker stands,
or that was solved before the worker was seen for a worker standing elsewhere."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from proact.geometry import Capsules
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.planning.demo import upright_worker_keypoints
from proact.planning.goals import GoalConfig, WorkerAnchor
from proact.planning.presenter import Presenter

DT = 0.03


@dataclass
class G:
    q: np.ndarray
    success: bool


@dataclass
class SweepGoals:
    """Goals whose first solution lies inside the sweep (clearance -0.1 m), later ones not."""

    config: GoalConfig = field(default_factory=GoalConfig)
    anchors: list[WorkerAnchor | None] = field(default_factory=list)

    def display_surface(self, surface, q_current, human, anchor=None, min_backoff=0.0):
        self.anchors.append(anchor)
        return G(np.full(7, float(len(self.anchors))), True)

    def head_sweep(self, anchor: WorkerAnchor) -> Capsules:
        return Capsules(np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.1]))

    def sweep_clearance(self, q, sweep) -> float:
        return -0.1 if q[0] == 1.0 else 0.5


def test_first_goal_inside_the_sweep_is_solved_again_once():
    """The first goal is solved before the worker is seen (nominal anchor); once the stance is
    known and the goal is inside its sweep, the presenter solves it again, with the stance;
    the new goal is clear, so it is kept (no solving every tick)."""
    goals = SweepGoals()
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    human = HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=1.5)))
    shown = p.update(0.0, 1, np.zeros(7), human, new_estimate=False)
    assert shown.solved and goals.anchors == [None]
    resolved = []
    for k in range(1, 40):
        shown = p.update(k * DT, None, np.zeros(7), human, new_estimate=True)
        resolved.append(shown.solved)
    assert sum(resolved) == 1 and resolved[0]
    assert len(goals.anchors) == 2 and goals.anchors[1] is not None
    assert shown.surface == 1


def _nominal_for(human: HumanEstimate) -> GoalConfig:
    """A goal config whose nominal worker stands where `human` stands (the same stance bin)."""
    a = WorkerAnchor.from_estimate(human, GoalConfig())
    return GoalConfig(
        nominal_hip=(float(a.hip[0]), float(a.hip[1]), float(a.hip[2])),
        nominal_shoulder_height=a.shoulder_height,
    )


def test_goal_clear_of_the_sweep_is_kept():
    """A first goal outside the sweep, for a worker who stands where the nominal one does, is
    never solved again."""
    human = HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=1.5)))
    goals = SweepGoals(config=_nominal_for(human))
    goals.anchors.append(None)  # the first solution is then q = 2 (clear)
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    p.update(0.0, 1, np.zeros(7), human, new_estimate=False)
    solved = [p.update(k * DT, None, np.zeros(7), human, True).solved for k in range(1, 40)]
    assert not any(solved)


def test_goal_solved_before_the_worker_was_seen_is_solved_again_for_another_stance():
    """A first goal solved for the nominal worker (nobody seen yet), clear of the sweep, is
    solved once more when the worker seen stands in another bin (here 0.18 m closer than the
    nominal one), with the seen stance; then kept."""
    human = HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=1.5)))
    far = HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=1.32)))
    goals = SweepGoals(config=_nominal_for(human))
    goals.anchors.append(None)  # every solution clear of the sweep
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    p.update(0.0, 1, np.zeros(7), far, new_estimate=False)
    solved = [p.update(k * DT, None, np.zeros(7), far, True).solved for k in range(1, 40)]
    assert sum(solved) == 1 and solved[0]
    assert goals.anchors[-1] is not None and abs(float(goals.anchors[-1].hip[0]) - 1.32) < 0.06


def test_a_goal_solved_for_the_seen_worker_is_not_solved_again_when_the_stance_moves():
    """Once solved for a seen stance, a goal clear of the sweep stays when the worker steps to
    another bin (no chasing the stance)."""
    near = HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=1.5)))
    far = HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=1.32)))
    goals = SweepGoals(config=_nominal_for(near))
    goals.anchors.append(None)
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    for k in range(10):
        p.update(k * DT, None, np.zeros(7), far, True)  # seen before the first goal
    assert p.update(10 * DT, 1, np.zeros(7), far, True).solved
    solved = [p.update(k * DT, None, np.zeros(7), near, True).solved for k in range(11, 400)]
    assert not any(solved)
