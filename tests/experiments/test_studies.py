"""The studies: their designs (which episodes), their analyses (tables, targets, plots) and
the study registry."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from proact.errors import ConfigError
from proact.experiments import STUDIES, controllers, recorded, robustness, run_study, safety, table1
from proact.experiments.common import StudyOptions
from proact.experiments.runner import Engine, EpisodeResult

DATA = Path(__file__).resolve().parents[1] / "data" / "human_assembly"


def _fake(system: str, pop: str, worker: int, task: float, **extra: Any) -> EpisodeResult:
    rec: dict[str, Any] = {
        "population": pop,
        "worker": worker,
        "trial": 0,
        "system": system,
        "task_time": task,
        "completed": bool(np.isfinite(task)),
        "contacts_avoided": 0,
        "standins": "",
    }
    rec.update(extra)
    return EpisodeResult(rec, [task / 4] * 4, [task / 12] * 12)


def _population(base: float, pro: float, ora: float, n: int = 8) -> list[EpisodeResult]:
    rng = np.random.default_rng(0)
    out = []
    for w in range(n):
        f = 1.0 + 0.1 * rng.standard_normal()  # worker speed shared by the three systems
        for s, t in (("baseline", base), ("proactive", pro), ("oracle", ora)):
            out.append(_fake(s, "population", w, t * f))
    return out


def test_table1_design_is_paired_across_systems() -> None:
    """Full design: 3 systems x (5 workers x 2 trials + 50 workers); every system sees the
    same (worker, layout, seed) triples; the 50 workers have 50 different layouts."""
    jobs = table1.jobs(quick=False)
    assert len(jobs) == 3 * (5 * 2 + 50)
    by_system: dict[str, list[tuple[Any, ...]]] = {}
    for j in jobs:
        key = (
            j.tags["population"],
            j.tags["worker"],
            j.tags["trial"],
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
    """Baseline 100 s, proactive 75 s, oracle 72 s: 25% reduction, 4.2% above the oracle,
    both targets met; the tables carry the paper's numbers beside ours."""
    doc = table1.analyse(_population(100.0, 75.0, 72.0), tmp_path)
    comp = doc["comparison"]["population"]
    assert comp["reduction_vs_baseline"]["value"] == pytest.approx(0.25, abs=1e-9)
    assert comp["gap_to_oracle"]["value"] == pytest.approx(75 / 72 - 1, abs=1e-9)
    lo, hi = comp["reduction_vs_baseline"]["ci95_lo"], comp["reduction_vs_baseline"]["ci95_hi"]
    assert lo == pytest.approx(0.25) and hi == pytest.approx(0.25)  # exact ratio in every unit
    t = doc["targets"]
    assert t["reduction_ge_20pct"]["met"] and t["within_5pct_of_oracle"]["met"]
    assert t["every_episode_completes"]["met"]
    row = next(r for r in doc["rows"] if r["level"] == "surface" and r["system"] == "baseline")
    assert row["n"] == 8 * 4 and row["paper_mean"] == 18.62
    for f in ("table1.csv", "episodes.csv", "summary.json", "summary.md", "table1.png"):
        assert (tmp_path / f).is_file()
    assert "MET" in (tmp_path / "summary.md").read_text()
    json.loads((tmp_path / "summary.json").read_text())  # valid JSON (NaN written as null)


def test_table1_targets_missed_are_reported_as_missed(tmp_path: Path) -> None:
    res = _population(100.0, 90.0, 70.0)
    res[0] = replace(
        res[0], record={**res[0].record, "task_time": float("nan"), "completed": False}
    )
    doc = table1.analyse(res, tmp_path)
    t = doc["targets"]
    assert not t["reduction_ge_20pct"]["met"]
    assert not t["within_5pct_of_oracle"]["met"]
    assert not t["every_episode_completes"]["met"]
    assert doc["comparison"]["population"]["complete_units"] == 7
    assert "MISSED" in (tmp_path / "summary.md").read_text()


def test_controller_study_covers_every_controller_with_both_systems() -> None:
    jobs = controllers.jobs(quick=False)
    pairs = {(j.scenario.safety.controller, j.scenario.system) for j in jobs}
    assert pairs == {(c, s) for c in controllers.CONTROLLERS for s in controllers.SYSTEMS}
    assert all(j.tags["ctrl"] == j.scenario.safety.controller for j in jobs)


def test_controller_rows_aggregate_per_controller_and_system() -> None:
    res = [
        _fake(
            "proactive",
            "-",
            0,
            60.0,
            ctrl="ssa",
            min_distance_avoided=0.4,
            contacts_avoided_time=0.0,
            contacts_allowed=1,
            filter_modified_fraction=0.1,
            filter_infeasible_ticks=0,
        ),
        _fake(
            "proactive",
            "-",
            1,
            70.0,
            ctrl="ssa",
            min_distance_avoided=0.3,
            contacts_avoided_time=0.0,
            contacts_allowed=0,
            filter_modified_fraction=0.3,
            filter_infeasible_ticks=2,
        ),
    ]
    (row,) = controllers.summary_rows(res)
    assert row["task_time_mean"] == 65.0 and row["min_distance_avoided"] == 0.3
    assert row["min_distance_avoided_mean"] == pytest.approx(0.35)
    assert row["contacts_allowed"] == 1 and row["infeasible_ticks"] == 2
    assert row["filter_modified_fraction"] == pytest.approx(0.2)


