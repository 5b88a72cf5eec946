"""Episodes shared by the report tests (each is run once per test session)."""

from __future__ import annotations

import pytest

from proact.sim import EpisodeLog, Scenario, run_episode


@pytest.fixture(scope="session")
def short_log() -> EpisodeLog:
    """The 'short' preset (3 blocks), proactive, seed 0."""
    return run_episode(scenario=Scenario.preset("short"), seed=0)


@pytest.fixture(scope="session")
def short_baseline() -> EpisodeLog:
    """The same seed run by the baseline system."""
    scenario = Scenario.preset("short").with_changes({"system": "baseline"})
    return run_episode(scenario=scenario, seed=0)
