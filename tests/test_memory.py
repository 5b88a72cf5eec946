"""The robot's memory of a worker across trials: the update from what it observed (closed-form
counts and timing samples), its JSON file, and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.errors import ConfigError
from proact.memory import HabitModel, TrialObservation, WorkerMemory, group_order
from proact.task import container_task

G = container_task()


def _obs() -> TrialObservation:
    """Surface 3 (blocks 7, 8, 9), then surface 1 (2, 1), block 5 inferred, block 3 retracted.

    Pickups at t - 2 s before each reported insertion except block 8 (picked at 10.0 and again
    at 12.5: the last pickup before its insertion at 14.0 counts)."""
    return TrialObservation(
        insertions=(
            (5.0, 7, "reported"),  # first of surface 3: no timing sample
            (14.0, 8, "reported"),  # 14.0 - 12.5 = 1.5 s
            (20.0, 9, "reported"),  # 20.0 - 18.0 = 2.0 s
            (27.0, 2, "reported"),  # first of surface 1
            (33.0, 1, "reported"),  # 33.0 - 30.0 = 3.0 s
            (39.0, 3, "reported"),  # retracted below: not kept
            (45.0, 5, "inferred"),  # inferred: starts surface 2, no timing
        ),
        retracted=(3,),
        pickups=(
            (3.0, 7),
            (10.0, 8),
            (12.5, 8),
            (18.0, 9),
            (25.0, 2),
            (30.0, 1),
            (37.0, 3),
            (44.0, 5),
        ),
    )


def test_observe_counts_the_order_and_times_of_what_the_robot_saw() -> None:
    """Closed form: the kept insertions give the order surface3, surface1, surface2; timing
    samples only for reported insertions after the first of their surface, from the last
    pickup of that block before the insertion."""
    m = WorkerMemory().observe(_obs(), G)
    assert m.trials == 1
    assert m.orders == [["surface3", "surface1", "surface2"]]
    assert m.grasp_to_insert == {"surface3": [1.5, 2.0], "surface1": [3.0]}
    assert m.slack() == {"surface1": 3.0, "surface3": 1.75}
    m2 = m.observe(_obs(), G)
    assert m2.trials == 2 and m2.orders == [m.orders[0]] * 2
    assert m2.grasp_to_insert["surface3"] == [1.5, 2.0, 1.5, 2.0]
    assert m.trials == 1  # frozen: observe returns a new memory
    assert WorkerMemory().empty and not m.empty


def test_habits_from_the_memory_are_the_closed_form_dirichlet_counts() -> None:
    """Two trials 3,1,2 and one trial 1,3: P(first = s3) = (2 + a) / (3 + 4a); after s3:
    P(s1) = (2 + a) / (2 + 3a)."""
    a = 0.5
    m = WorkerMemory(
        trials=3,
        orders=[
            ["surface3", "surface1", "surface2"],
            ["surface3", "surface1", "surface2"],
            ["surface1", "surface3"],
        ],
    )
    h = m.habits(a)
    groups = ["surface1", "surface2", "surface3", "surface4"]
    p = h.probabilities([], groups)
    assert p["surface3"] == pytest.approx((2 + a) / (3 + 4 * a))
    assert p["surface1"] == pytest.approx((1 + a) / (3 + 4 * a))
    p3 = h.probabilities(["surface3"], ["surface1", "surface2", "surface4"])
    assert p3["surface1"] == pytest.approx((2 + a) / (2 + 3 * a))
    assert h.counts(["surface3"]) == {"surface1": 2.0}
    assert h.counts(["surface4"]) == {}


@settings(max_examples=40, deadline=None)
@given(
    orders=st.lists(st.permutations(["surface1", "surface2", "surface3", "surface4"]), max_size=6),
    prior=st.floats(0.0, 3.0),
)
def test_habit_probabilities_match_a_direct_count(orders: list[list[str]], prior: float) -> None:
    """A second implementation: count prefixes directly; probabilities sum to 1."""
    h = HabitModel(prior)
    for o in orders:
        h.observe(o)
    groups = ["surface1", "surface2", "surface3", "surface4"]
    for done in ([], ["surface2"], ["surface2", "surface4"]):
        open_groups = [g for g in groups if g not in done]
        k = len(done)
        n = {
            g: sum(1 for o in orders if set(o[:k]) == set(done) and o[k] == g) for g in open_groups
        }
        total = sum(n.values()) + prior * len(open_groups)
        expect = (
            {g: (n[g] + prior) / total for g in open_groups}
            if total > 0
            else {g: 1 / len(open_groups) for g in open_groups}
        )
        got = h.probabilities(done, open_groups)
        assert got == pytest.approx(expect)
        assert sum(got.values()) == pytest.approx(1.0)


def test_group_order_skips_unknown_operations() -> None:
    assert group_order(G, [99, 7, 8, "nonsense", 1]) == ["surface3", "surface1"]


def test_memory_round_trips_through_json(tmp_path: Path) -> None:
    m = WorkerMemory().observe(_obs(), G)
    path = m.save(tmp_path / "run" / "memory.json")
    assert WorkerMemory.load(path) == m
    obs = _obs()
    assert TrialObservation.from_dict(json.loads(json.dumps(obs.to_dict()))) == obs


def test_bad_memory_files_name_the_file_and_the_fault(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.json"):
        WorkerMemory.load(bad)
    with pytest.raises(ConfigError, match=r"missing\.json"):
        WorkerMemory.load(tmp_path / "missing.json")
    typo = tmp_path / "typo.json"
    typo.write_text(json.dumps({"trials": 1, "ordres": []}), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"typo.json: key 'ordres': unknown key"):
        WorkerMemory.load(typo)
    neg = tmp_path / "neg.json"
    neg.write_text(json.dumps({"grasp_to_insert": {"surface1": [-1.0]}}), encoding="utf-8")
    with pytest.raises(ConfigError, match="grasp_to_insert"):
        WorkerMemory.load(neg)
    twice = tmp_path / "twice.json"
    twice.write_text(json.dumps({"orders": [["surface1", "surface1"]]}), encoding="utf-8")
    with pytest.raises(ConfigError, match="twice"):
        WorkerMemory.load(twice)
    with pytest.raises(ConfigError, match="malformed trial observation"):
        TrialObservation.from_dict(
            {"insertions": [[1.0, 2, "guessed"]], "retracted": [], "pickups": []}
        )
    with pytest.raises(ConfigError, match="prior"):
        HabitModel(float(np.nan))


def test_one_false_report_does_not_reorder_the_surfaces() -> None:
    """Habit 1, 3, 4, 2 seen with a false report of block 10 (surface 4) just before surface
    3's first insertion: by first insertions the order would be 1, 4, 3, 2; by the median time
    of each surface's insertions it stays 1, 3, 4, 2."""
    ins = [(1.0, 1), (2.0, 2), (3.0, 3), (4.0, 10), (5.0, 7), (6.0, 8), (7.0, 9)]
    ins += [(8.0, 11), (9.0, 12), (10.0, 4), (11.0, 5), (12.0, 6)]
    obs = TrialObservation(tuple((t, b, "reported") for t, b in ins), (), ())
    assert group_order(G, [b for _, b in ins]) == ["surface1", "surface4", "surface3", "surface2"]
    m = WorkerMemory().observe(obs, G)
    assert m.orders == [["surface1", "surface3", "surface4", "surface2"]]
