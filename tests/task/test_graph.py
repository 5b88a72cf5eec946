"""Task graphs: the shipped plans, expansion against independent enumeration, validation."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.container import surface_of_block
from proact.errors import TaskGraphError
from proact.human.scene import WorkerEvent
from proact.task import TaskGraph, container_task, engine_task

from .plans import Rules, mini_container, reachable_states


def _container_rule(done: frozenset[int]) -> bool:
    """At most one surface is partly done (one surface at a time)."""
    partial = [j for j in range(1, 5) if 0 < sum(surface_of_block(b) == j for b in done) < 3]
    return len(partial) <= 1


def test_container_states_are_the_subsets_with_at_most_one_partial_surface() -> None:
    """The 208 states are exactly the block subsets with at most one surface partly done."""
    g = container_task()
    expected = {
        frozenset(f"b{b}" for b in subset)
        for r in range(13)
        for subset in itertools.combinations(range(1, 13), r)
        if _container_rule(frozenset(subset))
    }
    assert g.n_states == 208 == len(expected)
    assert {s.done for s in g.states} == expected
    assert g.initial.done == frozenset() and len(g.goal.done) == 12
    # Every transition adds exactly its operation.
    for s in g.states:
        for op, t in g.successors(s).items():
            assert t.done == s.done | {op}
    assert len(g.transitions) == 384
    # Numbered level by level: every transition goes to a higher index (the tracker relies on it).
    assert (g.transitions[:, 0] < g.transitions[:, 2]).all()


def test_container_blocks_belong_to_surface_ceil_i_over_3() -> None:
    """Block i: operation b_i, intention i, group surface_ceil(i/3), goal DS_ceil(i/3)."""
    g = container_task()
    for i in range(1, 13):
        op = g.operation(i)
        assert op.id == f"b{i}" and op.intention == i
        assert g.group_of(op.id) == f"surface{surface_of_block(i)}"
        assert op.goal is not None and op.goal.display == surface_of_block(i)
        assert g.operation_of_intention(i) == op.id
    assert g.operation_of_intention(0) is None


def test_container_allowed_operations_follow_one_surface_at_a_time() -> None:
    """Anything may start; mid-surface only that surface's remaining blocks are allowed."""
    g = container_task()
    assert g.allowed_operations(g.initial) == tuple(f"b{i}" for i in range(1, 13))
    mid = g.run([5, 4])[-1]
    assert g.allowed_operations(mid) == ("b6",)
    assert g.group_in_progress(mid) == "surface2"
    reason = g.violation(mid, 1)
    assert reason is not None and "surface2" in reason and "b6" in reason
    assert "already done" in (g.violation(mid, "b5") or "")
    finished = g.run([5, 4, 6])[-1]
    assert g.group_in_progress(finished) is None
    assert set(g.allowed_operations(finished)) == {f"b{i}" for i in (1, 2, 3, 7, 8, 9, 10, 11, 12)}
    assert g.groups_open(finished) == ("surface1", "surface3", "surface4")
    with pytest.raises(TaskGraphError, match="unfinished"):
        g.next_state(mid, 1)


def test_operations_resolve_from_ids_aliases_and_insert_events() -> None:
    """'b5', 5, '5' and WorkerEvent(insert, block=5) name the same operation; junk gives None."""
    g = container_task()
    ev = WorkerEvent(kind="insert", t=1.0, block=5)
    assert g.resolve("b5") == g.resolve(5) == g.resolve("5") == g.resolve(ev) == "b5"
    assert g.resolve(13) is None and g.resolve("b13") is None and g.resolve(None) is None
    assert g.resolve(True) is None


def test_engine_states_are_the_precedence_closed_subsets() -> None:
    """Without one-at-a-time sets, the states are exactly the subsets closed under precedence."""
    g = engine_task()
    pre = [("gasket", "manifold"), ("gasket", "cover")] + [
        ("cover", f"screw{k}") for k in range(1, 5)
    ]
    ops = list(g.op_ids)
    expected = {
        frozenset(sub)
        for r in range(len(ops) + 1)
        for sub in itertools.combinations(ops, r)
        if all(a in sub for a, b in pre if b in sub)
    }
    assert {s.done for s in g.states} == expected
    assert g.n_states == 140


