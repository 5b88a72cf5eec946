"""The episode runner: same results whichever engine runs the episodes, in job order."""

from __future__ import annotations

import importlib.util
from dataclasses import fields, replace

import numpy as np
import pytest

from proact.errors import ConfigError
from proact.experiments.runner import (
    Engine,
    EpisodeRecord,
    EpisodeResult,
    Job,
    result_from_log,
    run_jobs,
    same_results,
)
from proact.sim import run_episode
from proact.sim.scenario import vary

from .conftest import TINY, tiny_jobs

HAS_DASK = importlib.util.find_spec("distributed") is not None


def test_serial_pool_and_dask_give_identical_results(tiny_results: list[EpisodeResult]) -> None:
    """A 2-process pool and a 2-worker local Dask cluster (single-threaded workers) give the
    same results bit for bit (metrics, surface/block times, per-tick profiles), in job order;
    the serial in-process run (this process's threading) agrees to 1e-9."""
    pool = run_jobs(tiny_jobs(), engine=Engine(workers=2))
    assert [r.tags.trial for r in pool] == [r.record.seed for r in pool] == [0, 1]
    if HAS_DASK:
        dask = run_jobs(tiny_jobs(), engine=Engine(workers=2, dask="local"))
        assert [r.tags.trial for r in dask] == [0, 1]
        assert all(same_results(a, b) for a, b in zip(pool, dask, strict=True))
    for a, b in zip(pool, tiny_results, strict=True):
        assert a.profile is not None and b.profile is not None
        np.testing.assert_allclose(a.profile.d_avoided, b.profile.d_avoided, atol=1e-9)
        assert a.record.n_inserted == b.record.n_inserted


def test_different_seeds_give_different_episodes(tiny_results: list[EpisodeResult]) -> None:
    """same_results is not trivially true: the two seeds' episodes differ."""
    a, b = tiny_results
    assert not same_results(a, b)
    assert a.profile is not None and b.profile is not None
    assert not np.array_equal(a.profile.d_avoided, b.profile.d_avoided, equal_nan=True)


def test_same_results_detects_a_changed_metric(tiny_results: list[EpisodeResult]) -> None:
    a = tiny_results[0]
    rec = replace(a.record, min_distance_avoided=a.record.min_distance_avoided + 1e-12)
    assert not same_results(a, replace(a, record=rec))
    assert not same_results(a, replace(a, tags=replace(a.tags, worker=1)))
    rec2 = replace(a.record, wall_time=-1.0)  # wall time is not part of the result
    assert same_results(a, replace(a, record=rec2))


def test_result_of_a_job_matches_the_log_of_the_same_episode(
    tiny_results: list[EpisodeResult],
) -> None:
    """run_job is run_episode + result_from_log, the job's tags kept beside the record; the
    CSV row is the tags' fields, then the record's."""
    log = run_episode(scenario=TINY, seed=0)
    ref = result_from_log(log, tiny_results[0].tags, keep_profile=True)
    assert same_results(ref, tiny_results[0])
    assert ref.profile is not None
    assert ref.profile.t.shape == log["t"].shape
    assert ref.record.duration == pytest.approx(log.duration)
    row = ref.row()
    assert list(row)[:5] == ["population", "worker", "trial", "system", "controller"]
    assert list(row)[3:] == [f.name for f in fields(EpisodeRecord)]
    assert row["seed"] == 0 and row["duration"] == ref.record.duration


def test_job_can_save_its_log(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from proact.sim import EpisodeLog

    job = Job(vary(TINY, {"time_limit": 0.5}), 3, log_dir=tmp_path / "ep")
    (res,) = run_jobs([job], engine=Engine(workers=0))
    log = EpisodeLog.load(tmp_path / "ep")
    assert log.meta["seed"] == 3
    assert res.tags is None and res.row()["seed"] == 3
    assert res.record.duration == pytest.approx(log.duration)


def test_engine_rejects_bad_settings() -> None:
    with pytest.raises(ConfigError, match="workers"):
        Engine(workers=-1)
    with pytest.raises(ConfigError, match="scheduler address"):
        Engine(dask="127.0.0.1:8786")
    assert Engine(workers=3).label == "process pool (3 single-threaded processes)"
    assert Engine(workers=0).label == "serial, in this process"
    assert "LocalCluster" in Engine(workers=2, dask="local").label


def test_no_jobs_no_results() -> None:
    assert run_jobs([], engine=Engine(workers=2)) == []
