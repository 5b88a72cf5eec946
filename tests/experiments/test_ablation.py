"""The ablation study and the named populations: designs (paired triples, each row's
switches, tuning apart from evaluation) and the analysis (paired reductions, the network's
share) on results with known answers."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from proact.errors import ConfigError
from proact.experiments import ablation, table1
from proact.experiments.common import POPULATIONS, population
from proact.experiments.runner import EpisodeRecord, EpisodeResult
from proact.experiments.study import parse_args
from proact.human.population import POPULATION_SEEDS, sample_population
from proact.sim import Scenario


def _record(system: str, task: float, wait: float = 0.0) -> EpisodeRecord:
    values: dict[str, Any] = {f.name: 0 for f in fields(EpisodeRecord)}
    values.update(
        system=system,
        controller="ssa",
        task_time=task,
        worker_wait_time=wait,
        completed=bool(np.isfinite(task)),
        reaches=12,
        reaches_recognised=9,
        lead_time_mean=0.5,
    )
    return EpisodeRecord(**values)


def _results(
    times: dict[str, list[float]], waits: dict[str, float] | None = None
) -> list[EpisodeResult[ablation.Unit]]:
    out = []
    for row, ts in times.items():
        system = ablation.row_spec(row).system
        for w, t in enumerate(ts):
            out.append(
                EpisodeResult(
                    ablation.Unit("evaluation", w, row),
                    _record(system, t, (waits or {}).get(row, 0.0)),
                    [t / 4] * 4,
                    [t / 12] * 12,
                    first_block_times=[t / 8] * 4,
                )
            )
    return out


def _key(job: Any) -> tuple[Any, ...]:
    s = job.scenario
    return (job.tags.worker, job.seed, s.layout.seed, s.worker.index, s.worker.population_seed)


def test_every_row_runs_the_same_worker_layout_seed_triples() -> None:
    """Full design: 11 rows x 20 workers, the same triples in every row; each row's system and
    policy switches as documented (the shipped policy is the scenario's, untouched; the rows
    before "goal" decide on the argmax class, "goal" and the shipped one on the goal's summed
    probability, the rows before "no_cue" turn on `threshold` and `k` like any goal; the rows
    from "paper" to "no_cue" run the network alone, the shipped one with the reach cue)."""
    jobs = ablation.jobs(ablation.STUDY.design.full)
    assert len(jobs) == len(ablation.ROWS) * 20
    by_row: dict[str, list[tuple[Any, ...]]] = {}
    for j in jobs:
        by_row.setdefault(j.tags.row, []).append(_key(j))
    keys = list(by_row.values())
    assert all(k == keys[0] for k in keys) and len(set(keys[0])) == 20
    shipped = Scenario.preset("table1").policy
    pol = {j.tags.row: j.scenario.policy for j in jobs}
    sysname = {j.tags.row: j.scenario.system for j in jobs}
    assert sysname["baseline"] == "baseline" and sysname["oracle"] == "oracle"
    assert pol["proactive"] == shipped and pol["oracle"] == shipped
    paper = pol["paper"]
    assert (paper.threshold, paper.k, paper.anticipate, paper.preposition) == (0, 1, False, False)
    hyst = pol["hysteresis"]
    assert (hyst.threshold, hyst.k) == (shipped.threshold, shipped.k)
    assert not hyst.anticipate and not hyst.preposition
    assert pol["anticipation"].anticipate and not pol["anticipation"].preposition
    same_turn = {"display_threshold": None, "display_k": None}
    assert pol["preposition"] == shipped.with_changes({"aggregate": "class", **same_turn})
    assert pol["goal"] == shipped.with_changes(same_turn)
    assert shipped.aggregate == "goal"
    assert (shipped.display_threshold, shipped.display_k) == (0.6, 1)
    for r in ("paper", "hysteresis", "anticipation", "preposition"):
        assert pol[r].aggregate == "class", r
        assert (pol[r].display_threshold, pol[r].display_k) == (None, None), r
    assert pol["no_network"] == shipped.with_changes({"intention": "other"})
    assert pol["no_held"] == shipped.with_changes({"held_block": False})
    assert pol["no_cue"] == shipped
    cue = {j.tags.row: j.scenario.reach_cue.enabled for j in jobs}
    assert cue["proactive"] and cue["no_network"] and cue["no_held"]
    for r in ("paper", "hysteresis", "anticipation", "preposition", "goal", "no_cue"):
        assert not cue[r], r


def test_tuning_and_evaluation_populations_share_no_worker_layout_or_seed() -> None:
    """The two named populations: different worker seeds (no equal member among the first
    50), disjoint layout seeds and episode seeds for the sizes the studies use."""
    ev, tu = POPULATIONS["evaluation"], POPULATIONS["tuning"]
    assert ev.population_seed == POPULATION_SEEDS["evaluation"] == 0
    assert tu.population_seed == POPULATION_SEEDS["tuning"] == 1000
    n = 200
    for f in ("layout", "seed"):
        a = {getattr(ev, f)(i) for i in range(n)} | {ev.paper_layout(k) for k in range(10)}
        b = {getattr(tu, f)(i) for i in range(n)} | {tu.paper_layout(k) for k in range(10)}
        if f == "seed":
            a |= {ev.paper_seed(w, k) for w in range(10) for k in range(10)}
            b |= {tu.paper_seed(w, k) for w in range(10) for k in range(10)}
        assert not a & b, f
    wa = sample_population(50, np.random.default_rng(ev.population_seed))
    wb = sample_population(50, np.random.default_rng(tu.population_seed))
    assert not {p.model_dump_json() for p in wa} & {p.model_dump_json() for p in wb}


def test_population_member_does_not_depend_on_the_population_size() -> None:
    """Member i is the same whether 10 or 60 members are drawn (so > 50 workers can be run)."""
    for seed in POPULATION_SEEDS.values():
        small = sample_population(10, np.random.default_rng(seed))
        large = sample_population(60, np.random.default_rng(seed))
        assert small == large[:10]


def test_evaluation_population_keeps_the_table1_triples() -> None:
    """The evaluation population is Table I's as it always was: paper workers on layouts
    0, 1 with seeds 100 w + k; random-layout worker i on layout 1000 + i with seed 5000 + i."""
    jobs = table1.jobs(table1.STUDY.design.full)
    paper = {
        (j.tags.worker, j.tags.trial): (j.scenario.layout.seed, j.seed)
        for j in jobs
        if j.tags.population == "paper"
    }
    assert paper == {(w, k): (k, 100 * w + k) for w in range(5) for k in range(2)}
    pop = {
        j.tags.worker: (j.scenario.layout.seed, j.seed, j.scenario.worker.population_seed)
        for j in jobs
        if j.tags.population == "population"
    }
    assert pop == {i: (1000 + i, 5000 + i, 0) for i in range(50)}
    tuning = table1.jobs(table1.Table1Design(population="tuning"))
    assert {j.scenario.worker.population_seed for j in tuning} == {1000}


def test_population_option_and_rows_option_parse_and_refuse_bad_names() -> None:
    d, _ = parse_args(ablation.STUDY, ["--quick", "--population", "tuning", "--rows", "paper,k_1"])
    assert d.quick and d.population == "tuning" and d.rows == ("paper", "k_1")
    d, _ = parse_args(ablation.STUDY, ["--workers", "3"])
    assert d.workers == 3 and d.population == "evaluation" and d.rows == ablation.DEFAULT_ROWS
    d, _ = parse_args(table1.STUDY, ["--population", "tuning"])
    assert d.population == "tuning"
    for argv in (["--population", "holdout"], ["--rows", "paper,nonsense"]):
        with pytest.raises(ConfigError, match="no "):
            parse_args(ablation.STUDY, argv)
    with pytest.raises(ConfigError, match="no population 'x'"):
        population("x")
    with pytest.raises(ConfigError, match="no ablation row"):
        ablation.AblationDesign(rows=("paper", "bogus"))
    with pytest.raises(ConfigError, match="workers"):
        ablation.AblationDesign(workers=0)


def test_analysis_gives_paired_reductions_and_the_network_share(tmp_path: Path) -> None:
    """Baseline 100 s, the shipped row 80 s, constant 'other' 90 s, oracle 75 s in every
    unit: 20 % reduction (CI collapses on it), 20 s saved, network share (90-80)/(90-75);
    waits 6 / 3 / 2 s (other / network / oracle): wait share (6-3)/(6-2)."""
    n = 6
    times = {r: [0.0] * n for r in ablation.DEFAULT_ROWS}
    for w in range(n):
        f = 1.0 + 0.05 * w  # a per-worker speed shared by every row
        for r, t in (
            ("baseline", 100.0),
            ("paper", 95.0),
            ("hysteresis", 92.0),
            ("anticipation", 85.0),
            ("preposition", 83.0),
            ("proactive", 80.0),
            ("no_network", 90.0),
            ("no_held", 88.0),
            ("oracle", 75.0),
        ):
            times[r][w] = t * f
    waits = {"no_network": 6.0, "proactive": 3.0, "oracle": 2.0}
    doc = ablation.analyse(_results(times, waits), ablation.STUDY.design.full, tmp_path)
    rows = {r.row: r for r in doc["rows"]}
    pro = rows["proactive"]
    assert pro.worker_wait_mean == pytest.approx(3.0) and rows["baseline"].worker_wait_mean == 0
    wait_share = doc["network_share_wait"]
    assert wait_share["value"] == pytest.approx(0.75) and wait_share["ci95_hi"] == pytest.approx(
        0.75
    )
    assert pro.reduction_vs_baseline == pytest.approx(0.2, abs=1e-12)
    assert pro.reduction_ci95_lo == pytest.approx(0.2) and pro.reduction_ci95_hi == pytest.approx(
        0.2
    )
    assert pro.saved_vs_baseline == pytest.approx(20.0 * np.mean(1 + 0.05 * np.arange(n)))
    assert pro.units == n and pro.completed == n
    assert pro.reach_recall == pytest.approx(0.75)
    assert np.isnan(rows["baseline"].reduction_vs_baseline) and np.isnan(
        rows["baseline"].reach_recall
    )
    assert pro.block_time_first_mean == pytest.approx(pro.task_time_mean / 8)
    assert pro.block_time_between_mean == pytest.approx(pro.task_time_mean / 12)
    share = doc["network_share"]
    assert share["value"] == pytest.approx(10.0 / 15.0, abs=1e-12) and share["units"] == n
    assert share["ci95_lo"] == pytest.approx(10.0 / 15.0)
    for f in ("ablation.csv", "episodes.csv", "summary.json", "summary.md", "ablation.png"):
        assert (tmp_path / f).is_file()
    json.loads((tmp_path / "summary.json").read_text())
    md = (tmp_path / "summary.md").read_text()
    assert "evaluation" in md and "network's share" in md and "0.67" in md and "0.75" in md


def test_incomplete_units_leave_the_paired_set_and_share_is_nan_without_oracle_gain(
    tmp_path: Path,
) -> None:
    """A unit one row did not complete drops out of the paired means; when perfect
    intention is no faster than the constant 'other', the share is undefined (NaN)."""
    n = 4
    times = {r: [80.0] * n for r in ablation.DEFAULT_ROWS}
    times["baseline"] = [100.0] * n
    times["paper"][2] = float("nan")
    doc = ablation.analyse(_results(times), ablation.STUDY.design.full, tmp_path)
    rows = {r.row: r for r in doc["rows"]}
    assert rows["paper"].completed == n - 1 and rows["proactive"].units == n - 1
    assert doc["paired_units"] == [0, 1, 3]
    assert rows["proactive"].reduction_vs_baseline == pytest.approx(0.2)
    assert np.isnan(doc["network_share"]["value"])


def test_network_share_of_means() -> None:
    x = np.array([[90.0, 80.0, 75.0], [100.0, 100.0, 90.0]])
    assert ablation.network_share(x) == pytest.approx((95 - 90) / (95 - 82.5))
    assert np.isnan(ablation.network_share(np.array([[80.0, 79.0, 81.0]])))
