"""The three ways of deciding what the robot shows: baseline, proactive, oracle.

Each decider maps what the system knows this tick to a `Decision` (the surface to display,
or keep the current goal; and whether an alert is up):

- `BaselineDecider` (the paper's baseline): the robot only moves when the worker commands a
  surface (a `command` event); it never predicts.
- `ProactiveDecider` (ours): the collaboration policy (`proact.policy.CollaborationPolicy`,
  the paper's f0/f1 with hysteresis) on the predicted intention and the tracked task state;
  it steps the policy once per new intention frame. Once a block is seen leaving the table
  (object perception) and until it is inserted, the policy is fed that block as the
  intention: the block in hand says more than the wrist's motion while carrying it.
- `OracleDecider`: the same policy fed the worker's true intention every control tick and
  adopting a goal at the first frame (k = 1): it bounds what any intention predictor can give.

Every safety controller plugs in behind any of them (`proact.sim.system.System`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from proact.container import container_turn_cost
from proact.policy import CollaborationPolicy, DisplaySurface, PolicyConfig
from proact.task import TaskGraph, TaskState

__all__ = [
    "BaselineDecider",
    "Decider",
    "Decision",
    "OracleDecider",
    "ProactiveDecider",
    "ScriptedDecider",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Decision:
    """`goal_surface` to display (None: keep the current goal); `alert` is up this tick."""

    goal_surface: int | None = None
    alert: bool = False


class Decider(Protocol):
    """Chooses the robot's goal each control tick."""

    #: the decider needs the true intention every control tick (the oracle)
    wants_truth_every_tick: bool

    def decide(
        self,
        *,
        probs: FloatArray,
        task_state: TaskState,
        command: int | None,
        new_frame: bool,
        held: int | None,
    ) -> Decision: ...


@dataclass
class BaselineDecider:
    """The robot waits for the worker's commands."""

    wants_truth_every_tick: bool = False

    def decide(
        self,
        *,
        probs: FloatArray,
        task_state: TaskState,
        command: int | None,
        new_frame: bool,
        held: int | None,
    ) -> Decision:
        del probs, task_state, new_frame, held
        return Decision(goal_surface=command)


def _surface(target: DisplaySurface | None) -> int | None:
    if target is None:
        return None
    return int(target.surface)


@dataclass
class ProactiveDecider:
    """The collaboration policy on the predicted intention and the tracked task state."""

    graph: TaskGraph
    config: PolicyConfig = field(default_factory=PolicyConfig)
    wants_truth_every_tick: bool = False
    _policy: CollaborationPolicy | None = None
    _last: Decision = field(default_factory=Decision)

    def __post_init__(self) -> None:
        self._policy = CollaborationPolicy(self.graph, self.config, turn_cost=container_turn_cost)

    def decide(
        self,
        *,
        probs: FloatArray,
        task_state: TaskState,
        command: int | None,
        new_frame: bool,
        held: int | None,
    ) -> Decision:
        del command
        assert self._policy is not None
        if new_frame:
            if held is not None:
                # The block in the worker's hand (seen leaving the table) is what it is after.
                probs = np.eye(len(probs))[held]
            d = self._policy.step_proba(probs, task_state)
            self._last = Decision(_surface(d.target), d.alert is not None)
        return self._last


@dataclass
class ScriptedDecider:
    """A robot doing its task on a fixed schedule: show `surface` from `time` [s] on, cycled.

    Used to replay recorded (or scripted) human motion, which has no task events, against a
    moving robot. `t` advances by the control period each tick.
    """

    script: list[tuple[float, int]]
    period: float  # [s] the schedule repeats after this
    control_dt: float  # [s]
    wants_truth_every_tick: bool = False
    _t: float = 0.0

    def decide(
        self,
        *,
        probs: FloatArray,
        task_state: TaskState,
        command: int | None,
        new_frame: bool,
        held: int | None,
    ) -> Decision:
        del probs, task_state, command, new_frame, held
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


def OracleDecider(graph: TaskGraph, config: PolicyConfig | None = None) -> ProactiveDecider:
    """The policy on the true intention, every tick, adopting a goal at once (k = 1).

    `config` (e.g. the proactive system's) gives the other settings (anticipation); its
    threshold and k are replaced by 0.5 and 1."""
    base = config if config is not None else PolicyConfig()
    oracle = base.model_copy(update={"threshold": 0.5, "k": 1})
    return ProactiveDecider(graph, oracle, wants_truth_every_tick=True)
