"""System.tick wiring through its stages: the leaning-worker adaptation of the presentation
(GoalConfig.conflict_*, in proact.planning.Presenter) and the retry of an unsolvable goal."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from proact.container import robot_with_container as container_robot
from proact.control import FilterInfo, PDTracker, RobotState, TrackingConfig
from proact.human.estimate import HumanEstimate
from proact.planning import GoalConfig, Presenter
from proact.sim.deciders import Decision, DecisionInputs
from proact.sim.system import ExactPerception, SensorFrame, System
from proact.task import ProgressTracker, container_task

DT = 0.03


@dataclass
class FakeRobot:
    dof: int
    t: float = 0.0

    def read(self) -> RobotState:
        return RobotState(np.zeros(self.dof), np.zeros(self.dof), self.t)

    def command(self, u: np.ndarray) -> None:
        self.t += DT


class FakeSensor:
    def read(self, t: float) -> SensorFrame:
        return SensorFrame(t)


@dataclass
class ShowOne:
    def decide(self, inputs: DecisionInputs) -> Decision:
        return Decision(goal_surface=1)


@dataclass
class RecordingGoals:
    config: GoalConfig = field(default_factory=GoalConfig)
    calls: list[tuple[int, float]] = field(default_factory=list)
    fail_first: int = 0  # the first calls find no configuration with clearance

    def display_surface(self, surface, q_current, human, anchor=None, min_backoff=0.0):
        self.calls.append((surface, min_backoff))

        @dataclass
        class G:
            q: np.ndarray
            success: bool

        ok = len(self.calls) > self.fail_first
        return G(np.full(len(q_current), 0.1 * len(self.calls)), ok)


@dataclass
class HoldPlanner:
    q: np.ndarray | None = None
    goals: list[np.ndarray] = field(default_factory=list)

    def update(self, t, q, dq, goal, human) -> None:
        self.q = np.asarray(q)
        if goal is not None:
            self.goals.append(np.asarray(goal))

    def reference(self, t):
        assert self.q is not None
        z = np.zeros_like(self.q)
        return self.q, z, z


@dataclass
class Filter:
    """Modifies the command on the ticks `active(t)` says."""

    active: object

    def filter(self, state: RobotState, human: HumanEstimate, u_nom, dt):
        on = bool(self.active(state.t))  # type: ignore[operator]
        u = u_nom + (1.0 if on else 0.0)
        return u, FilterInfo("active" if on else "idle", modified=on)


def _system(
    active, config: GoalConfig | None = None, fail_first: int = 0
) -> tuple[System, RecordingGoals]:
    robot = container_robot()
    goals = RecordingGoals(config or GoalConfig(), fail_first=fail_first)
    system = System(
        perception=ExactPerception(),
        intention=None,
        decider=ShowOne(),
        presenter=Presenter(goals, DT),  # type: ignore[arg-type]
        planner=HoldPlanner(),
        tracker=PDTracker(robot, TrackingConfig(rate=1.0 / DT)),
        safety=Filter(active),  # type: ignore[arg-type]
        progress=ProgressTracker(container_task()),
        control_dt=DT,
        perception_every=1,
        intention_every=3,
    )
    return system, goals


def _run(system: System, seconds: float) -> None:
    robot, sensor = FakeRobot(container_robot().dof), FakeSensor()
    for _ in range(round(seconds / DT)):
        system.tick(robot, sensor)


def test_a_fight_at_the_goal_presents_farther_step_by_step_up_to_the_cap() -> None:
    """The filter changing every command at the goal: after each conflict window the same
    surface is re-solved one backoff step farther, until max_backoff; never before."""
    cfg = GoalConfig()
    system, goals = _system(lambda t: True, cfg)
    _run(system, 0.5 * cfg.conflict_window)
    assert goals.calls == [(1, 0.0)]  # the first goal only
    _run(system, 20.0)
    backoffs = [b for _, b in goals.calls]
    n_steps = round(cfg.max_backoff / cfg.backoff_step)
    assert len(goals.calls) == 1 + n_steps
    np.testing.assert_allclose(np.diff(backoffs), cfg.backoff_step)
    assert system.backoff == pytest.approx(cfg.max_backoff)
    assert all(s == 1 for s, _ in goals.calls)


def test_brief_or_sparse_filter_activity_keeps_the_presentation() -> None:
    """A reach past the container (0.8 s of activity: not in every quarter of the window) or
    scattered corrections (one tick in ten, below conflict_fraction) keep the presentation."""
    system, goals = _system(lambda t: 2.0 <= t < 2.8)
    _run(system, 10.0)
    system2, goals2 = _system(lambda t: round(t / DT) % 10 == 0)
    _run(system2, 10.0)
    assert goals.calls == [(1, 0.0)] and goals2.calls == [(1, 0.0)]
    assert system.backoff == 0.0 and system2.backoff == 0.0


def test_a_goal_that_cannot_be_solved_is_retried_and_not_sent() -> None:
    """Regression (safety_touch never finished): a display goal with no configuration that has
    clearance (a hand reaching into the way) was sent anyway as a best-effort configuration
    that shows no surface, and nothing ever solved it again. Now the planner keeps its goal
    and the system solves again every goal_retry seconds until it succeeds."""
    system, goals = _system(lambda t: False, fail_first=3)
    planner = system.planner
    assert isinstance(planner, HoldPlanner)
    _run(system, 0.4)
    assert len(goals.calls) == 1 and planner.goals == []
    _run(system, 2.0)
    assert len(goals.calls) == 4  # three failures 0.5 s apart, then the success
    assert len(planner.goals) == 1
    np.testing.assert_allclose(planner.goals[0], 0.4)
    _run(system, 3.0)
    assert len(goals.calls) == 4  # solved: no more attempts
