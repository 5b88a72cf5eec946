"""The repeated-trials study: its rounds (trial k with the memory of trials 1..k-1, same seeds in
both conditions), its analysis on results with known answers, and its real pipeline."""

from __future__ import annotations

import json
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from proact.errors import ConfigError
from proact.experiments import trials
from proact.experiments.common import POPULATIONS, StudyOptions
from proact.experiments.runner import Engine, EpisodeRecord, EpisodeResult
from proact.experiments.study import STUDY_NAMES, parse_args, run
from proact.memory import TrialObservation, WorkerMemory
from proact.task import container_task

G = container_task()
ORDER = (3, 1, 2, 4)  # the surface order every fake trial shows


def _obs(order: tuple[int, ...] = ORDER) -> TrialObservation:
    """Every block reported inserted, surface by surface in `order`, each picked up 2 s before."""
    ins, picks = [], []
    t = 0.0
    for s in order:
        for b in range(3 * s - 2, 3 * s + 1):
            t += 5.0
            picks.append((t - 2.0, b))
            ins.append((t, b, "reported"))
    return TrialObservation(tuple(ins), (), tuple(picks))  # type: ignore[arg-type]


def _record(task: float) -> EpisodeRecord:
    values: dict[str, Any] = {f.name: 0 for f in fields(EpisodeRecord)}
    values.update(system="proactive", controller="ssa", task_time=task, completed=True)
    return EpisodeRecord(**values)


def _result(w: int, k: int, cond: str, task: float) -> EpisodeResult[trials.Unit]:
    return EpisodeResult(
        trials.Unit("evaluation", w, k, cond),
        _record(task),
        [task / 4] * 4,
        [task / 12] * 12,
        first_block_times=[task / 8] * 4,
        observation=_obs(),
    )


def test_first_round_runs_every_trial_without_memory_on_each_workers_station() -> None:
    """Full design: 20 workers x 3 trials, condition 'none', no memory; a worker keeps its
    layout over its trials, trial k has seed seed(w) + 1000 (k - 1) (trial 1: Table I's)."""
    d = trials.STUDY.design.full
    jobs = trials.jobs(d)
    pop = POPULATIONS["evaluation"]
    assert len(jobs) == 20 * 3
    for j in jobs:
        w, k = j.tags.worker, j.tags.trial
        assert j.tags.condition == "none" and j.scenario.memory is None
        assert j.scenario.layout.seed == pop.layout(w) and j.scenario.worker.index == w
        assert j.seed == pop.seed(w) + 1000 * (k - 1)
        assert j.scenario.system == "proactive"
    assert len({j.seed for j in jobs}) == len(jobs)


def test_later_rounds_carry_the_memory_of_the_earlier_trials() -> None:
    """After round 1, trial 2 of each worker runs with the memory learned from its trial 1 (the
    same seed as the none trial 2); after it, trial 3 with trials 1-2; after trial K, none."""
    d = replace(trials.STUDY.design.full, workers=2)
    r1 = [_result(w, k, "none", 80.0) for w in range(2) for k in (1, 2, 3)]
    more = trials.more(d, r1)
    assert [(j.tags.worker, j.tags.trial, j.tags.condition) for j in more] == [
        (0, 2, "memory"),
        (1, 2, "memory"),
    ]
    first = WorkerMemory().observe(_obs(), G)
    assert all(j.scenario.memory == first for j in more)
    none2 = {j.tags.worker: j.seed for j in trials.jobs(d) if j.tags.trial == 2}
    assert all(j.seed == none2[j.tags.worker] for j in more)
    r2 = r1 + [_result(w, 2, "memory", 75.0) for w in range(2)]
    more3 = trials.more(d, r2)
    assert {j.tags.trial for j in more3} == {3}
    assert more3[0].scenario.memory is not None and more3[0].scenario.memory.trials == 2
    assert more3[0].scenario.memory.orders == [["surface3", "surface1", "surface2", "surface4"]] * 2
    r3 = r2 + [_result(w, 3, "memory", 74.0) for w in range(2)]
    assert trials.more(d, r3) == []


