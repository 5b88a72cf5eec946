"""Progress tracker: exact against brute-force enumeration of histories; robust to bad events."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator, Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import proact.task.progress as progress_mod
from proact.config import config_from_mapping
from proact.errors import ConfigError, TaskGraphError
from proact.human.scene import WorkerEvent
from proact.task import ProgressTracker, TaskGraph, TrackerConfig, container_task, engine_task

from .plans import Rules, mini_container


def _slot(
    rules: Rules, done: frozenset[str], obs: str, m: float, f: float
) -> Iterator[tuple[float, frozenset[str]]]:
    """Every explanation of one observation from `done`: (probability, state after)."""
    n_ops = len(rules.ops)
    allowed = [o for o in rules.ops if rules.allowed(done, o)]
    yield f / n_ops, done  # false alarm now
    if not allowed:  # finished: otherwise the stream ends
        return
    for a in allowed:
        p = (1.0 - f) / len(allowed)
        nxt = done | {a}
        if a == obs:
            yield p * (1.0 - m), nxt  # performed and detected
        for q, later in _slot(rules, nxt, obs, m, f):  # performed, missed, then ...
            yield p * m * q, later


def _histories(
    rules: Rules, done: frozenset[str], obs: Sequence[str], m: float, f: float
) -> Iterator[tuple[float, frozenset[str]]]:
    """Every full history of the observation sequence (no aggregation), with its probability."""
    if not obs:
        yield 1.0, done
        return
    for p, d in _slot(rules, done, obs[0], m, f):
        if p > 0:
            for q, e in _histories(rules, d, obs[1:], m, f):
                yield p * q, e


def brute_force(
    rules: Rules, obs: Sequence[str], m: float, f: float
) -> tuple[dict[frozenset[str], float], float]:
    """Posterior over done-sets and the evidence P(obs), by enumerating histories."""
    acc: dict[frozenset[str], float] = defaultdict(float)
    for p, d in _histories(rules, frozenset(), obs, m, f):
        acc[d] += p
    total = sum(acc.values())
    return {d: p / total for d, p in acc.items()}, total


ENGINE_MINI = Rules(ops=["c", "s1", "s2", "x"], precedence=[("c", "s1"), ("c", "s2")])
PLANS = {"mini_container": mini_container(), "mini_engine": ENGINE_MINI}


@settings(max_examples=60, deadline=None)
@given(
    plan=st.sampled_from(sorted(PLANS)),
    idx=st.lists(st.integers(0, 3), min_size=1, max_size=5),
    m=st.floats(0.0, 0.6),
    f=st.floats(0.01, 0.5),
)
def test_posterior_equals_brute_force_enumeration(
    plan: str, idx: list[int], m: float, f: float
) -> None:
    """P(S | s_1:i) and P(s_1:i) equal the sums over all explicit histories, at every step."""
    rules = PLANS[plan]
    g = TaskGraph.from_mapping(rules.to_mapping())
    tr = ProgressTracker(g, TrackerConfig(p_miss=m, p_false=f))
    obs = [rules.ops[i] for i in idx]
    for i, o in enumerate(obs):
        tr.update(o)
        expected, evidence = brute_force(rules, obs[: i + 1], m, f)
        got = {s.done: float(tr.posterior[s.index]) for s in g.states}
        for done, p in got.items():
            assert p == pytest.approx(expected.get(done, 0.0), abs=1e-10)
        assert tr.log_evidence == pytest.approx(math.log(evidence), rel=1e-9, abs=1e-9)


def test_noise_free_tracking_follows_the_graph_exactly() -> None:
    """With no misses and no false alarms the posterior is one-hot on the true path."""
    g = container_task()
    tr = ProgressTracker(g, TrackerConfig(p_miss=0.0, p_false=0.0))
    seq = [8, 7, 9, 2, 1, 3, 12, 10, 11, 5, 6, 4]
    for s_true, op in zip(g.run(seq)[1:], seq, strict=True):
        res = tr.update(op)
        assert res.state == s_true and not res.flagged and res.p_false_alarm == 0.0
        assert tr.posterior[s_true.index] == 1.0
    assert tr.state == g.goal and tr.allowed_next() == ()


def test_recovers_after_a_missed_detection() -> None:
    """1, 2, (3 missed), 4: 4 is forbidden in {1,2} but best explained by a miss of 3."""
    g = container_task()
    tr = ProgressTracker(g, TrackerConfig(p_miss=0.05, p_false=0.02))
    tr.update(1)
    tr.update(2)
    res = tr.update(4)
    assert res.forbidden and "surface1" in (res.reason or "")
    assert res.p_false_alarm < 0.5 and res.accepted
    assert tr.state.done == {"b1", "b2", "b3", "b4"}
    tr.update(5)
    tr.update(6)
    assert tr.state.done == {f"b{i}" for i in range(1, 7)} and tr.confidence > 0.95
    assert tr.p_done()["b3"] > 0.95


def test_recovers_after_a_false_detection() -> None:
    """1, 7 (false), 2, 3: 7 is flagged, the state stays {1}; the tracker ends at surface 1.

    After one observation "1 was false, 7 is true" is as likely as "7 is false" (both are one
    false alarm), so 7 is not accepted as progress; two misses (2 and 3) are far less likely.
    """
    g = container_task()
    tr = ProgressTracker(g, TrackerConfig(p_miss=0.05, p_false=0.02))
    tr.update(1)
    res = tr.update(7)
    assert res.flagged and res.forbidden and "surface1" in (res.reason or "")
    assert tr.state.done == {"b1"} and tr.posterior[g.state(["b1", "b2", "b3", "b7"]).index] < 0.2
    tr.update(2)
    tr.update(3)
    assert tr.state.done == {"b1", "b2", "b3"} and tr.p_done()["b7"] < 0.05


def test_a_repeated_detection_is_a_false_alarm() -> None:
    """Seeing block 5 twice: flagged as already done; one of the two was false, state {5}."""
    g = container_task()
    tr = ProgressTracker(g)
    tr.update(5)
    res = tr.update(5)
    assert res.forbidden and "already done" in (res.reason or "")
    assert tr.state.done == {"b5"} and tr.confidence > 0.8
    # The two explanations (first false / second false) are one false alarm each.
    assert res.p_false_alarm == pytest.approx(0.5, abs=0.05)


def test_impossible_observation_without_false_alarms_leaves_the_posterior() -> None:
    """With p_false = 0 a repeated block has zero likelihood: flagged impossible, no change."""
    tr = ProgressTracker(container_task(), TrackerConfig(p_miss=0.1, p_false=0.0))
    tr.update(5)
    before = tr.posterior.copy()
    res = tr.update(5)
    assert res.impossible and res.flagged and res.log_likelihood == -math.inf
    np.testing.assert_array_equal(tr.posterior, before)


def test_unknown_and_non_insert_events_are_flagged_and_ignored() -> None:
    """Block 13, junk and a grasp event do not change the posterior; an insert event does."""
    tr = ProgressTracker(container_task())
    before = tr.posterior.copy()
    for ev in (13, "b99", None, 3.5, WorkerEvent(kind="grasp", t=0.0, block=2)):
        res = tr.update(ev)
        assert res.flagged and res.op is None
    np.testing.assert_array_equal(tr.posterior, before)
    res = tr.update(WorkerEvent(kind="insert", t=1.0, block=2))
    assert res.op == "b2" and tr.state.done == {"b2"}


@settings(max_examples=50, deadline=None)
@given(
    events=st.lists(
        st.one_of(st.integers(-2, 15), st.sampled_from(["b1", "b12", "x", "", "7"])),
        max_size=30,
    ),
    m=st.floats(0.0, 0.9),
    f=st.floats(0.0, 0.9),
)
def test_any_event_stream_keeps_a_valid_posterior(events: list[object], m: float, f: float) -> None:
    """Never raises; the posterior stays a distribution on graph states; the MAP state is one."""
    g = container_task()
    tr = ProgressTracker(g, TrackerConfig(p_miss=m, p_false=f))
    for ev in events:
        res = tr.update(ev)
        p = tr.posterior
        assert p.shape == (g.n_states,) and np.all(p >= 0) and p.sum() == pytest.approx(1.0)
        assert g.states[res.state.index] == res.state == tr.state
    assert len(tr.path) == len(events) + 1


def test_sparse_and_dense_kernels_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sparse triangular solve used for large graphs gives the dense filter's posterior."""
    g = engine_task()
    cfg = TrackerConfig(p_miss=0.2, p_false=0.1)
    dense = ProgressTracker(g, cfg)
    monkeypatch.setattr(progress_mod, "_DENSE_MAX", 0)
    sparse = ProgressTracker(g, cfg)
    assert not sparse._dense
    for ev in ["pump", "cover", "gasket", "screw2", "screw2", "belt", "manifold"]:
        dense.update(ev)
        sparse.update(ev)
        np.testing.assert_allclose(sparse.posterior, dense.posterior, atol=1e-12)


