"""The command line and the docs agree: every command, study and option the CLI has is in the
docs, every option the docs name exists, and the docs site builds strict."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from typer.main import get_command
from typer.testing import CliRunner

from proact.cli import app
from proact.experiments.study import STUDY_NAMES, get_study, options_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
runner = CliRunner()

pytestmark = pytest.mark.skipif(not DOCS.is_dir(), reason="docs/ not present (installed package)")


def _flags(command: str, secondary: bool = False) -> set[str]:
    """The long options of `proact COMMAND` (with `secondary`, also the `--no-X` forms of the
    boolean flags)."""
    cmd = get_command(app).commands[command]  # type: ignore[attr-defined]
    opts = (o for p in cmd.params for o in (*p.opts, *(p.secondary_opts if secondary else ())))
    return {o for o in opts if o.startswith("--")}


def test_every_command_and_its_options_are_in_the_cli_reference() -> None:
    text = (DOCS / "reference" / "cli.md").read_text()
    commands = set(get_command(app).commands)  # type: ignore[attr-defined]
    assert {"demo", "report", "study", "train", "bench"} <= commands
    for name in commands - {"version"}:
        assert f"proact {name}" in text
        for flag in _flags(name) - {"--help"}:
            assert flag in text, f"{flag} of proact {name} is not in docs/reference/cli.md"
    assert "--version" in text


def test_every_study_and_its_own_options_are_in_the_study_guide() -> None:
    text = (DOCS / "studies.md").read_text()
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `(\w+)` \|.*$", text, re.M)}
    for name in STUDY_NAMES:
        assert name in rows, f"study {name} is not in docs/studies.md"
        for o in get_study(name).options:
            assert o.flag in rows[name], f"{name} {o.flag} is not in its docs/studies.md row"
    for flag in ("--quick", "--out", "--jobs", "--scheduler", "--local-cluster", "--dashboard"):
        assert f"`{flag}" in text
        assert flag in _flags("study")
    common = options_parser(get_study("table1"), common=True)
    assert "--local-cluster" in {s for a in common._actions for s in a.option_strings}


def test_options_the_docs_use_exist() -> None:
    """Every `proact train/study ... --flag` written in the docs is a real option."""
    study_flags = _flags("study") | {
        o.flag for name in STUDY_NAMES for o in get_study(name).options
    }
    known = {"train": _flags("train"), "study": study_flags, "demo": _flags("demo", True)}
    for page in DOCS.rglob("*.md"):
        for line in page.read_text().splitlines():
            m = re.search(r"proact (train|study|demo)\b(.*)", line)
            if not m:
                continue
            for flag in re.findall(r"(--[a-z][a-z-]*)", m.group(2)):
                assert flag in known[m.group(1)] | {"--help"}, f"{page.name}: {line.strip()}"


def test_study_help_lists_every_study() -> None:
    res = runner.invoke(app, ["study", "--help"])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    for name in STUDY_NAMES:
        assert f"{name}:" in text
    assert "--seeds" in text and "--population-workers" in text


def test_train_help_says_pgd_is_the_default() -> None:
    res = runner.invoke(app, ["train", "--help"])
    text = " ".join(res.output.split())
    assert "PGD by default" in text and "--overwrite-default" in text


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="mkdocs not installed")
def test_the_docs_site_builds_strict(tmp_path: Path) -> None:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    res = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "site" / "howto" / "own-arm" / "index.html").is_file()