def test_robustness_design_varies_orders_layouts_and_workers() -> None:
    jobs = robustness.jobs(quick=False)
    groups = {g: [j for j in jobs if j.tags["group"] == g] for g in robustness.GROUPS}
    orders = {j.scenario.worker.params.get("surface_order") for j in groups["preferences"]}
    assert len(orders) == 4 and None not in orders
    assert len({j.scenario.layout.seed for j in groups["layouts"]}) == 6
    assert {j.scenario.worker.index for j in groups["workers"]} == set(range(8))
    assert all(j.scenario.worker.model == "population" for j in groups["workers"])
    for g in groups.values():  # each variant under both systems, same seed
        by_variant: dict[str, set[tuple[str, int]]] = {}
        for j in g:
            by_variant.setdefault(j.tags["variant"], set()).add((j.scenario.system, j.seed))
        assert all(len(v) == 2 and len({s for _, s in v}) == 1 for v in by_variant.values())


def test_safety_analysis_writes_profiles_and_table(
    tiny_results: list[EpisodeResult], tmp_path: Path
) -> None:
    res = [
        replace(r, record={**r.record, "case": case, "ctrl": "ssa"})
        for r, case in zip(tiny_results, ("safety_upright", "safety_lean"), strict=True)
    ]
    doc = safety.analyse(res, tmp_path)
    assert [r["case"] for r in doc["rows"]] == ["safety_upright", "safety_lean"]
    assert doc["rows"][0]["min_distance_avoided"] == res[0].record["min_distance_avoided"]
    for f in ("safety_upright-ssa.png", "safety_lean-ssa.png", "safety_overview.png"):
        assert (tmp_path / f).stat().st_size > 1000
    assert len((tmp_path / "safety.csv").read_text().splitlines()) == 3


def test_safety_design_uses_every_case_and_both_ssa_variants() -> None:
    jobs = safety.jobs(quick=False)
    assert {(j.tags["case"], j.scenario.safety.controller) for j in jobs} == {
        (c, k) for c in safety.CASES for k in safety.CONTROLLERS
    }
    assert all(j.keep_profile for j in jobs)


def test_recorded_study_skips_cleanly_without_data(tmp_path: Path) -> None:
    out = recorded.run(StudyOptions(tmp_path / "out", quick=True, verbose=False), tmp_path / "none")
    assert "skipped" in (out / "summary.md").read_text()


@pytest.mark.skipif(not DATA.is_dir(), reason="tests/data/human_assembly excerpt missing")
def test_recorded_replay_on_an_excerpt(tmp_path: Path) -> None:
    """An excerpt of a real recording (tests/data, MIT) laid out like the data set: one
    closed-loop replay and one open-loop replay, distances finite and reported."""
    trial = tmp_path / "data" / "Task1" / "Human1" / "trial1.txt"
    trial.parent.mkdir(parents=True)
    shutil.copy(DATA / "task1_human1_trial1_rows1-120.txt", trial)
    opts = StudyOptions(tmp_path / "out", quick=True, engine=Engine(workers=0), verbose=False)
    out = recorded.run(opts, tmp_path / "data")
    doc = json.loads((out / "summary.json").read_text())
    cl = doc["closed_loop"]["ssa"]
    assert cl["replays"] == 1 and np.isfinite(cl["min_distance_avoided"])
    assert doc["open_loop"]["replays"] == 1 and doc["open_loop"]["frames"] == 120
    assert "worker" not in doc["standins"]  # the recording itself drove the episode


def test_registry_and_run_study_errors(tmp_path: Path) -> None:
    assert {"table1", "robustness", "safety", "controllers", "recorded"} <= set(STUDIES)
    with pytest.raises(ConfigError, match="no study 'nope'"):
        run_study("nope", out=tmp_path)
    with pytest.raises(ConfigError, match="not both"):
        run_study("table1", out=tmp_path, scheduler="tcp://127.0.0.1:1", local_cluster=True)


def test_study_command_line_options() -> None:
    """`python -m proact.experiments.<study>` options map onto StudyOptions and the engine."""
    from proact.experiments.common import study_args

    def extra(ap: Any) -> None:
        ap.add_argument("--seeds", type=int, default=3)

    opts, a = study_args("x", ["--jobs", "3", "--time-limit", "90", "--seeds", "1"], extra)
    assert opts.engine == Engine(workers=3) and not opts.quick
    assert a.time_limit == 90.0 and a.seeds == 1 and opts.out == Path("runs") / "x"
    opts, _ = study_args("x", ["--quick", "--dask", "local"], extra)
    assert opts.quick and opts.engine.dask == "local"
    with pytest.raises(ConfigError):
        study_args("x", ["--dask", "nonsense"], extra)


@pytest.mark.parametrize(
    "name", ["table1", "robustness", "safety", "controllers", "recorded", "intention", "realism"]
)
def test_every_study_runs_as_a_module(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """`python -m proact.experiments.<name> --help` prints its usage (regression: robustness and
    recorded had no entry point and did nothing, silently, with exit code 0)."""
    import importlib

    mod = importlib.import_module(f"proact.experiments.{name}")
    with pytest.raises(SystemExit) as exc:
        mod.main(["--help"])
    assert exc.value.code == 0
    assert f"proact.experiments.{name}" in capsys.readouterr().out
