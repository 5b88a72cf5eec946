"""The Study type: every registered study has a command line and two sizes; one runner runs
a study's jobs and hands the results, in job order, to its analysis."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from proact.errors import ConfigError
from proact.experiments import STUDY_NAMES, get_study, run_study
from proact.experiments.common import StudyOptions, write_csv
from proact.experiments.runner import Engine, EpisodeResult, Job
from proact.experiments.study import Sizes, Study, options_parser, parse_args, run
from proact.sim.scenario import vary

from .conftest import TINY


def test_every_study_is_registered() -> None:
    assert set(STUDY_NAMES) == {
        "table1",
        "ablation",
        "robustness",
        "safety",
        "redteam",
        "controllers",
        "recorded",
        "realism",
        "intention",
        "sizes",
        "trials",
    }
    assert all(get_study(name).name == name for name in STUDY_NAMES)


@pytest.mark.parametrize("name", STUDY_NAMES)
def test_every_study_has_options_and_a_quick_size(name: str) -> None:
    """Every study parses the common options and its own; its quick size is another, smaller
    design than the full one."""
    study = get_study(name)
    parser = options_parser(study)
    flags = {a for action in parser._actions for a in action.option_strings}
    common = {"--out", "--quick", "--jobs", "--scheduler", "--local-cluster", "--dashboard"}
    assert common | {o.flag for o in study.options} == flags
    assert study.design.quick != study.design.full
    assert parse_args(study, ["--quick"])[0] == study.design.quick


def test_a_study_module_runs_as_a_program() -> None:
    """`python -m proact.experiments.<name>` is a thin wrapper of `proact study <name>`: the
    same help, the same one-line errors."""
    res = subprocess.run(
        [sys.executable, "-m", "proact.experiments.robustness", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "Usage: proact study" in res.stdout and "--local-cluster" in res.stdout
    res = subprocess.run(
        [sys.executable, "-m", "proact.experiments.safety", "--seeds", "x"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 1
    assert "--seeds: invalid int value: 'x'" in res.stdout and "Traceback" not in res.stderr


def test_command_line_options_resize_the_full_design_only() -> None:
    table1 = get_study("table1")
    d, opts = parse_args(table1, ["--jobs", "3", "--population-workers", "4", "--time-limit", "90"])
    assert (d.paper_workers, d.population_workers, d.time_limit) == (5, 4, 90.0)
    assert opts.engine == Engine(workers=3) and opts.out.parent == Path("runs")
    assert opts.out.name.startswith("table1-")
    d, opts = parse_args(table1, ["--quick", "--population-workers", "4", "--local-cluster"])
    assert d == table1.design.quick and opts.engine.dask == "local"
    assert not opts.engine.dashboard
    safety = get_study("safety")
    assert parse_args(safety, ["--seeds", "3"])[0].seeds == (0, 1, 2)
    assert parse_args(safety, [])[0] == safety.design.full  # the defaults change nothing
    realism = get_study("realism")
    d, opts = parse_args(realism, ["--workers", "5", "--out", "x"])
    assert (d.timing_workers, d.realism_workers, opts.out) == (20, 5, Path("x"))


def test_intention_config_file_applies_to_either_size(tmp_path: Path) -> None:
    f = tmp_path / "study.yaml"
    f.write_text("n_test_workers: 3\nmethods: [plain]\n")
    study = get_study("intention")
    for argv in (["--config", str(f)], ["--quick", "--config", str(f)]):
        d, _ = parse_args(study, argv)
        assert d.n_test_workers == 3 and d.methods == ("plain",)


def test_bad_engine_options_are_refused() -> None:
    with pytest.raises(ConfigError, match="scheduler address"):
        parse_args(get_study("table1"), ["--scheduler", "nonsense"])
    with pytest.raises(ConfigError, match="not both"):
        parse_args(get_study("table1"), ["--scheduler", "tcp://127.0.0.1:1", "--local-cluster"])
    with pytest.raises(ConfigError, match="proact study table1: unrecognized arguments: --seeds"):
        parse_args(get_study("table1"), ["--seeds", "3"])


def test_run_study_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no study 'nope'"):
        run_study("nope", out=tmp_path)
    with pytest.raises(ConfigError, match="not both"):
        run_study("table1", out=tmp_path, scheduler="tcp://127.0.0.1:1", local_cluster=True)
    with pytest.raises(ConfigError, match="--population-workers: invalid int value"):
        run_study("table1", out=tmp_path, options=["--population-workers", "many"])


@dataclass(frozen=True)
class _Design:
    seeds: tuple[int, ...]
    time_limit: float


@dataclass(frozen=True)
class _Seen:
    """What the tiny study's analysis was given."""

    results: list[EpisodeResult[Any]]
    design: _Design
    out: Path