def test_engine_tracking_with_a_miss_of_the_cover() -> None:
    """gasket, (cover missed), screw1: the screw implies the cover is on."""
    g = engine_task()
    tr = ProgressTracker(g, TrackerConfig(p_miss=0.1, p_false=0.02))
    tr.update("gasket")
    res = tr.update("screw1")
    assert res.forbidden and "requires cover" in (res.reason or "")
    assert tr.state.done == {"gasket", "cover", "screw1"}


def test_prior_and_config_validation() -> None:
    """A bad prior is a TaskGraphError; bad rates are a ConfigError naming the key."""
    g = container_task()
    tr = ProgressTracker(g)
    with pytest.raises(TaskGraphError, match="prior must be"):
        tr.reset(np.ones(3))
    prior = np.zeros(g.n_states)
    prior[g.state(["b1"]).index] = 2.0
    tr.reset(prior)
    assert tr.state.done == {"b1"} and tr.posterior.sum() == pytest.approx(1.0)
    with pytest.raises(ConfigError, match="key 'p_miss'"):
        config_from_mapping({"p_miss": 1.0}, TrackerConfig, source="tracker.yaml")
    with pytest.raises(ValueError, match="read-only"):
        tr.posterior[0] = 1.0


# ---------------------------------------------------------------------- retraction
def test_retracting_a_false_insertion_gives_the_stream_without_it() -> None:
    """Blocks 1, 2, a false report of 3, then 4: retracting 3 leaves exactly the posterior,
    evidence and state of a tracker that saw 1, 2, 4 only; retracting what was never observed
    changes nothing."""
    graph = container_task()
    tr = ProgressTracker(graph)
    for b in (1, 2, 3, 4):
        tr.update(b)
    before = tr.posterior.copy()
    assert not tr.retract(7) and not tr.retract("no such op")
    np.testing.assert_array_equal(tr.posterior, before)
    assert tr.retract(3)
    ref = ProgressTracker(graph)
    for b in (1, 2, 4):
        ref.update(b)
    np.testing.assert_array_equal(tr.posterior, ref.posterior)
    assert tr.log_evidence == ref.log_evidence and tr.state == ref.state
    assert not tr.retract(3)  # taken back once only


def test_retract_matches_refiltering_on_random_streams() -> None:
    """200 random streams of block numbers (repeats, out of order, unknown ones): retracting
    the latest observation of a block equals filtering the stream without it (same floats)."""
    graph = container_task()
    rng = np.random.default_rng(0)
    for _ in range(200):
        stream = [int(b) for b in rng.integers(0, 14, int(rng.integers(1, 9)))]
        b = stream[int(rng.integers(len(stream)))]
        tr = ProgressTracker(graph)
        for o in stream:
            tr.update(o)
        last = max(i for i, o in enumerate(stream) if o == b)
        ok = tr.retract(b)
        assert ok == (graph.resolve(b) is not None)
        ref = ProgressTracker(graph)
        for o in stream[:last] + stream[last + 1 :] if ok else stream:
            ref.update(o)
        np.testing.assert_array_equal(tr.posterior, ref.posterior)
