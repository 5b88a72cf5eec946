"""Closed-loop fail-safe tests through `proact.sim.episode.run` (issue 12 item 4).

Scripted people and scripted sensor faults (`tests/sim/redteam_helpers.py`); distances are
the log's `part_distance` (the true keypoints against the robot's capsules).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.control.failsafe import FailSafeMode
from proact.sim.build import build_episode
from proact.sim.episode import EpisodeLog, run
from proact.sim.scenario import Scenario
from tests.sim.redteam_helpers import (
    FPS,
    FaultySimSensor,
    scripted_scenario,
    standing_keypoints,
    sweep_worker,
)

D_MIN = 0.35
CONTAINER = np.array([0.6, 0.0, 0.35])  # [m] where surface 1 is presented (a dry run's)


def _run(scenario: Scenario, **faults: object) -> EpisodeLog:
    ep = build_episode(scenario, np.random.default_rng(0))
    ep.sensor = FaultySimSensor(ep.sensor, **faults)  # type: ignore[arg-type]
    return run(ep, seed=0)


def _min_avoided(log: EpisodeLog) -> float:
    parts = log.meta["parts"]
    av = [parts.index(p) for p in log.meta["avoided_parts"]]
    return float(np.nanmin(log["part_distance"][:, av]))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    """The free hand sweeping toward the presented container at 4.2-5.0 s (peak ~1.6 m/s),
    the body stepping 0.25 m in; 9 s."""
    return sweep_worker(standing_keypoints(), CONTAINER, 4.2, 0.8, 9.0)


def test_dropout_during_a_sweep_retreats_and_keeps_the_distance(
    sweep: np.ndarray, tmp_path: Path
) -> None:
    """The skeleton drops out for 1 s (4.0-5.0 s) while the free hand sweeps toward the
    container: the fail-safe takes over, moves the arm away and the true distance to every
    avoided part stays >= d_min - 2 cm (measured 0.46 m; without the fail-safe and the stale
    inflation the hand reaches the container, -0.06 m)."""
    log = _run(scripted_scenario(sweep, tmp_path), dropouts=[(4.0, 5.0)])
    assert log.meta["degraded"]["failsafe_takeovers"] == 1
    assert log.meta["degraded"]["failsafe_retreat_ticks"] > 0
    assert log.meta["degraded"]["lost_ticks"] > 0
    assert _min_avoided(log) >= D_MIN - 0.02
    # it moved away: the container's distance to the last seen hand grew during the retreat
    fs = log["failsafe"]
    k0 = int(np.flatnonzero(fs == int(FailSafeMode.RETREAT))[0])
    k1 = int(np.flatnonzero(fs == int(FailSafeMode.RETREAT))[-1])
    hand = log["keypoints"][int(4.0 / 0.03), 7]
    d0 = np.linalg.norm(log["robot_capsules"][k0, -1].mean(axis=0) - hand)
    d1 = np.linalg.norm(log["robot_capsules"][k1, -1].mean(axis=0) - hand)
    assert d1 > d0 + 0.1


def test_without_the_fail_safe_the_same_dropout_comes_closer(
    sweep: np.ndarray, tmp_path: Path
) -> None:
    """Control experiment: no fail-safe and plain SSA on the held centres (no stale
    inflation) let the hand come within d_min of the arm (so the test above can fail)."""
    sc = scripted_scenario(
        sweep, tmp_path, safety={"failsafe": {"enabled": False}, "ssa": {"fresh_age": 100.0}}
    )
    log = _run(sc, dropouts=[(4.0, 5.0)])
    assert _min_avoided(log) < D_MIN - 0.02


def test_ghost_skeleton_does_not_blind_the_filter(sweep: np.ndarray, tmp_path: Path) -> None:
    """A ghost (the worker's copy 0.7 m to the side, listed first) in every frame for 2 s
    (3.5-5.5 s) while the free hand sweeps: it is a second person in the estimate, the
    worker's track stays on the worker and the distance to the real worker is what it is
    without the ghost (within 1 cm; measured 0.140 m both: at this 1.6 m/s sweep plain SSA
    with lambda = 0.05 comes that close on clean data, issue 12 item 3)."""
    clean = _min_avoided(_run(scripted_scenario(sweep, tmp_path)))
    log = _run(scripted_scenario(sweep, tmp_path), ghosts=[(3.5, 5.5, np.array([0.0, 0.7, 0.0]))])
    assert log.meta["degraded"]["several_people_ticks"] > 0
    assert log.meta["degraded"]["failsafe_takeovers"] == 0
    assert _min_avoided(log) >= clean - 0.01


def test_task_resumes_and_completes_after_a_dropout() -> None:
    """A 1 s dropout in the middle of a short task (blocks 1-3, simulated worker): the
    fail-safe retreats, holds, resumes after the confirmed re-acquisition and the task
    completes."""
    sc = Scenario.preset("short")
    log = _run(sc, dropouts=[(6.0, 7.0)])
    d = log.meta["degraded"]
    assert d["failsafe_takeovers"] >= 1
    assert d["failsafe_confirm_ticks"] > 0
    assert log["failsafe"][-1] == int(FailSafeMode.NORMAL)
    assert log.completed
    assert _min_avoided(log) >= D_MIN - 0.02


def test_sweep_script_is_within_the_envelope(sweep: np.ndarray) -> None:
    """The scripted sweep moves no keypoint faster than the filter's 2 m/s envelope."""
    v = np.linalg.norm(np.diff(sweep, axis=0), axis=2) * FPS
    assert v.max() <= 2.0
