"""The `proact` command: help everywhere, demo and report, one clear message for a bad input."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from proact.cli import app
from proact.sim import preset_path

runner = CliRunner()


@pytest.mark.parametrize("cmd", [[], ["demo"], ["report"], ["study"], ["train"], ["bench"]])
def test_help_everywhere(cmd: list[str]) -> None:
    res = runner.invoke(app, [*cmd, "--help"])
    assert res.exit_code == 0, res.output
    assert "Usage" in res.output


def test_demo_writes_a_report_and_report_rebuilds_it(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    res = runner.invoke(app, ["demo", "--scenario", str(preset_path("short")), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "index.html").is_file() and (out / "episode.npz").is_file()
    text = " ".join(res.output.split())
    assert "task time [s]" in text and "report:" in text
    (out / "index.html").unlink()
    res = runner.invoke(app, ["report", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "index.html").is_file()


def test_bad_scenario_file_gives_one_clear_error(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("sistem: proactive\n")
    res = runner.invoke(app, ["demo", "--scenario", str(f), "--out", str(tmp_path / "x")])
    assert res.exit_code == 1
    text = " ".join(res.output.split())
    assert "sistem" in text and "unknown key" in text
    assert "Traceback" not in res.output


def test_report_of_a_folder_without_a_log_fails_clearly(tmp_path: Path) -> None:
    res = runner.invoke(app, ["report", str(tmp_path)])
    assert res.exit_code == 1
    assert "not an episode log" in " ".join(res.output.split())


def test_bench_with_unknown_name_lists_the_benchmarks() -> None:
    res = runner.invoke(app, ["bench", "no_such_bench"])
    assert res.exit_code == 2
    text = " ".join(res.output.split())
    assert "no benchmark" in text or "no benchmarks/ folder" in text


def test_unknown_study_names_the_studies() -> None:
    res = runner.invoke(app, ["study", "nope"])
    assert res.exit_code == 1
    text = " ".join(res.output.split())
    assert "no study 'nope'" in text and "table1" in text and "intention" in text
    assert "Traceback" not in res.output
