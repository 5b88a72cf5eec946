"""The goal-marginal rule (`PolicyConfig.aggregate = "goal"`): the threshold sees the summed
probability of the classes f maps to one goal."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.container import surface_of_block
from proact.human.scene import OTHER
from proact.policy import KEEP, Alert, CollaborationPolicy, DisplaySurface, PolicyConfig
from proact.task import container_task
from tests.policy.probabilities import proba


def test_a_reach_split_over_one_surface_shows_that_surface() -> None:
    """f1, blocks 4 and 5 (both surface 2) at 0.4 and 0.35: "class" keeps (0.4 < 0.7), "goal"
    shows DS_2 (0.75 >= 0.7) on the k-th frame."""
    g = container_task()
    p = proba(b4=0.4, b5=0.35)
    cls = CollaborationPolicy(g, PolicyConfig(threshold=0.7, k=2, aggregate="class"))
    goal = CollaborationPolicy(g, PolicyConfig(threshold=0.7, k=2, aggregate="goal"))
    assert [cls.step_proba(p, g.initial).changed for _ in range(3)] == [False] * 3
    out = [goal.step_proba(p, g.initial) for _ in range(3)]
    assert [d.changed for d in out] == [False, True, False]
    assert out[1].goal == DisplaySurface(2) and out[2].target == DisplaySurface(2)


def test_goal_probabilities_closed_form_at_the_start_and_mid_surface() -> None:
    """At the start each surface gets the sum of its three blocks, "keep" class 0's; mid
    surface 1 "keep" gets class 0 + blocks 2, 3, and every other block (block 1 too: reaching
    an inserted block breaks the rules) is an alert of its own probability."""
    g = container_task()
    pol = CollaborationPolicy(g)
    p = np.arange(13, dtype=float) / 78.0  # sums to 1; class c has c / 78
    got = {str(goal): m for goal, m in pol.goal_probabilities(p, g.initial)}
    want = {"Keep": 0.0} | {f"DS_{j}": sum(p[3 * j - 2 : 3 * j + 1]) for j in range(1, 5)}
    assert got.keys() == want.keys()
    for k, v in want.items():
        assert got[k] == pytest.approx(v, abs=1e-12)
    mid = g.run([1])[-1]
    goals = pol.goal_probabilities(p, mid)
    assert goals[0] == (KEEP, pytest.approx(p[0] + p[2] + p[3]))
    alerts = {goal.operation: m for goal, m in goals[1:] if isinstance(goal, Alert)}
    assert len(alerts) == len(goals) - 1 == 10
    assert alerts == {f"b{c}": pytest.approx(p[c]) for c in (1, *range(4, 13))}


def test_nan_probabilities_never_count() -> None:
    """A frame with a NaN probability is 'keep' (breaks the streak), as under "class"."""
    g = container_task()
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=2, aggregate="goal"))
    good, bad = proba(b7=0.9), proba(b7=0.9)
    bad[3] = np.nan
    out = [pol.step_proba(x, g.initial) for x in (good, bad, good)]
    assert not any(d.changed for d in out) and pol.target is None
    assert pol.step_proba(good, g.initial).target == DisplaySurface(3)


def _reference_goal(p: np.ndarray, done: frozenset[int]) -> tuple[str, float]:
    """The goal of largest summed probability for the container, written out from the paper's
    table (independent of the task graph): start/between surfaces block i -> DS_ceil(i/3);
    mid surface j: blocks of j and class 0 keep, any other open block alerts; an inserted
    block alerts; each alerting block on its own. Ties: the goal of the lowest class index."""
    partial = [j for j in range(1, 5) if 0 < sum(surface_of_block(b) == j for b in done) < 3]
    mass: dict[str, float] = {}
    for c, pc in enumerate(p):
        if c == OTHER:
            key = "keep"
        elif c in done:
            key = f"alert{c}"
        elif partial:
            key = "keep" if surface_of_block(c) == partial[0] else f"alert{c}"
        else:
            key = f"DS_{surface_of_block(c)}"
        mass[key] = mass.get(key, 0.0) + float(pc)
    best = max(mass, key=lambda k: (mass[k], -list(mass).index(k)))
    return best, mass[best]


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=13, max_size=13).filter(lambda v: sum(v) > 1e-6),
    st.permutations([1, 2, 3, 4]),
    st.integers(0, 11),
    st.floats(0.05, 0.95),
)
def test_goal_rule_matches_the_written_out_table(
    weights: list[float], surfaces: list[int], n_done: int, threshold: float
) -> None:
    """For random probabilities, task states (the first `n_done` blocks of a surface order)
    and thresholds (k = 1), the goal-marginal step acts exactly as the reference: the largest
    goal sum, adopted iff >= threshold."""
    g = container_task()
    order = [3 * j - 2 + i for j in surfaces for i in range(3)][:n_done]
    state = g.run(order)[-1] if order else g.initial
    done_blocks = frozenset(int(o[1:]) for o in state.done)
    p = np.asarray(weights) / sum(weights)
    pol = CollaborationPolicy(g, PolicyConfig(threshold=threshold, k=1, aggregate="goal"))
    d = pol.step_proba(p, state)
    key, mass = _reference_goal(p, done_blocks)
    if mass < threshold:
        assert d.target is None and d.alert is None
    elif key.startswith("DS_"):
        assert d.target == DisplaySurface(int(key[3:])) and d.changed
    elif key.startswith("alert"):
        assert d.alert is not None and d.target is None
    else:
        assert d.target is None and d.alert is None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 12), min_size=1, max_size=30), st.integers(1, 3))
def test_one_hot_inputs_act_the_same_under_both_rules(classes: list[int], k: int) -> None:
    """On one-hot frames (the oracle, the block in hand) "goal" and "class" give the same steps."""
    g = container_task()
    a = CollaborationPolicy(g, PolicyConfig(threshold=0.7, k=k, aggregate="class"))
    b = CollaborationPolicy(g, PolicyConfig(threshold=0.7, k=k, aggregate="goal"))
    for c in classes:
        p = np.eye(13)[c]
        da, db = a.step_proba(p, g.initial), b.step_proba(p, g.initial)
        assert (da.target, da.changed) == (db.target, db.changed)
        assert (da.alert is None) == (db.alert is None)


def test_goal_is_the_default_and_both_are_dumped_and_read_back() -> None:
    """The default config decides on the goal and writes "aggregate" into its dump (the
    default changed behaviour: a run's meta says which rule it ran); "class" is read back."""
    assert PolicyConfig().aggregate == "goal"
    assert PolicyConfig().model_dump()["aggregate"] == "goal"
    cls = PolicyConfig(aggregate="class")
    assert cls.model_dump()["aggregate"] == "class"
    assert PolicyConfig.model_validate(cls.model_dump()) == cls
    with pytest.raises(ValueError, match="aggregate"):
        PolicyConfig.model_validate({"aggregate": "sum"})
