"""Shared fixtures: a few very short real episodes (run once per test session)."""

from __future__ import annotations

import pytest

from proact.experiments.runner import Engine, EpisodeResult, Job, run_jobs
from proact.experiments.table1 import Unit
from proact.sim import Scenario
from proact.sim.scenario import vary

TINY = vary(Scenario.preset("short"), {"time_limit": 4.0})


def tiny_jobs() -> list[Job[Unit]]:
    """Two jobs tagged with a study's own tags type (it must travel to the worker and back)."""
    return [Job(TINY, seed, tags=Unit("tiny", 0, seed), keep_profile=True) for seed in (0, 1)]


@pytest.fixture(scope="session")
def tiny_results() -> list[EpisodeResult[Unit]]:
    """Two 4 s proactive episodes (seeds 0 and 1), run serially, with profiles."""
    return run_jobs(tiny_jobs(), engine=Engine(workers=0))