def test_engine_cover_before_screws_in_any_order_and_independent_subassemblies() -> None:
    """Screws need the cover (which needs the gasket); the pump unit is independent."""
    g = engine_task()
    assert set(g.allowed_operations(g.initial)) == {"gasket", "pump", "belt"}
    assert "requires gasket, cover" in (g.violation(g.initial, "screw3") or "")
    s = g.run(["pump", "gasket", "belt", "cover"])[-1]
    assert set(g.allowed_operations(s)) == {"manifold", "screw1", "screw2", "screw3", "screw4"}
    for order in itertools.permutations(["screw1", "screw2", "screw3", "screw4"]):
        assert g.run(["gasket", "cover", *order])[-1].done >= set(order)
    path = g.run(
        ["gasket", "pump", "manifold", "belt", "cover", "screw4", "screw1", "screw3", "screw2"]
    )
    assert path[-1] == g.goal
    assert g.operation("cover").goal is not None and g.operation("cover").goal.display == "top"


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 6),
    pairs=st.lists(st.tuples(st.integers(0, 5), st.integers(0, 5)), max_size=5),
    split=st.integers(0, 6),
)
def test_expansion_matches_brute_force_enumeration(
    n: int, pairs: list[tuple[int, int]], split: int
) -> None:
    """Random plans (acyclic precedence, two one-at-a-time groups): states = reachable sets."""
    ops = [f"o{k}" for k in range(n)]
    precedence = sorted({(ops[a], ops[b]) for a, b in pairs if a < b < n})  # a < b: acyclic
    split = min(split, n)
    exclusive = [g for g in (ops[:split], ops[split:]) if g] if 0 < split < n else []
    rules = Rules(ops, precedence, exclusive)
    expected = reachable_states(rules)
    full = frozenset(ops)
    # A dead end or unreachable goal must be reported instead of a graph.
    dead = full not in expected or any(
        s != full and not any(rules.allowed(s, o) for o in ops) for s in expected
    )
    if dead:
        with pytest.raises(TaskGraphError):
            TaskGraph.from_mapping(rules.to_mapping())
        return
    g = TaskGraph.from_mapping(rules.to_mapping())
    assert {s.done for s in g.states} == expected
    for s in g.states:
        assert set(g.allowed_operations(s)) == {o for o in ops if rules.allowed(s.done, o)}
    # states are numbered level by level
    assert [len(s.done) for s in g.states] == sorted(len(s.done) for s in g.states)


def test_mini_container_has_the_closed_form_state_count() -> None:
    """Two surfaces of two blocks, one at a time: 12 states (listed by hand)."""
    g = TaskGraph.from_mapping(mini_container().to_mapping())
    # {}, a1, a2, b1, b2, a1a2, b1b2, a1a2b1, a1a2b2, b1b2a1, b1b2a2, all = 12
    assert g.n_states == 12


