"""The realism-check pipeline: fault handling, speed statistics on known signals, the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.experiments import realism
from proact.human.motion import Segment
from proact.human.recorded import read_recording

DATA = Path(__file__).parents[1] / "data" / "human_assembly"
SHARED = Path(__file__).parents[2] / ".." / "shared" / "data" / "human_assembly_data"


def test_clean_track_drops_nan_and_glitches_and_reanchors() -> None:
    """NaN frames and single-frame jumps > 0.1 m are dropped; a lasting offset is re-anchored."""
    p = np.zeros((40, 3))
    p[:, 0] = np.linspace(0.0, 0.39, 40)  # 0.3 m/s at 30 Hz
    p[10] = np.nan
    p[20, 1] += 0.25  # one-frame glitch
    p[30:, 2] += 0.5  # the tracker jumps for good
    q = realism.clean_track(p)
    bad = ~np.isfinite(q).all(axis=1)
    assert bad[10] and bad[20] and not bad[19] and not bad[21]
    assert bad[30:35].all() and not bad[36:].any()
    v = realism.track_speeds(q)
    assert np.nanmax(v) == pytest.approx(0.3, abs=1e-9)  # no speed across a fault


def test_stats_of_a_known_movement() -> None:
    """One minimum-jerk reach of 0.4 m in 0.8 s between rests: peak 0.94 m/s (smoothed a bit
    lower), one movement, pauses before and after of the known length."""
    seg = Segment(1.0, 0.8, np.zeros(3), np.array([0.4, 0.0, 0.0]))
    t = np.arange(0, 3.0, 1 / 30)
    p = np.stack([seg.pos(x) for x in t])
    s = realism.motion_stats([realism.track_speeds(realism.smooth_track(p))])
    assert s.peaks.size == 1
    assert 0.85 < s.peak_median <= 1.875 * 0.4 / 0.8 + 1e-9
    assert s.pauses.size == 2
    assert s.pauses.max() == pytest.approx(3.0 - 1.8, abs=0.25)


def test_recorded_excerpts_go_through_without_nan_speeds() -> None:
    """The recorded excerpts (NaN rows, jumps) give finite statistics, glitch speeds removed."""
    tracks = []
    for f in sorted(DATA.glob("*.txt")):
        rec = read_recording(f)
        tracks += [rec.point("l_wrist"), rec.point("r_wrist")]
    raw = [realism.track_speeds(p) for p in tracks]
    assert max(np.nanmax(v) for v in raw) > 3.0  # glitches are in the data ...
    s = realism._stats_of(tracks)
    assert np.isfinite(s.speeds).all() and s.speeds.max() < 3.0  # ... and out of the stats
    assert 0.0 < s.dropped_fraction < 0.1
    assert 1e-4 < realism.estimate_noise_sd(tracks) < 0.02


def test_noise_estimate_recovers_white_noise() -> None:
    """The second-difference estimate returns the sd of white noise added to a smooth track."""
    rng = np.random.default_rng(0)
    t = np.arange(0, 60, 1 / 30)
    p = np.stack([0.1 * np.sin(0.5 * t), 0.05 * np.cos(0.3 * t), 0 * t], axis=1)
    sd = realism.estimate_noise_sd([p + rng.normal(0, 0.002, p.shape)])
    assert sd == pytest.approx(0.002, rel=0.05)


def test_cli_writes_timing_and_skips_without_data(tmp_path: Path) -> None:
    """Without the data folder the realism part is skipped cleanly; timing.csv is written."""
    rows = realism.run_timing(tmp_path, n_workers=2, seed=1)
    assert (
        (tmp_path / "timing.csv").exists()
        and rows[1][1].startswith("task")
        and rows[1][0].startswith("baseline")
    )
    assert realism.run_realism(tmp_path / "absent", tmp_path) is None
    assert not (tmp_path / "realism.csv").exists()


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data/human_assembly_data not present")
def test_realism_on_the_shared_data(tmp_path: Path) -> None:
    """The full comparison runs on one recorded subset and writes the table and the plot."""
    sub = tmp_path / "data" / "Task1" / "Human1"
    sub.mkdir(parents=True)
    (sub / "trial1.txt").write_text((SHARED / "Task1" / "Human1" / "trial1.txt").read_text())
    rows = realism.run_realism(tmp_path / "data", tmp_path / "out", n_workers=1, seed=0)
    assert rows is not None and rows[0][1] == "recorded"
    assert (tmp_path / "out" / "realism.csv").exists()
    assert (tmp_path / "out" / "realism.png").stat().st_size > 10_000
