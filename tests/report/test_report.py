"""The HTML report: plots, the 3-D view's frames, provenance, the comparison episodes, and the
page rendering in headless Chromium (script runs, no console error, the 3-D canvas drawn)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import proact
from proact.container import ContainerModel
from proact.report import (
    animation_frames,
    animation_html,
    build_report,
    container_poses,
    load_comparisons,
    provenance,
)
from proact.report.style import AVOIDED_COLOR, SURFACE_COLORS
from proact.sim import EpisodeLog

PLOTS = (
    "safety.png",
    "distance.png",
    "estimate.png",
    "joints.png",
    "intention.png",
    "timeline.png",
    "time_bars.png",
    "progress.png",
    "task_graph.png",
)


@pytest.fixture(scope="module")
def log(short_log: EpisodeLog) -> EpisodeLog:
    return short_log


@pytest.fixture(scope="module")
def baseline(short_baseline: EpisodeLog) -> EpisodeLog:
    return short_baseline


@pytest.fixture(scope="module")
def report_dir(
    log: EpisodeLog, baseline: EpisodeLog, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    folder = tmp_path_factory.mktemp("report")
    build_report(log, folder, compare={"baseline": baseline})
    return folder


def test_report_folder_has_page_plots_log_and_the_comparison(report_dir: Path) -> None:
    for name in ("index.html", *PLOTS):
        f = report_dir / name
        assert f.is_file() and f.stat().st_size > 1000, name
        if name.endswith(".png"):
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert EpisodeLog.load(report_dir).meta["seed"] == 0
    again = load_comparisons(report_dir)
    assert list(again) == ["baseline"]
    assert again["baseline"].meta["system"] == "baseline"
    assert again["baseline"].meta["seed"] == 0


def test_page_has_no_external_resources(report_dir: Path) -> None:
    page = (report_dir / "index.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    for img in re.findall(r'<img src="([^"]+)"', page):
        assert (report_dir / img).is_file()


def test_page_states_provenance_and_the_scenario_as_yaml(report_dir: Path, log: EpisodeLog) -> None:
    """Version, commit, seed and date are on the page; its YAML is the scenario that ran."""
    page = (report_dir / "index.html").read_text()
    rows = dict(provenance(log))
    assert rows["proact version"] == proact.__version__
    assert rows["seed"] == "0"
    assert re.fullmatch(
        r"[0-9a-f]{40}( \(\+ local changes\))?|unknown \(.*\)",
        rows["proact commit (writing this page)"],
    )
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d", rows["report written (UTC)"])
    for label in ("proact version", "proact commit (writing this page)", "seed"):
        assert f"<th>{label}</th>" in page
    m = re.search(r'<pre id="scenario-yaml">(.*?)</pre>', page, re.S)
    assert m is not None
    import html as _html

    assert yaml.safe_load(_html.unescape(m.group(1))) == log.meta["scenario"]
    # the summary has a column per episode
    assert "<th>proactive (this episode)</th><th>baseline</th>" in page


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
    np.testing.assert_allclose(data["holes"], ContainerModel().hole_positions().ravel(), atol=6e-4)
    avoided = set(log.meta["avoided_parts"])
    assert data["human_avoided"] == [p in avoided for p in log.meta["parts"]]
    assert data["human_d_min"] == [log.meta["d_min"][p] for p in log.meta["parts"]]
    json.dumps(data)  # plain data
    with pytest.raises(ValueError, match="fps"):
        animation_frames(log, fps=0.0)


def test_container_pose_agrees_with_the_logged_container_capsule(log: EpisodeLog) -> None:
    """The box drawn from FK of the logged q sits where the simulation's container capsule
    was: its centre at the capsule's midpoint, its z axis along the capsule's axis."""
    names = list(log.meta["robot_capsule_names"])
    c = names.index("container")
    idx = np.arange(0, len(log["t"]), 17)
    poses = container_poses(log, idx)
    caps = log["robot_capsules"][idx, c]  # (n, 2, 3)
    np.testing.assert_allclose(poses[:, :3, 3], caps.mean(axis=1), atol=1e-9)
    axis = caps[:, 1] - caps[:, 0]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    np.testing.assert_allclose(poses[:, :3, 2], axis, atol=1e-9)
    # rotations are proper
    for T in poses:
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def _run_chromium(browser: str, profile: Path, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=2000",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def _console_errors(stderr: str) -> list[str]:
    return [
        line
        for line in stderr.splitlines()
        if "CONSOLE" in line and ("Uncaught" in line or "Error" in line)
    ]


def test_report_renders_in_headless_chromium_without_script_errors(
    report_dir: Path, tmp_path: Path
) -> None:
    """The page loads, its player script runs (it marks the frame count and how much of the
    3-D canvas it drew), no script or console error."""
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium installed (apt-get install chromium) - cannot render the page")
    res = _run_chromium(
        browser, tmp_path / "profile", "--dump-dom", (report_dir / "index.html").resolve().as_uri()
    )
    assert res.returncode == 0, res.stderr[-2000:]
    dom = res.stdout
    assert 'id="summary"' in dom
    m = re.search(r'data-frames="(\d+)"', dom)
    assert m is not None and int(m.group(1)) > 10, "the animation script did not run"
    drawn = re.search(r'data-drawn="([0-9.]+)"', dom)
    assert drawn is not None and float(drawn.group(1)) > 0.05, "the 3-D canvas is (nearly) blank"
    error = re.search(r'<html[^>]*data-script-error="([^"]*)"', dom)
    assert error is None, f"script error: {error.group(1) if error else ''}"
    assert not _console_errors(res.stderr), _console_errors(res.stderr)


def _hex(c: str) -> np.ndarray:
    return np.array([int(c[i : i + 2], 16) for i in (1, 3, 5)])


def test_3d_view_pixels_show_the_arm_the_container_and_the_worker(
    log: EpisodeLog, tmp_path: Path
) -> None:
    """A screenshot of the player: the 3-D canvas (top 540 px) is not blank and shows the
    avoided parts' red and a container surface's colour."""
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium installed (apt-get install chromium) - cannot render the page")
    page = tmp_path / "player.html"
    page.write_text(
        '<!DOCTYPE html><html><head><meta charset="utf-8"></head>'
        '<body style="margin:0">' + animation_html(animation_frames(log)) + "</body></html>",
        encoding="utf-8",
    )
    shot = tmp_path / "shot.png"
    res = _run_chromium(
        browser,
        tmp_path / "profile",
        "--window-size=1000,1100",
        "--hide-scrollbars",
        f"--screenshot={shot}",
        page.resolve().as_uri(),
    )
    assert res.returncode == 0 and shot.is_file(), res.stderr[-2000:]
    assert not _console_errors(res.stderr), _console_errors(res.stderr)
    px = np.asarray(Image.open(shot).convert("RGB"))[2:538, 2:958].reshape(-1, 3).astype(int)
    background = np.all(px == (251, 251, 253), axis=1)
    assert background.mean() < 0.95, "the 3-D canvas is blank"
    assert len(np.unique(px, axis=0)) > 100

    def near(color: str) -> int:
        return int(np.count_nonzero(np.abs(px - _hex(color)).max(axis=1) <= 6))

    assert near(AVOIDED_COLOR) > 300, "no avoided (red) body part drawn"
    assert max(near(c) for c in SURFACE_COLORS) > 50, "no container surface drawn"


def test_estimate_error_is_measured_against_the_next_ticks_truth(log: EpisodeLog) -> None:
    """`estimate_error` against a loop over ticks with `BodyModel.segments` (a second
    implementation), and the contract's covering bound holds on this episode."""
    from proact.human.body import BodyModel
    from proact.report import estimate_error

    err, bound = estimate_error(log)
    n = len(log["t"])
    assert err.shape == bound.shape == (n, len(log.meta["parts"]))
    body = BodyModel()
    axes = log["estimate_axes"]
    for k in range(0, n - 1, 23):
        a, b, _ = body.segments(log["keypoints"][k + 1])
        ref = np.maximum(
            np.linalg.norm(axes[k, :, 0] - a, axis=1), np.linalg.norm(axes[k, :, 1] - b, axis=1)
        )
        np.testing.assert_allclose(err[k], ref, rtol=0, atol=1e-12, equal_nan=True)
    assert np.isnan(err[-1]).all()
    ok = np.isfinite(err) & np.isfinite(bound)
    assert ok.mean() > 0.9
    assert np.mean(err[ok] <= bound[ok]) > 0.99


def test_planner_statistics_are_on_the_page_and_survive_save_load(
    log: EpisodeLog, report_dir: Path
) -> None:
    from proact.report.html import PLANNER_LABELS, planner_rows

    p = log.meta["planner"]
    assert p["kind"] == "cfs" and p["plans"] >= 1
    assert sum(p["statuses"].values()) == len(p["iterations"])
    assert len(log.timing["planner_solve_times"]) == len(p["iterations"])
    rows = dict(planner_rows(log))
    assert list(rows) == list(PLANNER_LABELS)
    assert rows["plans adopted"] == str(p["plans"])
    again = EpisodeLog.load(report_dir)
    assert again.timing == log.timing and again.meta["planner"] == p
    page = (report_dir / "index.html").read_text()
    assert '<table id="planner">' in page and "CFS iterations per solve" in page
