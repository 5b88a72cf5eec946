"""The Decider contract, checked for every decider (baseline, proactive, oracle, scripted).

A decider maps one frozen `DecisionInputs` to a `Decision` whose `goal_surface` is None (keep
the goal) or a surface 1..4; the same sequence of inputs gives the same sequence of decisions;
and nothing in its input carries the ground truth. Only the oracle's system is handed the
worker's truth channel (`WorkerTruth`): it is unreachable from the baseline's and the
proactive system's objects.
"""

from __future__ import annotations

import dataclasses
import gc
import inspect
import types
from collections.abc import Callable

import numpy as np
import pytest

from proact.policy import PolicyConfig
from proact.sim import Scenario
from proact.sim.build import build_episode
from proact.sim.deciders import (
    BaselineDecider,
    Decider,
    Decision,
    DecisionInputs,
    OracleDecider,
    ProactiveDecider,
    ScriptedDecider,
)
from proact.sim.system import N_CLASSES, OracleIntention, WorkerTruth
from proact.task import container_task

GRAPH = container_task()
DECIDERS: dict[str, Callable[[], Decider]] = {
    "baseline": BaselineDecider,
    "proactive": lambda: ProactiveDecider(GRAPH, PolicyConfig()),
    "proactive-no-network": lambda: ProactiveDecider(GRAPH, PolicyConfig(intention="other")),
    "proactive-no-held": lambda: ProactiveDecider(GRAPH, PolicyConfig(held_block=False)),
    "oracle": lambda: OracleDecider(GRAPH, PolicyConfig(anticipate=True)),
    "scripted": lambda: ScriptedDecider([(0.0, 1), (0.3, 3), (0.9, 2)], 1.2, 0.03),
}
TRUTH_WORDS = ("true", "truth", "oracle", "ground")


