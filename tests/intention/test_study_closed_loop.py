"""The intention study's new parts: early accuracy and the closed-loop run of a model."""

from __future__ import annotations

import numpy as np
import pytest

from proact.experiments.intention import (
    EARLY_FRACTIONS,
    IntentionStudyConfig,
    _early,
    closed_loop,
)
from proact.intention.evaluate import FRACTIONS, EvalResult


def test_early_accuracy_is_the_mean_over_the_first_half_of_a_reach() -> None:
    acc = {f: f for f in FRACTIONS}  # accuracy equal to the fraction observed
    r = EvalResult(0.5, 0.5, 1, 0.1, 0.1, acc, 0.0, np.zeros((2, 2), dtype=np.int64), np.zeros(1))
    assert _early(r) == pytest.approx(np.mean(EARLY_FRACTIONS)) == pytest.approx(0.3)


@pytest.mark.slow
def test_closed_loop_runs_the_proactive_system_with_the_model() -> None:
    """One tuning worker with the shipped model: the episode completes and every figure is a
    share or a duration of the right size (the same numbers as `summarize` of that episode)."""
    from proact.sim.episode import run_episode
    from proact.sim.metrics import summarize
    from proact.sim.scenario import Scenario, vary

    cfg = IntentionStudyConfig(
        closed_loop_workers=1, closed_loop_population_seed=1000, closed_loop_layout_seed=9000
    )
    c = closed_loop(None, cfg)
    s = vary(
        Scenario.preset("table1"),
        {
            "worker": {"model": "population", "index": 0, "population_seed": 1000},
            "layout": {"seed": 9000},
        },
    )
    ref = summarize(run_episode(scenario=s, seed=0))
    assert c.completed == 1.0
    assert c.recall == ref["reaches_recognised"] / ref["reaches"]
    assert c.tick_accuracy == ref["prediction_accuracy_reach"]
    assert c.lead_mean_s == pytest.approx(ref["lead_time_mean"])
    assert c.task_time_s == ref["task_time"]
