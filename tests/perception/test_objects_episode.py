"""Perceived objects in closed loop: episodes complete on detections, false insertions are
taken back, and the exact option gives the old (exact) objects."""

from __future__ import annotations

import numpy as np
import pytest

from proact.sim.build import build_episode
from proact.sim.episode import run, run_episode
from proact.sim.scenario import Scenario, vary

SHORT = Scenario.preset("short")


def test_an_episode_completes_on_detections() -> None:
    """The short proactive episode with the default perceived objects: every block in, the
    detector ran at ~15 Hz, the hand hid blocks, the tracker ended on the truth. Seed 1: how
    often the hand hides a block depends on the path of the reach (seed 0's hides none since
    goals keep clear of the head's sweep; seeds 1-3 hide 6-29 frames)."""
    log = run_episode(scenario=SHORT, seed=1)
    o = log.meta["objects"]
    assert log.completed and o["kind"] == "perceived"
    assert o["frames"] == pytest.approx(15 * log.duration, rel=0.15)
    assert o["hidden_by_hand"] > 0
    assert o["tracker_extra"] == 0
    assert o["reports_true"] + o["reports_missed"] + o["reports_pending"] == 3
    assert log["n_tracked"].max() <= 3


def test_false_insertions_are_taken_back_and_the_episode_completes() -> None:
    """Insertion false alarms at 0.5 /s (100x the default): the tracker believes some, the
    block is seen on the table afterwards and the report is retracted; the episode still
    completes and the final tracked state holds no block that was not inserted."""
    sc = vary(
        SHORT,
        {"perception": {"objects": {"camera": {"insertion": {"false_rate": 0.5}}}}},
    )
    log = run_episode(scenario=sc, seed=1)
    o = log.meta["objects"]
    assert log.completed
    assert o["reports_false"] >= 3 and o["false_accepted"] >= 1
    assert o["retracted"] >= o["false_accepted"] - 1  # the last may not be seen yet
    assert o["tracker_extra"] == 0


def test_a_false_report_of_the_held_block_is_taken_back_and_the_episode_completes() -> None:
    """False alarms at 0.5 /s again, seed 3: some name the block in the worker's hand; the
    in-hand test takes them back (the block is never seen on the table meanwhile), the robot
    shows its surface again and the episode completes with the tracker on the truth (before
    the in-hand test this episode did not complete in its 60 s)."""
    sc = vary(
        SHORT,
        {"perception": {"objects": {"camera": {"insertion": {"false_rate": 0.5}}}}},
    )
    ep = build_episode(sc, np.random.default_rng(3))
    log = run(ep, seed=3)
    why = [w for _, _, w in ep.system.retractions]
    assert log.completed and "hand" in why and "table" in why
    o = log.meta["objects"]
    assert len(ep.system.retractions) == o["retracted"]
    assert o["retracted_hand"] == why.count("hand") and o["retracted_table"] == why.count("table")
    assert log.meta["objects"]["tracker_extra"] == 0


def test_exact_objects_pass_the_truth_through() -> None:
    """`perception.objects.kind: exact`: no camera, no object map, the system's table is the
    world's, every insertion reported at once."""
    sc = vary(SHORT, {"perception": {"objects": {"kind": "exact"}}, "time_limit": 6.0})
    ep = build_episode(sc, np.random.default_rng(0))
    assert ep.sensor.camera is None and ep.system.objects is None
    log = run(ep, seed=0)
    assert log.meta["objects"]["kind"] == "exact"
    assert log.meta["objects"]["reports_false"] == 0


def test_insertion_counts_by_hand() -> None:
    """Blocks 1-3 inserted; reports: 1 (true), 7 (false, believed, then retracted), 2 (true),
    9 (false, rejected); 3's report still in flight; 4 inferred (wrongly): every counter as
    counted by hand, and a truth list of the wrong length is an error."""
    from proact.sim.recorder import RecorderError, insertion_counts

    log = [
        (1, "reported", True),
        (7, "reported", True),
        (2, "reported", True),
        (9, "reported", False),
        (4, "inferred", True),
    ]
    c = insertion_counts([1, 2, 3], [True, False, True, False], log, [7], [1, 2, 4], pending=[3])
    assert c == {
        "reports_true": 2,
        "reports_false": 2,
        "reports_missed": 0,
        "reports_pending": 1,
        "false_accepted": 1,
        "false_rejected": 1,
        "retracted": 1,
        "inferred": 1,
        "tracker_missing": 1,
        "tracker_extra": 1,
    }
    assert insertion_counts([1, 2], None, log[:1], [], [1])["reports_missed"] == 1
    with pytest.raises(RecorderError, match="report truths"):
        insertion_counts([1], [True], log, [], [])