def test_the_runner_runs_a_tiny_study_end_to_end(tmp_path: Path) -> None:
    """A study of two 0.5 s episodes through `run`, in a 2-process pool: the analysis gets the
    results in job order (seeds 3, 1), with their tags, the design and the folder."""
    seen: list[_Seen] = []

    def jobs(d: _Design) -> list[Job[None]]:
        sc = vary(TINY, {"time_limit": d.time_limit})
        return [Job(sc, s) for s in d.seeds]

    def analyse(results: list[EpisodeResult[None]], d: _Design, out: Path) -> dict[str, Any]:
        seen.append(_Seen(results, d, out))
        write_csv(out / "episodes.csv", [r.row() for r in results])
        return {"episodes": len(results)}

    study = Study("tiny", Sizes(_Design((3, 1), 0.5), _Design((0,), 0.3)), jobs, analyse)
    opts = StudyOptions(tmp_path / "tiny", Engine(workers=2), verbose=False)
    out = run(study, study.design.full, opts)
    assert out == tmp_path / "tiny"
    (got,) = seen
    assert got.design == study.design.full and got.out == out
    assert [r.record.seed for r in got.results] == [3, 1]
    assert all(r.tags is None for r in got.results)
    assert [r.record.duration for r in got.results] == [pytest.approx(0.5, abs=0.03)] * 2
    lines = (out / "episodes.csv").read_text().splitlines()
    assert lines[0].startswith("system,controller,seed,") and len(lines) == 3


def test_a_study_without_episodes_goes_straight_to_its_analysis(tmp_path: Path) -> None:
    """`jobs` may be empty (realism, intention): the analysis runs with no results."""
    seen: list[int] = []

    def analyse(results: list[EpisodeResult[None]], d: int, out: Path) -> dict[str, Any]:
        seen.append(len(results))
        (out / "summary.json").write_text(json.dumps({"d": d}))
        return {}

    study = Study("none", Sizes(2, 1), lambda d: [], analyse)
    run(study, 1, StudyOptions(tmp_path, verbose=False))
    assert seen == [0] and json.loads((tmp_path / "summary.json").read_text()) == {"d": 1}


def test_a_study_with_later_rounds_gets_every_round_in_order(tmp_path: Path) -> None:
    """`Study.more` is called after each round with the results so far until it returns no
    jobs (here: seed 2 after seed 5, then seed 4 after seed 2, then none); the analysis sees
    the three results in round order."""
    calls: list[list[int]] = []

    def jobs(d: _Design) -> list[Job[None]]:
        return [Job(vary(TINY, {"time_limit": d.time_limit}), d.seeds[0])]

    def more(d: _Design, results: list[EpisodeResult[None]]) -> list[Job[None]]:
        seeds = [r.record.seed for r in results]
        calls.append(seeds)
        nxt = {1: 2, 2: 4}.get(len(seeds))
        return [] if nxt is None else [Job(vary(TINY, {"time_limit": d.time_limit}), nxt)]

    seen: list[list[int]] = []

    def analyse(results: list[EpisodeResult[None]], d: _Design, out: Path) -> dict[str, Any]:
        seen.append([r.record.seed for r in results])
        return {}

    study = Study("rounds", Sizes(_Design((5,), 0.2), _Design((5,), 0.1)), jobs, analyse, more=more)
    run(study, study.design.full, StudyOptions(tmp_path, Engine(workers=0), verbose=False))
    assert calls == [[5], [5, 2], [5, 2, 4]]
    assert seen == [[5, 2, 4]]