def _inputs(seed: int, n: int = 300) -> list[DecisionInputs]:
    """Random but plausible inputs: peaked probabilities, states along a run of the task,
    commands, frames and held blocks on and off."""
    rng = np.random.default_rng(seed)
    states = GRAPH.run([1, 2, 3, 7, 8, 9, 4, 5, 6, 10, 11, 12])
    out = []
    for k in range(n):
        probs = rng.dirichlet(np.full(N_CLASSES, 0.2))
        command = None if rng.random() < 0.3 else int(rng.integers(1, 5))
        held = None if rng.random() < 0.7 else int(rng.integers(1, 13))
        state = states[min(k * len(states) // n, len(states) - 1)]
        out.append(DecisionInputs(probs, state, command, bool(rng.random() < 0.5), held))
    return out


@pytest.fixture(params=sorted(DECIDERS))
def make(request: pytest.FixtureRequest) -> Callable[[], Decider]:
    return DECIDERS[request.param]


def test_returns_a_decision_with_no_surface_or_one_of_four(make: Callable[[], Decider]) -> None:
    """Every decision is a `Decision`; goal_surface is None or an int in 1..4; alert a bool."""
    decider = make()
    for inputs in _inputs(0):
        d = decider.decide(inputs)
        assert isinstance(d, Decision)
        assert d.goal_surface is None or (
            isinstance(d.goal_surface, int) and 1 <= d.goal_surface <= 4
        )
        assert isinstance(d.alert, bool)


def test_same_inputs_same_decisions(make: Callable[[], Decider]) -> None:
    """Two fresh deciders fed the same inputs decide the same, tick by tick."""
    seq = _inputs(1)
    a, b = make(), make()
    assert [a.decide(x) for x in seq] == [b.decide(x) for x in seq]


def test_decide_takes_one_decision_inputs_and_no_ground_truth(make: Callable[[], Decider]) -> None:
    """`decide(inputs)` is the whole interface: one parameter, a `DecisionInputs`, whose fields
    name no ground truth."""
    params = list(inspect.signature(make().decide).parameters.values())
    assert [p.name for p in params] == ["inputs"]
    assert params[0].annotation in ("DecisionInputs", DecisionInputs)
    fields = [f.name for f in dataclasses.fields(DecisionInputs)]
    assert fields == ["probs", "task_state", "command", "new_frame", "held"]
    assert not [f for f in fields if any(w in f for w in TRUTH_WORDS)]


def test_decision_inputs_are_frozen() -> None:
    inputs = _inputs(2, 1)[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        inputs.command = 3  # type: ignore[misc]


def test_baseline_shows_the_commanded_surface_and_nothing_else() -> None:
    d = BaselineDecider()
    for inputs in _inputs(3, 50):
        assert d.decide(inputs) == Decision(goal_surface=inputs.command)


def test_oracle_adopts_a_reach_at_the_first_frame() -> None:
    """k = 1, threshold 0.5: one frame reaching block 4 at the start shows surface 2; the
    proactive default (k = 2) waits for a second frame."""
    reach = DecisionInputs(np.eye(N_CLASSES)[4], GRAPH.initial, new_frame=True)
    assert OracleDecider(GRAPH).decide(reach).goal_surface == 2
    assert ProactiveDecider(GRAPH).decide(reach).goal_surface is None


def _reachable(root: object) -> set[int]:
    """ids of every object reachable from `root` (modules, classes and functions not entered)."""
    seen: set[int] = set()
    stack = [root]
    skip = (type, types.ModuleType, types.FunctionType, types.BuiltinFunctionType)
    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, skip):
            continue
        seen.add(id(obj))
        stack.extend(gc.get_referents(obj))
    return seen


@pytest.mark.parametrize("system", ["baseline", "proactive", "oracle"])
def test_only_the_oracle_can_reach_the_workers_truth(system: str) -> None:
    """The truth channel built with the episode is reachable from the oracle's system only
    (through its `OracleIntention`); the baseline's and the proactive system's stages hold
    no reference to it."""
    sc = Scenario.preset("short").with_changes({"system": system, "time_limit": 1.0})
    episode = build_episode(sc, np.random.default_rng(0))
    assert isinstance(episode.truth, WorkerTruth)
    reaches = id(episode.truth) in _reachable(episode.system)
    assert reaches == (system == "oracle")
    assert isinstance(episode.system.intention, OracleIntention) == (system == "oracle")
    if system == "oracle":
        assert episode.system.intention_every == 1  # the truth, every control tick
        episode.truth.intention = 7
        probs = episode.system.intention.update(0.0, np.zeros((9, 3)), np.zeros((12, 3)))
        np.testing.assert_array_equal(probs, np.eye(N_CLASSES)[7])


def _frames(decider: Decider, n: int, probs: np.ndarray, held: int | None) -> Decision:
    state = GRAPH.state(GRAPH.initial)
    d = Decision()
    for _ in range(n):
        d = decider.decide(DecisionInputs(probs, state, None, True, held))
    return d


def test_proactive_input_switches_choose_what_the_policy_is_fed() -> None:
    """At the start (f1), a confident reach for block 7 shows surface 3; with the network
    off (constant 'other') it keeps; a block in hand (block 2) shows surface 1 unless the
    held-block override is off, when the reach for block 7 decides."""
    reach7 = np.eye(N_CLASSES)[7]
    assert _frames(ProactiveDecider(GRAPH, PolicyConfig()), 3, reach7, None).goal_surface == 3
    off = ProactiveDecider(GRAPH, PolicyConfig(intention="other"))
    assert _frames(off, 3, reach7, None).goal_surface is None
    off = ProactiveDecider(GRAPH, PolicyConfig(intention="other"))
    assert _frames(off, 3, reach7, 2).goal_surface == 1  # the block in hand still acts
    held = ProactiveDecider(GRAPH, PolicyConfig())
    assert _frames(held, 3, reach7, 2).goal_surface == 1
    no_held = ProactiveDecider(GRAPH, PolicyConfig(held_block=False))
    assert _frames(no_held, 3, reach7, 2).goal_surface == 3
