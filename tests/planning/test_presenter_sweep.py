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


@dataclass
class InsideGoals:
    """Goals always inside the head sweep (every stance change could re-solve them); solving
    fails from the `fail_from`-th solution on."""

    config: GoalConfig = field(default_factory=GoalConfig)
    anchors: list[WorkerAnchor | None] = field(default_factory=list)
    fail_from: int = 10**6

    def display_surface(self, surface, q_current, human, anchor=None, min_backoff=0.0):
        self.anchors.append(anchor)
        return G(np.full(7, float(len(self.anchors))), len(self.anchors) < self.fail_from)

    def head_sweep(self, anchor: WorkerAnchor) -> Capsules:
        return Capsules(np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.1]))

    def sweep_clearance(self, q, sweep) -> float:
        return -0.1


def _worker(hip_x: float) -> HumanEstimate:
    return HumanEstimate.exact(BodyModel().capsules(upright_worker_keypoints(hip_x=hip_x)))


def _stand(p: Presenter, human: HumanEstimate, t0: float, seconds: float) -> tuple[float, int]:
    """`seconds` of ticks with `human` from `t0`: (the next tick's time, goals solved)."""
    n = round(seconds / DT)
    solved = sum(p.update(t0 + k * DT, None, np.zeros(7), human, True).solved for k in range(n))
    return t0 + n * DT, solved


def test_a_stance_on_a_bin_edge_does_not_re_solve_at_every_flip():
    """A worker whose stance sits on a cache-bin edge (mid-hip 1.515 <-> 1.535 m: bins 30 and
    31 of 0.05 m) flips between two bins; the goal, inside the sweep of both, is solved once
    for the seen stance and then kept: the stance moved 2 cm, less than `resolve_shift`. A
    step of 10 cm re-solves it (once or twice: the stance is a 10 s running median)."""
    a, b = _worker(1.515), _worker(1.535)
    cfg = GoalConfig()
    assert WorkerAnchor.from_estimate(a, cfg).key(cfg.cache_bin) != WorkerAnchor.from_estimate(
        b, cfg
    ).key(cfg.cache_bin)
    goals = InsideGoals(config=_nominal_for(a))
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    t, _ = _stand(p, a, 0.0, 3.0)
    assert p.update(t, 1, np.zeros(7), a, True).solved
    t, flips = t + DT, 0
    for k in range(6):  # the stance changes bin every 3 s
        t, n = _stand(p, b if k % 2 == 0 else a, t, 3.0)
        flips += n
    assert flips == 0
    t, n = _stand(p, _worker(1.635), t, 8.0)  # past the 10 s median's half
    assert 1 <= n <= 2  # the median passes through the mean of the two stances on its way


def test_a_stance_on_a_bin_edge_re_solves_at_every_flip_without_the_shift():
    """The same worker with `resolve_shift` 0 (the previous rule): every flip re-solves, which
    is what the shift prevents (this test shows the other test can fail)."""
    a, b = _worker(1.515), _worker(1.535)
    goals = InsideGoals(config=_nominal_for(a).model_copy(update={"resolve_shift": 0.0}))
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    t, _ = _stand(p, a, 0.0, 3.0)
    p.update(t, 1, np.zeros(7), a, True)
    t, flips = t + DT, 0
    for k in range(6):
        t, n = _stand(p, b if k % 2 == 0 else a, t, 3.0)
        flips += n
    assert flips >= 3  # the median follows each 3 s stay with a lag


def test_a_failed_re_solve_for_a_moved_stance_keeps_the_goal():
    """When the goal for the worker's new stance cannot be solved, the goal that works is kept:
    nothing new is sent, and it is not retried every `goal_retry` while the stance stays; a new
    surface is still solved."""
    a = _worker(1.5)
    goals = InsideGoals(config=_nominal_for(a), fail_from=2)
    p = Presenter(goals, DT)  # type: ignore[arg-type]
    t, _ = _stand(p, a, 0.0, 3.0)
    first = p.update(t, 1, np.zeros(7), a, True)
    assert first.solved and first.goal is not None
    t, _ = t + DT, None
    shown = [p.update(t + k * DT, None, np.zeros(7), _worker(1.62), True) for k in range(300)]
    solved = [s for s in shown if s.solved]
    assert 1 <= len(solved) <= 2  # the median moves 1.5 -> 1.56 -> 1.62
    assert all(s.goal is None and s.surface == 1 for s in solved)
    assert len(goals.anchors) == 1 + len(solved)  # no retries every goal_retry
    t, n = _stand(p, _worker(1.62), t + 300 * DT, 6.0)
    assert n == 0
    assert p.update(t, 2, np.zeros(7), _worker(1.62), True).solved
