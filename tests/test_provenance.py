"""The build a study's results come from is written into them."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

import proact
from proact.experiments.common import study_doc, write_json, write_summary
from proact.provenance import build_info, build_line, git_commit


def test_build_info_names_version_commit_and_libraries():
    b = build_info()
    assert b["proact"] == proact.__version__
    assert b["numpy"] == np.__version__
    assert b["commit"]  # a hash, or "unknown (...)" outside a checkout
    assert b["commit"] in build_line(b) and b["proact"] in build_line(b)


def test_git_commit_outside_a_checkout_says_unknown(tmp_path: Path):
    assert git_commit(tmp_path).startswith("unknown")


def test_git_commit_of_a_checkout_is_its_head(tmp_path: Path):
    def git(*args: str) -> str:
        out = subprocess.run(["git", "-C", str(tmp_path), *args], capture_output=True, text=True)
        return out.stdout.strip()

    git("init", "-q")
    (tmp_path / "a.txt").write_text("a")
    git("add", "a.txt")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "a")
    head = git("rev-parse", "HEAD")
    if not head:  # no git on this machine: git_commit says so
        assert git_commit(tmp_path).startswith("unknown")
        return
    assert git_commit(tmp_path) == head
    (tmp_path / "a.txt").write_text("b")
    assert git_commit(tmp_path) == head + " (+ local changes)"


def test_study_documents_and_summaries_carry_the_build(tmp_path: Path):
    doc = study_doc("x", True, rows=[])
    assert doc["build"] == build_info() and list(doc)[:4] == ["study", "quick", "when", "build"]
    write_json(tmp_path / "summary.json", doc)
    assert (
        json.loads((tmp_path / "summary.json").read_text())["build"]["proact"] == proact.__version__
    )
    write_summary(tmp_path, ["# x"])
    assert (tmp_path / "summary.md").read_text().rstrip().endswith(build_line())
