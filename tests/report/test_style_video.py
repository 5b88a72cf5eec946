"""The palette (one colour per surface, 13 distinguishable intention classes), the plots'
input checks and the GIF/MP4 export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from proact.cli import app
from proact.container import surface_of_block
from proact.report import animation_frames, plot_progress, plot_time_bars, write_video
from proact.report.style import SURFACE_COLORS, intention_label, intention_style, surface_color
from proact.report.video import ReportError
from proact.sim import EpisodeLog


def test_13_intention_classes_have_distinct_styles_tied_to_their_surface() -> None:
    styles = [intention_style(k) for k in range(13)]
    assert len(set(styles)) == 13
    for k in range(1, 13):
        assert styles[k][0] == SURFACE_COLORS[surface_of_block(k) - 1]
        assert intention_label(k).endswith(f"(S{surface_of_block(k)})")
    # the three blocks of a surface differ in line style and in marker
    for s in range(4):
        group = styles[1 + 3 * s : 4 + 3 * s]
        assert len({g[1] for g in group}) == 3 and len({g[2] for g in group}) == 3
    assert len(set(SURFACE_COLORS)) == 4
    with pytest.raises(ValueError, match=r"0\.\.12"):
        intention_style(13)
    with pytest.raises(ValueError, match="surface"):
        surface_color(5)


def test_comparison_plots_need_an_episode(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least one"):
        plot_time_bars({}, tmp_path / "x.png")
    with pytest.raises(ValueError, match="at least one"):
        plot_progress({}, tmp_path / "x.png")


@pytest.fixture(scope="module")
def log(short_log: EpisodeLog) -> EpisodeLog:
    return short_log


def test_gif_has_one_frame_per_sampled_instant_and_moves(log: EpisodeLog, tmp_path: Path) -> None:
    out = write_video(log, tmp_path / "ep.gif", fps=2.0, speed=8.0)
    expected = len(animation_frames(log, fps=2.0 / 8.0)["frames"])
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == expected
        im.seek(0)
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert first.shape == (480, 640, 3)
    assert np.count_nonzero(np.any(first != last, axis=2)) > 500  # the scene changed


def test_video_bad_format_and_missing_ffmpeg_are_one_line_errors(
    log: EpisodeLog, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(ReportError, match=r"ep\.avi: video format must be one of gif, mp4"):
        write_video(log, tmp_path / "ep.avi")
    monkeypatch.setattr("proact.report.video.shutil.which", lambda name: None)
    with pytest.raises(ReportError, match="MP4 needs an ffmpeg"):
        write_video(log, tmp_path / "ep.mp4")
    with pytest.raises(ReportError, match="fps and speed must be > 0"):
        write_video(log, tmp_path / "ep.gif", fps=0.0)


def test_report_command_rejects_a_bad_video_format_before_any_work(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["report", str(tmp_path), "--video", "--video-format", "avi"])
    assert res.exit_code == 1
    assert "--video-format: must be one of gif, mp4, got 'avi'" in res.output
