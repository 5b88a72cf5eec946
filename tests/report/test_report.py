"""The HTML report: plots, animation frames, and the page rendering in headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from proact.report import animation_frames, build_report
from proact.sim import EpisodeLog, Scenario, run_episode


@pytest.fixture(scope="module")
def log() -> EpisodeLog:
    return run_episode(scenario=Scenario.preset("short"), seed=0)


@pytest.fixture(scope="module")
def report_dir(log: EpisodeLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("report")
    build_report(log, folder)
    return folder


def test_report_folder_has_page_plots_and_log(report_dir: Path) -> None:
    for name in ("index.html", "timeline.png", "distance.png", "intention.png", "task_graph.png"):
        f = report_dir / name
        assert f.is_file() and f.stat().st_size > 1000, name
        if name.endswith(".png"):
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert EpisodeLog.load(report_dir).meta["seed"] == 0


def test_page_has_no_external_resources(report_dir: Path) -> None:
    page = (report_dir / "index.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    for img in re.findall(r'<img src="([^"]+)"', page):
        assert (report_dir / img).is_file()


def test_animation_frames_follow_the_log(log: EpisodeLog) -> None:
    data = animation_frames(log, fps=10.0)
    frames = data["frames"]
    dt = log.meta["control_dt"]
    step = round(data["dt"] / dt)
    assert abs(data["dt"] - 0.1) <= dt  # about 10 frames per simulated second
    assert len(frames) == -(-len(log["t"]) // step)
    n_caps = len(log.meta["robot_capsule_names"])
    assert all(len(f["robot"]) == n_caps * 6 for f in frames)
    np.testing.assert_allclose(frames[0]["robot"], log["robot_capsules"][0].ravel(), atol=6e-4)
    json.dumps(data)  # plain data


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def test_report_renders_in_headless_chromium_without_script_errors(
    report_dir: Path, tmp_path: Path
) -> None:
    """The page loads, its player script runs (it marks the frame count), no script error."""
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium installed (apt-get install chromium) - cannot render the page")
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=2000",
        "--dump-dom",
        (report_dir / "index.html").resolve().as_uri(),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    dom = res.stdout
    assert 'id="summary"' in dom
    m = re.search(r'data-frames="(\d+)"', dom)
    assert m is not None and int(m.group(1)) > 10, "the animation script did not run"
    error = re.search(r'<html[^>]*data-script-error="([^"]*)"', dom)
    assert error is None, f"script error: {error.group(1) if error else ''}"
    console_errors = [
        line
        for line in res.stderr.splitlines()
        if "CONSOLE" in line and ("Uncaught" in line or "Error" in line)
    ]
    assert not console_errors, console_errors