# ---------------------------------------------------------------- validation errors
def _write(tmp_path: Path, data: dict[str, Any] | str, name: str = "plan.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return p


def _base() -> dict[str, Any]:
    return {
        "name": "t",
        "parts": ["base", "x", "y", "z"],
        "operations": [
            {"id": "a", "parts": ["base", "x"]},
            {"id": "b", "parts": ["base", "y"]},
            {"id": "c", "parts": ["base", "z"]},
        ],
    }


def test_a_valid_file_loads(tmp_path: Path) -> None:
    """The minimal plan loads: 3 free operations give 2^3 states."""
    g = TaskGraph.from_yaml(_write(tmp_path, _base()))
    assert g.n_states == 8 and g.source.endswith("plan.yaml")


@pytest.mark.parametrize(
    ("edit", "pattern"),
    [
        (
            lambda d: d["operations"][1].update(parts=["base", "w"]),
            r"operation 'b' uses unknown part 'w'",
        ),
        (
            lambda d: d.update(groups=[{"id": "g", "operations": ["a", "q"]}]),
            r"group 'g' lists unknown operation 'q'",
        ),
        (
            lambda d: d["operations"].append({"id": "a", "parts": ["x"]}),
            r"duplicate operation id 'a'",
        ),
        (
            lambda d: d.update(groups=[{"id": "a", "operations": ["b"]}]),
            r"'a' names both an operation and a group",
        ),
        (
            lambda d: d.update(
                constraints={
                    "precedence": [
                        {"before": "a", "after": "b"},
                        {"before": "b", "after": "c"},
                        {"before": "c", "after": "a"},
                    ]
                }
            ),
            r"precedence cycle: a -> b -> c -> a",
        ),
        (
            lambda d: d.update(constraints={"precedence": [{"before": "a", "after": "a"}]}),
            r"'a' must come before itself",
        ),
        (
            lambda d: d.update(constraints={"precedence": [{"before": "a", "after": "nope"}]}),
            r"constraints.precedence\[0\] refers to unknown operation or group 'nope'",
        ),
        (
            lambda d: d.update(
                constraints={"one_at_a_time": [["g1", "zz"]]},
                groups=[{"id": "g1", "operations": ["a"]}],
            ),
            r"refers to unknown group 'zz'",
        ),
        (lambda d: d.update(colour="red"), r"key 'colour': unknown key"),
        (lambda d: d["operations"][0].update(intention=0), r"key 'operations.0.intention'"),
        (lambda d: d.update(max_states=4), r"more than max_states=4"),
        (
            lambda d: [o.update(index=7) for o in d["operations"]],
            r"two operations share the index 7",
        ),
    ],
)
def test_bad_plans_raise_task_graph_error_naming_file_and_node(
    tmp_path: Path, edit: Any, pattern: str
) -> None:
    """Each fault gives one TaskGraphError that names the file and the offending node."""
    data = _base()
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(TaskGraphError, match=pattern) as info:
        TaskGraph.from_yaml(path)
    assert str(path) in str(info.value)


def test_operations_that_can_never_be_performed_are_reported(tmp_path: Path) -> None:
    """a2 needs b1 and b2 needs a1, but A and B are one at a time: a2 and b2 are unreachable."""
    data = _base()
    data["parts"] = ["base"]
    data["operations"] = [{"id": o, "parts": ["base"]} for o in ("a1", "a2", "b1", "b2")]
    data["groups"] = [
        {"id": "A", "operations": ["a1", "a2"]},
        {"id": "B", "operations": ["b1", "b2"]},
    ]
    data["constraints"] = {
        "precedence": [{"before": "b1", "after": "a2"}, {"before": "a1", "after": "b2"}],
        "one_at_a_time": [["A", "B"]],
    }
    with pytest.raises(
        TaskGraphError, match=r"operation 'a2' can never be performed \(unreachable\)"
    ):
        TaskGraph.from_yaml(_write(tmp_path, data))


def test_dead_end_states_are_reported(tmp_path: Path) -> None:
    """Starting A with a1 traps the worker (a2 needs b1, B cannot start): a dead end."""
    data = _base()
    data["parts"] = ["base"]
    data["operations"] = [{"id": o, "parts": ["base"]} for o in ("a1", "a2", "b1")]
    data["groups"] = [{"id": "A", "operations": ["a1", "a2"]}, {"id": "B", "operations": ["b1"]}]
    data["constraints"] = {
        "precedence": [{"before": "b1", "after": "a2"}],
        "one_at_a_time": [["A", "B"]],
    }
    path = _write(tmp_path, data)
    with pytest.raises(
        TaskGraphError, match=r"goal cannot be reached from state S\d+\{a1\}"
    ) as info:
        TaskGraph.from_yaml(path)
    assert str(path) in str(info.value)


def test_unreadable_files_raise_task_graph_error(tmp_path: Path) -> None:
    """A missing file or broken YAML is a TaskGraphError naming the file."""
    with pytest.raises(TaskGraphError, match="file not found"):
        TaskGraph.from_yaml(tmp_path / "missing.yaml")
    bad = _write(tmp_path, "name: [unclosed\n", "bad.yaml")
    with pytest.raises(TaskGraphError, match=r"bad.yaml: invalid YAML at line"):
        TaskGraph.from_yaml(bad)


def test_state_lookup_by_index_set_and_errors() -> None:
    """States are found by index or by the set done; impossible sets are errors."""
    g = container_task()
    s = g.state(["b1", "b2"])
    assert g.state(s.index) is s and g.state(s) is s
    with pytest.raises(TaskGraphError, match="no task state"):
        g.state(["b1", "b4"])
    with pytest.raises(TaskGraphError, match="out of range"):
        g.state(999)