def test_analysis_gives_the_paired_reduction_per_trial(tmp_path: Path) -> None:
    """Known answers: none 80 s every trial; memory 72 s in trials 2 and 3 (trial 1 is the
    none episode): reduction 0 in trial 1 and 10 % after; habit hit rate 1 (same order)."""
    d = replace(trials.STUDY.design.full, workers=4)
    res = [_result(w, k, "none", 80.0 + w) for w in range(4) for k in (1, 2, 3)]
    res += [_result(w, k, "memory", 0.9 * (80.0 + w)) for w in range(4) for k in (2, 3)]
    doc = trials.analyse(res, d, tmp_path)
    rows = {r.trial: r for r in doc["rows"]}
    assert rows[1].reduction == pytest.approx(0.0)
    assert rows[2].reduction == pytest.approx(0.1) and rows[3].reduction == pytest.approx(0.1)
    assert rows[2].units == 4 and rows[2].saved == pytest.approx(0.1 * 81.5)
    assert doc["later_pooled"].reduction == pytest.approx(0.1)
    assert doc["ratio_to_trial1"]["memory"][2] == pytest.approx(0.9)
    assert doc["ratio_to_trial1"]["none"][3] == pytest.approx(1.0)
    # transitions with >= 2 open surfaces and data: 3 per memory trial, 8 trials
    assert doc["habit_hits"] == {"hits": 24, "transitions": 24, "rate": 1.0}
    for name in ("summary.json", "summary.md", "episodes.csv", "trials.csv", "trials.png"):
        assert (tmp_path / name).is_file()
    mem = WorkerMemory.load(tmp_path / "memory" / "worker002_after_trial2.json")
    assert mem.trials == 2 and mem.slack() == {f"surface{s}": 2.0 for s in (1, 2, 3, 4)}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["study"] == "trials" and summary["trials"] == 3


def test_habit_hits_counts_only_states_with_data() -> None:
    """A memory of the order 3, 1, 2, 4 against a trial in the order 3, 2, 1, 4: the first guess
    (3) is right; after 3 the memory says 1, the worker took 2 (a miss); after 3, 2 there are no
    data (no guess)."""
    mem = WorkerMemory().observe(_obs(), G)
    assert trials.habit_hits(mem, _obs((3, 2, 1, 4)), G) == (1, 2)
    assert trials.habit_hits(WorkerMemory(), _obs(), G) == (0, 0)


def test_bad_designs_and_options_are_refused() -> None:
    with pytest.raises(ConfigError, match="trials must be in 2"):
        trials.TrialsDesign(trials=1)
    with pytest.raises(ConfigError, match="workers"):
        trials.TrialsDesign(workers=0)
    with pytest.raises(ConfigError, match="population"):
        trials.TrialsDesign(population="nobody")
    with pytest.raises(ConfigError, match="habit-prior"):
        parse_args(trials.STUDY, ["--habit-prior", "lots"])
    d, _ = parse_args(trials.STUDY, ["--workers", "6", "--population", "tuning"])
    assert (d.workers, d.population, d.trials) == (6, "tuning", 3)
    assert "trials" in STUDY_NAMES


@pytest.mark.slow
def test_the_study_runs_end_to_end_on_real_episodes(tmp_path: Path) -> None:
    """One worker, 2 trials of one surface (a short real pipeline: round 1 without memory, round
    2 with the memory of trial 1); the with-memory trial 1 is the none episode by construction."""
    d = replace(trials.STUDY.design.quick, workers=1, blocks=(1, 2, 3), time_limit=30.0)
    out = run(trials.STUDY, d, StudyOptions(tmp_path, Engine(workers=0), verbose=False))
    doc = json.loads((out / "summary.json").read_text())
    assert doc["episodes"] == 3 and doc["quick"] is True
    mem = WorkerMemory.load(out / "memory" / "worker000_after_trial1.json")
    assert mem.trials == 1
    assert mem.orders in ([["surface1"]], [])  # what the robot saw of the one surface
    rows = doc["rows"]
    assert [r["trial"] for r in rows] == [1, 2]
    assert np.isfinite(rows[0]["task_none_mean"]) or rows[0]["completed_none"] == 0
