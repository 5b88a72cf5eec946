"""The studies: their designs (which episodes), their analyses (tables, targets, plots)."""

from __future__ import annotations

import json
import shutil
from dataclasses import fields, replace
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest

from proact.experiments import controllers, recorded, robustness, safety, table1
from proact.experiments.common import StudyOptions
from proact.experiments.runner import Engine, EpisodeRecord, EpisodeResult
from proact.experiments.study import run

DATA = Path(__file__).resolve().parents[1] / "data" / "human_assembly"
T = TypeVar("T")


def _record(system: str, task: float, **changes: Any) -> EpisodeRecord:
    """An episode record with every metric 0 (or NaN for the times), then `changes`."""
    values: dict[str, Any] = {f.name: 0 for f in fields(EpisodeRecord)}
    values.update(
        system=system, controller="ssa", task_time=task, completed=bool(np.isfinite(task))
    )
    values.update(changes)
    return EpisodeRecord(**values)


def _fake(tags: T, system: str, task: float, **changes: Any) -> EpisodeResult[T]:
    return EpisodeResult(tags, _record(system, task, **changes), [task / 4] * 4, [task / 12] * 12)


def _population(
    base: float, pro: float, ora: float, n: int = 8
) -> list[EpisodeResult[table1.Unit]]:
    rng = np.random.default_rng(0)
    out = []
    for w in range(n):
        f = 1.0 + 0.1 * rng.standard_normal()  # worker speed shared by the three systems
        for s, t in (("baseline", base), ("proactive", pro), ("oracle", ora)):
            out.append(_fake(table1.Unit("population", w, 0), s, t * f))
    return out


def test_table1_design_is_paired_across_systems() -> None:
    """Full design: 3 systems x (5 workers x 2 trials + 50 workers); every system sees the
    same (worker, layout, seed) triples; the 50 workers have 50 different layouts."""
    jobs = table1.jobs(table1.STUDY.design.full)
    assert len(jobs) == 3 * (5 * 2 + 50)
    by_system: dict[str, list[tuple[Any, ...]]] = {}
    for j in jobs:
        key = (
            j.tags.population,
            j.tags.worker,
            j.tags.trial,
            j.seed,
            j.scenario.layout.seed,
            j.scenario.worker.index,
            j.scenario.worker.model,
        )
        by_system.setdefault(j.scenario.system, []).append(key)
    assert set(by_system) == set(table1.SYSTEMS)
    assert by_system["baseline"] == by_system["proactive"] == by_system["oracle"]
    pop = [k for k in by_system["baseline"] if k[0] == "population"]
    assert len({k[4] for k in pop}) == 50 and {k[5] for k in pop} == set(range(50))
    paper = [k for k in by_system["baseline"] if k[0] == "paper"]
    assert {(k[1], k[2]) for k in paper} == {(w, t) for w in range(5) for t in range(2)}
    assert all(k[6] == "population" for k in by_system["baseline"])


def test_table1_analysis_reports_reduction_gap_and_targets(tmp_path: Path) -> None:
    """Baseline 100 s, proactive 75 s, oracle 74 s: 25% reduction, 1.4% above the oracle,
    both targets met; the tables carry the paper's numbers beside ours."""
    doc = table1.analyse(_population(100.0, 75.0, 74.0), table1.STUDY.design.full, tmp_path)
    comp = doc["comparison"]["population"]
    assert comp["reduction_vs_baseline"]["value"] == pytest.approx(0.25, abs=1e-9)
    assert comp["gap_to_oracle"]["value"] == pytest.approx(75 / 74 - 1, abs=1e-9)
    lo, hi = comp["reduction_vs_baseline"]["ci95_lo"], comp["reduction_vs_baseline"]["ci95_hi"]
    assert lo == pytest.approx(0.25) and hi == pytest.approx(0.25)  # exact ratio in every unit
    t = doc["targets"]
    assert t["reduction_ge_15pct"]["met"] and t["within_2pct_of_oracle"]["met"]
    assert t["every_episode_completes"]["met"]
    row = next(r for r in doc["rows"] if r.level == "surface" and r.system == "baseline")
    assert row.n == 8 * 4 and row.paper_mean == 18.62
    header = (tmp_path / "table1.csv").read_text().splitlines()[0]
    assert header.split(",") == [f.name for f in fields(table1.Table1Row)]
    for f in ("table1.csv", "episodes.csv", "summary.json", "summary.md", "table1.png"):
        assert (tmp_path / f).is_file()
    assert "MET" in (tmp_path / "summary.md").read_text()
    json.loads((tmp_path / "summary.json").read_text())  # valid JSON (NaN written as null)


def test_table1_targets_missed_are_reported_as_missed(tmp_path: Path) -> None:
    res = _population(100.0, 90.0, 70.0)
    res[0] = replace(res[0], record=replace(res[0].record, task_time=float("nan"), completed=False))
    doc = table1.analyse(res, table1.STUDY.design.full, tmp_path)
    t = doc["targets"]
    assert not t["reduction_ge_15pct"]["met"]
    assert not t["within_2pct_of_oracle"]["met"]
    assert not t["every_episode_completes"]["met"]
    assert doc["comparison"]["population"]["complete_units"] == 7
    assert "MISSED" in (tmp_path / "summary.md").read_text()


def test_controller_study_covers_every_controller_with_both_systems() -> None:
    jobs = controllers.jobs(controllers.STUDY.design.full)
    pairs = {(j.scenario.safety.controller, j.scenario.system) for j in jobs}
    assert pairs == {(c, s) for c in controllers.CONTROLLERS for s in controllers.SYSTEMS}
    assert all(j.tags.ctrl == j.scenario.safety.controller for j in jobs)


