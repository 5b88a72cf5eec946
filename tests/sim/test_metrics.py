"""Metrics are pure functions of logs: checked on small hand-made logs with known answers."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.human.body import PARTS
from proact.sim import metrics as M
from proact.sim.episode import EpisodeLog

DT = 0.1
AVOIDED = [p for p in PARTS if p not in ("r_forearm", "r_hand")]
ALLOWED = ["r_forearm", "r_hand"]


def make_log(
    n: int,
    *,
    events: list[dict[str, Any]] | None = None,
    task_blocks: tuple[int, ...] = (1, 2, 3),
    completed: bool = True,
    dist_avoided: np.ndarray | None = None,
    dist_allowed: np.ndarray | None = None,
    true: np.ndarray | None = None,
    pred: np.ndarray | None = None,
    status: np.ndarray | None = None,
    alert: np.ndarray | None = None,
    phase: np.ndarray | None = None,
    dq: np.ndarray | None = None,
) -> EpisodeLog:
    """A log of n ticks of DT seconds with only the fields the metrics read."""
    pd = np.full((n, len(PARTS)), 1.0)
    if dist_avoided is not None:
        pd[:, PARTS.index("head")] = dist_avoided
    if dist_allowed is not None:
        pd[:, PARTS.index("r_hand")] = dist_allowed
    probs = np.zeros((n, 13))
    probs[np.arange(n), np.zeros(n, int) if pred is None else pred] = 1.0
    arrays = {
        "t": np.arange(n) * DT,
        "dq": np.zeros((n, 7)) if dq is None else dq,
        "part_distance": pd,
        "probs": probs,
        "true_intention": np.zeros(n, int) if true is None else true,
        "filter_status": np.zeros(n, np.int8) if status is None else status,
        "filter_modified": np.zeros(n, bool) if status is None else status > 0,
        "alert": np.zeros(n, bool) if alert is None else alert,
        "phase": np.zeros(n, np.int16) if phase is None else phase,
    }
    meta = {
        "completed": completed,
        "control_dt": DT,
        "task_blocks": list(task_blocks),
        "parts": list(PARTS),
        "avoided_parts": AVOIDED,
        "allowed_parts": ALLOWED,
        "phases": ["idle", "wait", "reach", "wait_robot"],
        "filter_statuses": ["idle", "active", "infeasible"],
        "system": "proactive",
        "controller": "ssa",
        "seed": 0,
        "t_end": n * DT,
    }
    return EpisodeLog(arrays, events or [], meta)


def ins(t: float, b: int, ok: bool = True) -> dict[str, Any]:
    return {"t": t, "kind": "insert", "block": b, "surface": None, "accepted": ok}


def test_task_block_and_surface_times_add_up() -> None:
    ev = [ins(2.0, 1), ins(3.5, 3), ins(4.0, 2, ok=False), ins(6.0, 2), ins(9.0, 4)]
    log = make_log(100, events=ev, task_blocks=(1, 2, 3, 4))
    assert M.task_time(log) == 9.0
    assert M.block_times(log) == {1: 2.0, 3: 1.5, 2: 2.5, 4: 3.0}
    assert M.surface_times(log) == {1: 6.0, 2: 3.0}
    assert sum(M.block_times(log).values()) == pytest.approx(M.task_time(log))


def test_incomplete_episode_has_no_task_time() -> None:
    log = make_log(10, events=[ins(0.5, 1)], completed=False)
    assert np.isnan(M.task_time(log))
    assert M.surface_times(log) == {}


def test_idle_and_waiting_time_stop_at_the_task_end() -> None:
    dq = np.zeros((50, 7))
    dq[10:20, 3] = 0.5  # moving for 1 s
    phase = np.zeros(50, np.int16)
    phase[5:15] = 1  # 'wait' for 1 s
    phase[15:18] = 3  # 'wait_robot' for 0.3 s
    phase[45:] = 1  # after the task end: not counted
    log = make_log(50, events=[ins(3.0, 1), ins(3.5, 2), ins(4.0, 3)], dq=dq, phase=phase)
    assert M.robot_idle_time(log) == pytest.approx((40 - 10) * DT)
    assert M.worker_wait_time(log) == pytest.approx(1.3)


def test_min_distance_and_contacts_are_counted_per_part_class() -> None:
    av = np.array([0.5, 0.3, 0.0, -0.1, 0.2, 0.4, -0.01, 0.5, 0.5, 0.5])
    al = np.array([0.1, 0.0, 0.1, 0.0, 0.0, 0.2, 0.2, 0.2, 0.2, 0.2])
    log = make_log(10, dist_avoided=av, dist_allowed=al)
    assert M.min_distance(log) == pytest.approx(-0.1)
    assert M.min_distance(log, ALLOWED) == pytest.approx(0.0)
    c = M.contacts(log)
    assert (c.avoided, c.allowed) == (2, 2)
    assert c.avoided_time == pytest.approx(0.3) and c.allowed_time == pytest.approx(0.3)


def test_filter_activity_counts_runs_and_statuses() -> None:
    status = np.array([0, 1, 1, 0, 2, 1, 0, 0, 0, 0], np.int8)
    f = M.filter_activity(make_log(10, status=status))
    assert f.active_fraction == pytest.approx(0.4)
    assert f.activations == 2
    assert f.counts == {"idle": 6, "active": 3, "infeasible": 1}


def test_prediction_accuracy_and_lead_time() -> None:
    true = np.array([0, 5, 5, 5, 5, 5, 0, 7, 7, 7, 7, 0])
    pred = np.array([0, 0, 5, 0, 5, 5, 0, 0, 7, 7, 1, 0])
    log = make_log(12, true=true, pred=pred)
    acc, acc_reach = M.prediction_accuracy(log)
    assert acc == pytest.approx(8 / 12)
    assert acc_reach == pytest.approx(5 / 9)
    # reach of 5: prediction is 5 from tick 4 on (ticks 4, 5): lead 0.2 s; reach of 7 ends wrong.
    assert M.reaches(log) == [(5, 1, 6), (7, 7, 11)]
    lt = M.lead_times(log)
    assert lt[0] == pytest.approx(0.2) and lt[1] is None


def test_alerts_needed_missed_and_false() -> None:
    # surface 1 in progress after block 1 at t = 0.05; then a reach for block 4 (surface 2) at
    # ticks 2-4 with an alert, a reach for block 5 at ticks 6-7 without one, a stray alert at 9.
    true = np.array([0, 0, 4, 4, 4, 0, 5, 5, 0, 0, 0])
    alert = np.array([0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 0], bool)
    log = make_log(11, events=[ins(0.05, 1)], true=true, alert=alert, completed=False)
    a = M.alerts(log)
    assert (a.raised, a.needed, a.missed, a.false) == (2, 2, 1, 1)


def test_summarize_is_a_flat_record() -> None:
    log = make_log(20, events=[ins(0.5, 1), ins(1.0, 2), ins(1.5, 3)])
    s = M.summarize(log)
    assert s["task_time"] == 1.5 and s["completed"] is True
    assert all(not isinstance(v, dict | list) for v in s.values())


def _log_with_unknown_head() -> EpisodeLog:
    """10 ticks: the head's distance unknown (NaN) on ticks 2-5, the torso known throughout
    (0.5 m, except -0.05 on tick 4: a contact while the head is unknown); the working hand
    unknown on tick 8."""
    av = np.array([0.5, 0.4, np.nan, np.nan, np.nan, np.nan, 0.3, 0.6, 0.6, 0.6])
    al = np.full(10, 0.2)
    al[8] = np.nan
    log = make_log(10, dist_avoided=av, dist_allowed=al)
    log["part_distance"][:, PARTS.index("torso")] = 0.5
    log["part_distance"][4, PARTS.index("torso")] = -0.05
    return log


def test_unknown_distances_are_counted_per_part_set() -> None:
    """Ticks with a NaN distance are reported (number, fraction, per part), never as far."""
    log = _log_with_unknown_head()
    u = M.unknown_distances(log)
    assert (u.ticks, u.fraction) == (4, pytest.approx(0.4))
    assert u.per_part["head"] == 4 and u.per_part["torso"] == 0
    ua = M.unknown_distances(log, ALLOWED)
    assert (ua.ticks, ua.per_part["r_hand"]) == (1, 1)
    np.testing.assert_array_equal(np.flatnonzero(M.unknown_distance_mask(log)), [2, 3, 4, 5])


def test_a_contact_is_never_hidden_by_an_unknown_part() -> None:
    """A known contact (torso at -0.05 m) while the head is unknown is a contact; the other
    unknown ticks may hide one and are counted apart, not as free of contact."""
    log = _log_with_unknown_head()
    c = M.contacts(log)
    assert c.avoided == 1 and c.avoided_time == pytest.approx(DT)
    assert c.avoided_unknown == 3  # ticks 2, 3, 5 (tick 4 is a known contact)
    assert c.allowed == 0 and c.allowed_unknown == 1
    assert M.min_distance(log) == pytest.approx(-0.05)


def test_all_unknown_is_not_far() -> None:
    """Distances never known: the minimum is NaN (unknown), not +inf (far); every tick is
    counted as unknown, and none as a contact or as contact-free."""
    log = make_log(5, dist_avoided=np.full(5, np.nan))
    for p in AVOIDED:
        log["part_distance"][:, PARTS.index(p)] = np.nan
    assert np.isnan(M.min_distance(log))
    assert np.isnan(M.distance_profile(log)).all()
    assert M.unknown_distances(log).fraction == 1.0
    c = M.contacts(log)
    assert c.avoided == 0 and c.avoided_unknown == 5


def test_summarize_reports_unknown_distances() -> None:
    s = M.summarize(_log_with_unknown_head())
    assert s["unknown_distance_ticks_avoided"] == 4
    assert s["unknown_distance_fraction_avoided"] == pytest.approx(0.4)
    assert s["unknown_distance_ticks_allowed"] == 1
    assert s["contacts_avoided"] == 1 and s["contacts_avoided_unknown"] == 3
    assert "filter_degenerate_ticks" in s


def test_first_block_times_are_the_first_insertion_of_each_surface_after_the_last() -> None:
    """The paper's per-block time: surface 1 starts at 0 (first insertion 2.0 s), ends at
    6.0 s; surface 2's first insertion is at 9.0 s, 3.0 s after surface 1's end. They do
    not add up to the task time (between-insertion times do)."""
    ev = [ins(2.0, 1), ins(3.5, 3), ins(4.0, 2, ok=False), ins(6.0, 2), ins(9.0, 4)]
    log = make_log(100, events=ev, task_blocks=(1, 2, 3, 4))
    assert M.first_block_times(log) == {1: 2.0, 2: 3.0}
    rec = M.summarize(log)
    assert rec["first_block_time_mean"] == pytest.approx(2.5)
    assert rec["block_time_mean"] == pytest.approx(9.0 / 4)


def _first_blocks_by_scan(inserts: list[tuple[float, int]]) -> list[float]:
    """Reference: walk the insertions in time order; a new surface starts a first block,
    timed from the time the previous surface ended (the last insertion before it)."""
    out: list[float] = []
    current: int | None = None
    t_prev = 0.0
    for t, b in sorted(inserts):
        s = (b - 1) // 3 + 1
        if s != current:
            out.append(t - t_prev)
            current = s
        t_prev = t
    return out


@given(
    order=st.permutations([1, 2, 3, 4]),
    within=st.lists(st.permutations([0, 1, 2]), min_size=4, max_size=4),
    gaps=st.lists(st.floats(0.05, 10.0), min_size=12, max_size=12),
)
@settings(max_examples=60, deadline=None)
def test_first_block_times_match_a_sequential_scan(
    order: list[int], within: list[list[int]], gaps: list[float]
) -> None:
    """For any surface order, block order and gaps (one surface at a time, the whole task):
    the first-block times equal a sequential scan's, one per surface, each no shorter than
    the between-insertion time of that block."""
    blocks = [3 * (s - 1) + 1 + k for i, s in enumerate(order) for k in within[i]]
    times = np.cumsum(np.round(gaps, 3))
    inserts = [(float(t), b) for t, b in zip(times, blocks, strict=True)]
    log = make_log(10, events=[ins(t, b) for t, b in inserts], task_blocks=tuple(range(1, 13)))
    first = list(M.first_block_times(log).values())
    assert list(M.first_block_times(log)) == order
    assert first == pytest.approx(_first_blocks_by_scan(inserts), abs=1e-12)
    between = M.block_times(log)
    for s, f in M.first_block_times(log).items():
        b0 = next(b for _, b in inserts if (b - 1) // 3 + 1 == s)
        assert f == pytest.approx(between[b0], abs=1e-12)  # one surface at a time: equal
