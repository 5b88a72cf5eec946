"""Episodes: they complete, are reproducible bit for bit, stop at the time limit, round-trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.sim import EpisodeLog, LogError, Scenario, run_episode
from proact.sim.episode import ARRAY_FIELDS

SHORT = Scenario.preset("short")


@pytest.fixture(scope="module")
def short_log() -> EpisodeLog:
    return run_episode(scenario=SHORT, seed=1)


def test_short_episode_completes_with_every_block_inserted(short_log: EpisodeLog) -> None:
    assert short_log.completed
    inserted = [e["block"] for e in short_log.events if e["kind"] == "insert" and e["accepted"]]
    assert sorted(inserted) == [1, 2, 3]
    assert short_log["n_inserted"][-1] == 3


def test_log_arrays_have_one_row_per_tick(short_log: EpisodeLog) -> None:
    n = len(short_log["t"])
    for k in ARRAY_FIELDS:
        assert short_log[k].shape[0] == n, k
    assert short_log["probs"].shape == (n, 13)
    assert short_log["keypoints"].shape == (n, 9, 3)
    np.testing.assert_allclose(np.diff(short_log["t"]), SHORT.rates.control_dt)
    for k in ("q", "dq", "u", "keypoints", "robot_capsules"):
        assert np.isfinite(short_log[k]).all(), k


@pytest.mark.parametrize("system", ["baseline", "proactive", "oracle"])
def test_same_seed_same_episode_bit_for_bit(system: str) -> None:
    sc = SHORT.with_changes({"system": system, "time_limit": 4.0})
    a = run_episode(scenario=sc, seed=7)
    b = run_episode(scenario=sc, seed=7)
    assert a.arrays.keys() == b.arrays.keys()
    for k in a.arrays:
        assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k
    assert a.events == b.events and a.meta == b.meta


def test_time_limit_gives_an_incomplete_result() -> None:
    sc = SHORT.with_changes({"time_limit": 2.0})
    log = run_episode(scenario=sc, seed=0)
    assert not log.completed
    assert 2.0 <= log.duration < 2.0 + sc.rates.control_dt


def test_robot_respects_its_limits(short_log: EpisodeLog) -> None:
    from proact.container import robot_with_container

    robot = robot_with_container()
    assert np.all(np.abs(short_log["dq"]) <= robot.v_max + 1e-12)
    b = robot.bounded
    assert np.all(short_log["q"][:, b] <= robot.q_max[b] + 1e-12)
    assert np.all(short_log["q"][:, b] >= robot.q_min[b] - 1e-12)


def test_save_and_load_round_trip(short_log: EpisodeLog, tmp_path: Path) -> None:
    short_log.save(tmp_path / "run")
    back = EpisodeLog.load(tmp_path / "run")
    for k in short_log.arrays:
        np.testing.assert_array_equal(back[k], short_log[k])
    assert back.events == short_log.events
    assert back.meta == short_log.meta


def test_a_log_saved_before_the_estimate_fields_loads_with_nan_there(
    short_log: EpisodeLog, tmp_path: Path
) -> None:
    """Logs written before `estimate_axes` / `estimate_bound` existed still load (and report):
    those two arrays come back as NaN of the right shape, everything else unchanged."""
    short_log.save(tmp_path / "run")
    npz = tmp_path / "run" / "episode.npz"
    with np.load(npz) as data:
        old = {k: data[k] for k in data.files if k not in ("estimate_axes", "estimate_bound")}
    np.savez(npz, **old)
    back = EpisodeLog.load(tmp_path / "run")
    n = len(short_log["t"])
    assert back["estimate_axes"].shape == (n, 8, 2, 3)
    assert back["estimate_bound"].shape == (n, 8)
    assert np.isnan(back["estimate_axes"]).all() and np.isnan(back["estimate_bound"]).all()
    np.testing.assert_array_equal(back["q"], short_log["q"])


def test_loading_a_folder_without_a_log_fails_clearly(tmp_path: Path) -> None:
    with pytest.raises(LogError, match=r"episode\.npz"):
        EpisodeLog.load(tmp_path)


def test_baseline_commands_before_reaching() -> None:
    log = run_episode(scenario=SHORT.with_changes({"system": "baseline"}), seed=0)
    kinds = [e["kind"] for e in log.events]
    assert kinds.index("command") < kinds.index("reach_start")
    assert log.completed
