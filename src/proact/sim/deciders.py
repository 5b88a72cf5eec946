"""The deciders: what the robot shows, from what the system knows this tick.

A decider maps one frozen `DecisionInputs` (the intention probabilities held by the system,
the tracked task state, the worker's last command, whether the probabilities are new this
tick, the block seen in the worker's hand) to a `Decision`: the surface to display (None:
keep the current goal) and whether an alert is up. It never sees the ground truth; the
oracle differs from the proactive system only in what its intention stage delivers
(`proact.sim.system.OracleIntention`) and in its hysteresis settings.

- `BaselineDecider` (the paper's baseline): the robot only moves when the worker commands a
  surface (a `command` event); it never predicts.
- `ProactiveDecider` (ours): the collaboration policy (`proact.policy.CollaborationPolicy`,
  the paper's f0/f1 with hysteresis; the shipped scenario thresholds each goal's summed
  probability, `PolicyConfig.aggregate`) on the predicted intention and the tracked task state;
  it steps the policy once per new intention frame. Once a block is seen leaving the table
  (`proact.perception.HeldBlockTracker`) and until it is inserted, the policy is fed that
  block as the intention: the block in hand says more than the wrist's motion while carrying it.
  With a `proact.memory.WorkerMemory` of the worker's earlier trials (the scenario's
  `memory`), the policy anticipates from the learned surface-order habit and times its
  pre-positioning with the learned slack; without one (or an empty one) it is unchanged.
  Two switches of its `PolicyConfig` take parts away for the ablation study
  (`proact.experiments.ablation`): `intention="other"` feeds the constant class 0 instead of
  the predicted probabilities, `held_block=False` drops the held-block override.
- `OracleDecider`: the same policy adopting a goal at the first frame (k = 1, threshold 0.5);
  fed the worker's true intention every control tick, it bounds what any intention predictor
  can give.
- `ScriptedDecider`: a fixed schedule of surfaces (to replay recorded motion against a robot).

The goal choice continues in `proact.planning.Presenter` (when to solve, how far back) and
`proact.planning.GoalSolver` (the joint goal); every safety controller plugs in behind any
decider (`proact.sim.system.System`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from proact.container import container_turn_cost
from proact.memory import WorkerMemory
from proact.policy import CollaborationPolicy, DisplaySurface, PolicyConfig
from proact.task import TaskGraph, TaskState

__all__ = [
    "BaselineDecider",
    "Decider",
    "Decision",
    "DecisionInputs",
    "OracleDecider",
    "ProactiveDecider",
    "ScriptedDecider",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DecisionInputs:
    """What a decider may know at one control tick (and nothing else).

    `probs` (13,): intention class probabilities held by the system (0 other, i reaching
    block i); `task_state`: the tracked task progress; `command`: the surface the worker last
    commanded (None: never); `new_frame`: `probs` were updated this tick; `held`: the block
    seen leaving the table and not inserted yet (None: none).
    """

    probs: FloatArray
    task_state: TaskState
    command: int | None = None
    new_frame: bool = False
    held: int | None = None


@dataclass(frozen=True)
class Decision:
    """`goal_surface` (1..4) to display (None: keep the current goal); `alert` is up this tick."""

    goal_surface: int | None = None
    alert: bool = False


class Decider(Protocol):
    """Chooses the surface the robot shows, once per control tick."""

    def decide(self, inputs: DecisionInputs) -> Decision: ...


@dataclass
class BaselineDecider:
    """The robot waits for the worker's commands: it shows the surface last commanded."""

    def decide(self, inputs: DecisionInputs) -> Decision:
        return Decision(goal_surface=inputs.command)


def _surface(target: DisplaySurface | None) -> int | None:
    if target is None:
        return None
    return int(target.surface)


@dataclass
class ProactiveDecider:
    """The collaboration policy on the predicted intention and the tracked task state.

    Steps the policy on new frames only; between them the last decision is held. The
    config's input switches (`PolicyConfig.intention`, `PolicyConfig.held_block`) choose what
    the policy is fed: the predicted probabilities or the constant class 0, with or without
    the block in hand as a one-hot override.
    """

    graph: TaskGraph
    config: PolicyConfig = field(default_factory=PolicyConfig)
    # what the robot remembers of this worker from earlier trials (None or empty: nothing,
    # the policy acts as without one): its surface-order habit and grasp-to-insert slack
    memory: WorkerMemory | None = None
    _policy: CollaborationPolicy | None = None
    _last: Decision = field(default_factory=Decision)

    def __post_init__(self) -> None:
        mem = self.memory
        if mem is None or mem.empty:
            self._policy = CollaborationPolicy(
                self.graph, self.config, turn_cost=container_turn_cost
            )
            return
        self._policy = CollaborationPolicy(
            self.graph,
            self.config,
            habits=mem.habits(self.config.habit_prior),
            turn_cost=container_turn_cost,
            slack=mem.slack(),
        )

    def decide(self, inputs: DecisionInputs) -> Decision:
        assert self._policy is not None
        if inputs.new_frame:
            probs = inputs.probs
            if self.config.intention == "other":  # ablation: no intention stage, class 0
                probs = np.eye(len(probs))[0]
            if self.config.held_block and inputs.held is not None:
                # The block in the worker's hand (seen leaving the table) is what it is after.
                probs = np.eye(len(probs))[inputs.held]
            d = self._policy.step_proba(probs, inputs.task_state)
            self._last = Decision(_surface(d.target), d.alert is not None)
        return self._last


@dataclass
class ScriptedDecider:
    """A robot doing its task on a fixed schedule: show `surface` from `time` [s] on, cycled.

    Used to replay recorded (or scripted) human motion, which has no task events, against a
    moving robot. Its clock advances by the control period each tick; inputs are ignored.
    """

    script: list[tuple[float, int]]
    period: float  # [s] the schedule repeats after this
    control_dt: float  # [s]
    _t: float = 0.0

    def decide(self, inputs: DecisionInputs) -> Decision:
        period = self.script[-1][0] + (
            self.script[-1][0] - self.script[-2][0] if len(self.script) > 1 else 1.0
        )
        tau = self._t % period
        self._t += self.control_dt
        surface = self.script[0][1]
        for t0, s in self.script:
            if tau >= t0:
                surface = s
        return Decision(goal_surface=surface)


def OracleDecider(
    graph: TaskGraph, config: PolicyConfig | None = None, memory: WorkerMemory | None = None
) -> ProactiveDecider:
    """The policy adopting a goal at once (k = 1): the oracle's decider.

    `config` (e.g. the proactive system's) gives the other settings (anticipation); its
    threshold and k are replaced by 0.5 and 1 (for turns too). The oracle system feeds it the
    true intention every control tick (`proact.sim.system.OracleIntention`). `memory`: as the
    proactive decider's."""
    base = config if config is not None else PolicyConfig()
    changes = {"threshold": 0.5, "k": 1, "display_threshold": None, "display_k": None}
    return ProactiveDecider(graph, base.with_changes(changes), memory)