def test_controller_rows_aggregate_per_controller_and_system() -> None:
    ssa = controllers.Ctrl("ssa")
    res = [
        _fake(
            ssa,
            "proactive",
            60.0,
            min_distance_avoided=0.4,
            contacts_allowed=1,
            filter_modified_fraction=0.1,
            filter_infeasible_ticks=0,
        ),
        _fake(
            ssa,
            "proactive",
            70.0,
            min_distance_avoided=0.3,
            contacts_allowed=0,
            filter_modified_fraction=0.3,
            filter_infeasible_ticks=2,
        ),
    ]
    (row,) = controllers.summary_rows(res)
    assert row.task_time_mean == 65.0 and row.min_distance_avoided == 0.3
    assert row.min_distance_avoided_mean == pytest.approx(0.35)
    assert row.contacts_allowed == 1 and row.infeasible_ticks == 2
    assert row.filter_modified_fraction == pytest.approx(0.2)


def test_robustness_design_varies_orders_layouts_and_workers() -> None:
    jobs = robustness.jobs(robustness.STUDY.design.full)
    groups = {g: [j for j in jobs if j.tags.group == g] for g in robustness.GROUPS}
    orders = {j.scenario.worker.params.get("surface_order") for j in groups["preferences"]}
    assert len(orders) == 4 and None not in orders
    assert len({j.scenario.layout.seed for j in groups["layouts"]}) == 6
    assert {j.scenario.worker.index for j in groups["workers"]} == set(range(8))
    assert all(j.scenario.worker.model == "population" for j in groups["workers"])
    for g in groups.values():  # each variant under both systems, same seed
        by_variant: dict[str, set[tuple[str, int]]] = {}
        for j in g:
            by_variant.setdefault(j.tags.variant, set()).add((j.scenario.system, j.seed))
        assert all(len(v) == 2 and len({s for _, s in v}) == 1 for v in by_variant.values())


def test_robustness_rows_give_the_ratio_to_the_baseline_of_the_group() -> None:
    v = robustness.Variant("layouts", "layout 0")
    res = [_fake(v, "baseline", 80.0), _fake(v, "baseline", 100.0), _fake(v, "proactive", 72.0)]
    base, pro = robustness.summary_rows(res)
    assert (base.system, base.episodes, base.task_time_mean) == ("baseline", 2, 90.0)
    assert base.ratio_to_baseline == 1.0 and pro.ratio_to_baseline == pytest.approx(0.8)


def test_safety_analysis_writes_profiles_and_table(
    tiny_results: list[EpisodeResult[Any]], tmp_path: Path
) -> None:
    res = [
        replace(r, tags=safety.Case(case, "ssa"))
        for r, case in zip(tiny_results, ("safety_upright", "safety_lean"), strict=True)
    ]
    doc = safety.analyse(res, safety.STUDY.design.full, tmp_path)
    assert [r.case for r in doc["rows"]] == ["safety_upright", "safety_lean"]
    assert doc["rows"][0].min_distance_avoided == res[0].record.min_distance_avoided
    for f in ("safety_upright-ssa.png", "safety_lean-ssa.png", "safety_overview.png"):
        assert (tmp_path / f).stat().st_size > 1000
    assert len((tmp_path / "safety.csv").read_text().splitlines()) == 3


def test_safety_design_uses_every_case_and_both_ssa_variants() -> None:
    jobs = safety.jobs(safety.STUDY.design.full)
    assert {(j.tags.case, j.scenario.safety.controller) for j in jobs} == {
        (c, k) for c in safety.CASES for k in safety.CONTROLLERS
    }
    assert all(j.keep_profile for j in jobs)


def test_recorded_study_skips_cleanly_without_data(tmp_path: Path) -> None:
    """No recordings: no episodes, a note in summary.md and summary.json."""
    design = replace(recorded.STUDY.design.quick, data=tmp_path / "none")
    assert recorded.jobs(design) == []
    out = run(recorded.STUDY, design, StudyOptions(tmp_path / "out", verbose=False))
    assert "skipped" in (out / "summary.md").read_text()
    assert "skipped" in json.loads((out / "summary.json").read_text())


@pytest.mark.skipif(not DATA.is_dir(), reason="tests/data/human_assembly excerpt missing")
def test_recorded_replay_on_an_excerpt(tmp_path: Path) -> None:
    """An excerpt of a real recording (tests/data, MIT) laid out like the data set, run end to
    end through the Study runner: one closed-loop replay (the recording drives the episode)
    and one open-loop replay, distances finite and reported."""
    trial = tmp_path / "data" / "Task1" / "Human1" / "trial1.txt"
    trial.parent.mkdir(parents=True)
    shutil.copy(DATA / "task1_human1_trial1_rows1-120.txt", trial)
    design = replace(recorded.STUDY.design.quick, data=tmp_path / "data")
    (job,) = recorded.jobs(design)
    assert job.scenario.worker.model == "recorded" and job.scenario.worker.file == trial.resolve()
    opts = StudyOptions(tmp_path / "out", engine=Engine(workers=0), verbose=False)
    out = run(recorded.STUDY, design, opts)
    doc = json.loads((out / "summary.json").read_text())
    cl = doc["closed_loop"]["ssa"]
    assert cl["replays"] == 1 and np.isfinite(cl["min_distance_avoided"])
    assert doc["open_loop"]["replays"] == 1 and doc["open_loop"]["frames"] == 120
    for f in ("closed_loop.csv", "open_loop.csv", "summary.md"):
        assert (out / f).is_file()
