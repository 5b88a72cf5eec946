"""The policy with a memory of the worker: it pre-positions where the learned habit says before
any reach, times the pre-positioning with the learned slack (closed-form expected waits), and
with an empty memory decides exactly as without one."""

from __future__ import annotations

import numpy as np
import pytest

from proact.container import container_turn_cost
from proact.errors import ConfigError
from proact.human.scene import OTHER
from proact.memory import HabitModel, WorkerMemory
from proact.policy import CollaborationPolicy, DisplaySurface, PolicyConfig
from proact.sim.deciders import DecisionInputs, OracleDecider, ProactiveDecider
from proact.task import ProgressTracker, container_task

G = container_task()
SHIPPED = PolicyConfig(anticipate=True, preposition=True)  # the scenario's policy
OTHER_PROBS = np.eye(13)[OTHER]


def _first_target(decider: ProactiveDecider) -> int | None:
    tracker = ProgressTracker(G)
    d = decider.decide(DecisionInputs(OTHER_PROBS, tracker.state, new_frame=True))
    return d.goal_surface


def test_a_memory_of_the_order_shows_the_habitual_first_surface_before_any_reach() -> None:
    """One trial seen in the order 3, 1, 2, 4 (prior 0.5: P(3 first) = 1.5 / 3 = 0.5, below the
    anticipation threshold): the expected turn over (0.5, 1/6, 1/6, 1/6) is least at display 3
    (pi/3 rad against pi/2 for 2 and 4, 2 pi/3 for 1), so the robot shows surface 3 while the
    network still says 'other'; without the memory it shows the uniform choice, surface 1."""
    mem = WorkerMemory(trials=1, orders=[["surface3", "surface1", "surface2", "surface4"]])
    assert _first_target(ProactiveDecider(G, SHIPPED, mem)) == 3
    assert _first_target(ProactiveDecider(G, SHIPPED)) == 1
    assert _first_target(OracleDecider(G, SHIPPED, mem)) == 3
    # the costs behind it, written out
    p = {1: 1 / 6, 2: 1 / 6, 3: 0.5, 4: 1 / 6}
    exp = {d: sum(p[g] * container_turn_cost(d, g) for g in p) for d in p}
    assert exp[3] == pytest.approx(np.pi / 3) and min(exp, key=exp.__getitem__) == 3


def test_an_empty_memory_decides_exactly_as_no_memory() -> None:
    """Over a run of frames (other, then a reach for block 7, carrying, inserting 7, 8, 9, then
    other) the decisions with an empty memory equal those without one, frame by frame."""
    a, b = ProactiveDecider(G, SHIPPED), ProactiveDecider(G, SHIPPED, WorkerMemory())
    tracker = ProgressTracker(G)
    none: list[tuple[int, int | None]] = [(OTHER, None)]
    frames = none * 3 + [(7, None)] * 3
    frames += [(OTHER, 7)] * 3 + [(OTHER, None)] * 2
    for h, insert in frames + [(OTHER, None)] * 2 + [(8, None)] * 2 + [(OTHER, None)] * 3:
        if insert is not None:
            tracker.update(insert)
        inputs = DecisionInputs(np.eye(13)[h], tracker.state, new_frame=True)
        assert a.decide(inputs) == b.decide(inputs)
    for blk in (8, 9):
        tracker.update(blk)
        inputs = DecisionInputs(OTHER_PROBS, tracker.state, new_frame=True)
        assert a.decide(inputs) == b.decide(inputs)


def _after_1_and_3(slack: dict[str, float] | None, rate: float = 0.9) -> DisplaySurface | None:
    """Surfaces 1 and 3 done, the robot showing 1; the habit (prior 0) says 2 next with 3/5,
    4 with 2/5 (below the 0.7 threshold): where does pre-positioning turn?"""
    h = HabitModel(0.0)
    for _ in range(3):
        h.observe(["surface1", "surface3", "surface2", "surface4"])
    for _ in range(2):
        h.observe(["surface3", "surface1", "surface4", "surface2"])
    cfg = SHIPPED.with_changes({"habit_prior": 0.0, "turn_rate": rate})
    pol = CollaborationPolicy(G, cfg, habits=h, turn_cost=container_turn_cost, slack=slack)
    pol.reset(DisplaySurface(1))
    state = G.run([1, 2, 3, 7, 8, 9])[-1]
    return pol.step(OTHER, 0.9, state).target


def test_the_learned_slack_times_the_pre_positioning() -> None:
    """Closed form, from display d to the next surface's display (quarter turn pi/2, half turn
    pi; rate 0.9 rad/s): expected turns 0.4 pi (2), 0.6 pi (4), pi/2 (1, 3). Without timing the
    robot turns to 2. With a slack of 2.0 s a quarter turn (1.75 s) is free and a half turn
    (3.49 s) costs 1.49 s: the expected waits are 0.4 * 1.49 = 0.60 s (2), 0.6 * 1.49 = 0.89 s
    (4), 0 (1 and 3): the robot stays at 1 (both options reachable in time). With slack 0 the
    wait is the expected turn / rate: 2 again. A fast turn (rate 3 rad/s) makes even a half turn
    fit in 2 s: every wait 0, the expected turn decides: 2."""
    assert _after_1_and_3(None) == DisplaySurface(2)
    assert _after_1_and_3({"surface2": 2.0, "surface4": 2.0}) == DisplaySurface(1)
    assert _after_1_and_3({"surface2": 0.0, "surface4": 0.0}) == DisplaySurface(2)
    assert _after_1_and_3({"surface2": 2.0, "surface4": 2.0}, rate=3.0) == DisplaySurface(2)
    # a group without samples takes the mean of the others: the same as giving it 2.0 s
    assert _after_1_and_3({"surface2": 2.0}) == DisplaySurface(1)
    half, quarter = np.pi / 0.9 - 2.0, np.pi / 2 / 0.9 - 2.0
    assert quarter < 0 < half == pytest.approx(1.4907, abs=1e-4)


def test_bad_slack_is_refused() -> None:
    with pytest.raises(ConfigError, match="slack"):
        CollaborationPolicy(G, SHIPPED, slack={"surface1": float("nan")})
    with pytest.raises(ConfigError, match="slack"):
        CollaborationPolicy(G, SHIPPED, slack={"surface1": -1.0})
