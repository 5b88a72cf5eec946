"""The intention study's new parts: early accuracy and the closed-loop run of a model."""

from __future__ import annotations

from typing import Any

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
def test_closed_loop_runs_the_proactive_system_with_the_model(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """One tuning worker with the shipped model: the episode is the proactive `table1` one of
    that worker and layout, it completes, and the figures are `summarize`'s of that episode."""
    import proact.sim.episode as episode
    from proact.sim.metrics import summarize

    runs = []
    real = episode.run_episode

    def spy(**kw: Any) -> Any:
        log = real(**kw)
        runs.append((kw["scenario"], log))
        return log

    monkeypatch.setattr(episode, "run_episode", spy)
    cfg = IntentionStudyConfig(
        closed_loop_workers=1, closed_loop_population_seed=1000, closed_loop_layout_seed=9000
    )
    c = closed_loop(None, cfg)
    assert len(runs) == 1
    sc, log = runs[0]
    assert sc.system == "proactive" and sc.intention_model is None
    assert (sc.worker.model, sc.worker.index, sc.worker.population_seed) == ("population", 0, 1000)
    assert sc.layout.seed == 9000
    ref = summarize(log)
    assert c.completed == 1.0
    assert c.recall == ref["reaches_recognised"] / ref["reaches"]
    assert c.tick_accuracy == ref["prediction_accuracy_reach"]
    assert c.lead_mean_s == pytest.approx(ref["lead_time_mean"])
    assert c.task_time_s == ref["task_time"]
