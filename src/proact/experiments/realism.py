"""Realism check of the simulated workers against recorded human arm motion; timing calibration.

Recorded: `../shared/data/human_assembly_data` (Intel RealSense D415 + OpenPose, 2 people x
5 LEGO tasks x 2 trials, MIT licence), both wrists, 30 Hz assumed. Simulated: baseline-mode
workers sampled with `proact.human.population.sample_population`, each doing a 12-block
episode in `proact.sim.ideal.standalone_rollout` at 30 Hz, both wrists.

Both go through the same pipeline:

1. Faults (recorded only; a no-op on simulated data): NaN frames are dropped, and so is every
   frame more than 0.1 m from the last kept frame (a tracking glitch: 3 m/s at 30 Hz is not a
   hand); after 5 rejected frames in a row the track re-anchors at the new position. No speed
   is computed across a dropped frame.
2. A centred 5-frame moving average of the positions (within runs of kept frames).
3. Speed = |Δp| · fps between consecutive kept frames.

Metrics: percentiles of the wrist speed; movements = runs of speed > 0.15 m/s lasting >= 0.2 s,
with their peak speed and duration; pauses = runs of speed < 0.05 m/s lasting > 0.2 s, with their
duration and the fraction of time paused. A third column adds sensor noise to the simulated
wrists (white, per axis, sd estimated from the recordings' second differences) before the
pipeline, since OpenPose + depth jitter moves a resting recorded wrist; clean simulated wrists
at rest do not move at all.

The timing table reports the baseline condition's times (`proact.sim.metrics.task_times`)
next to the paper's Table I. Nothing here is tuned to the proactive condition.

Run: ``python -m proact.experiments.realism [--data DIR] [--out DIR] [--workers N] [--seed S]``
(or ``proact study realism``) writes `realism.csv`, `realism.png` and `timing.csv` into
`--out` (default `results/realism`). Without the data folder (`--data`, default
`proact.experiments.common.data_dir()`) the realism part is skipped (with a message) and only
the timing table is written.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.experiments.common import (
    data_dir,
    markdown_table,
    study_doc,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult
from proact.experiments.study import Option, Sizes, Study
from proact.human.body import keypoint_index
from proact.human.population import sample_population
from proact.human.recorded import read_recording
from proact.human.worker import Mode, SimulatedWorker
from proact.layout import sample_block_layout
from proact.sim.ideal import standalone_rollout
from proact.sim.metrics import task_times

__all__ = [
    "PAPER_BASELINE",
    "STUDY",
    "MotionStats",
    "RealismDesign",
    "analyse",
    "clean_track",
    "estimate_noise_sd",
    "motion_stats",
    "recorded_wrist_tracks",
    "run_realism",
    "run_timing",
    "simulated_wrist_tracks",
    "smooth_track",
    "track_speeds",
]

FloatArray = NDArray[np.float64]
log = logging.getLogger("proact.experiments.realism")
FPS = 30.0  # [Hz]
MAX_JUMP = 0.1  # [m] per frame
V_MOVE = 0.15  # [m/s]
V_PAUSE = 0.05  # [m/s]
MIN_MOVE = 0.2  # [s]
MIN_PAUSE = 0.2  # [s]
SPEED_PCTS = (5, 25, 50, 75, 90, 95, 99)

# The paper's Table I, baseline column: mean, std, min, max [s].
PAPER_BASELINE = {
    "task (12 blocks)": (77.80, 11.88, 66.0, 96.0),
    "surface (3 blocks)": (18.62, 2.73, 15.0, 23.0),
    "block (1 block, 1 surface)": (8.64, 1.68, 6.0, 12.0),
}


# ---------------------------------------------------------------------- pipeline (pure)
def clean_track(p: FloatArray, max_jump: float = MAX_JUMP, reanchor: int = 5) -> FloatArray:
    """(T, 3) positions with NaN frames and glitch frames (> `max_jump` [m] from the last kept
    frame) set to NaN; after `reanchor` rejected frames in a row the next frame is kept."""
    q = np.array(p, dtype=np.float64, copy=True)
    last: FloatArray | None = None
    rejected = 0
    for i in range(q.shape[0]):
        if not np.isfinite(q[i]).all():
            q[i] = np.nan
            continue
        if last is not None and np.linalg.norm(q[i] - last) > max_jump and rejected < reanchor:
            q[i] = np.nan
            rejected += 1
            continue
        if rejected >= reanchor:
            q[i - 1] = np.nan  # no speed across the jump
        last = q[i].copy()
        rejected = 0
    return q


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, length) of each run of True in `mask`."""
    m = np.concatenate([[False], mask, [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return [(int(s), int(e - s)) for s, e in zip(starts, ends, strict=True)]


def smooth_track(p: FloatArray, k: int = 5) -> FloatArray:
    """Centred k-frame moving average within runs of finite frames (runs shorter than k: NaN)."""
    out = np.full_like(p, np.nan)
    ok: NDArray[np.bool_] = np.asarray(np.isfinite(p).all(axis=1))
    h = k // 2
    kernel = np.ones(k) / k
    for s, n in _runs(ok):
        if n < k:
            continue
        seg = p[s : s + n]
        sm = np.stack([np.convolve(seg[:, j], kernel, mode="valid") for j in range(3)], axis=1)
        out[s + h : s + h + sm.shape[0]] = sm
    return out


def track_speeds(p: FloatArray, fps: float = FPS) -> FloatArray:
    """(T - 1,) speed [m/s] between consecutive frames; NaN where either frame is NaN."""
    return np.linalg.norm(np.diff(p, axis=0), axis=1) * fps


def estimate_noise_sd(tracks: Sequence[FloatArray]) -> float:
    """Per-axis sd [m] of white position noise, from the median absolute second difference
    (for white noise, Δ²x has sd σ √6; MAD / 0.6745 estimates an sd robustly)."""
    vals = []
    for p in tracks:
        d2 = p[2:] - 2.0 * p[1:-1] + p[:-2]
        vals.append(d2[np.isfinite(d2).all(axis=1)].ravel())
    v = np.concatenate(vals)
    return float(np.median(np.abs(v)) / 0.6745 / math.sqrt(6.0))


@dataclass(frozen=True)
class MotionStats:
    """Summary of wrist motion (see the module docstring for the definitions)."""

    speed_pct: tuple[float, ...]  # [m/s] at SPEED_PCTS
    peak_median: float  # [m/s] median peak speed of movements
    peak_p90: float  # [m/s]
    move_duration_median: float  # [s]
    moves_per_min: float  # [1/min]
    pause_median: float  # [s]
    pause_p90: float  # [s]
    pause_fraction: float  # of the valid time
    dropped_fraction: float  # of the frames: NaN or glitch (step 1 of the pipeline)
    minutes: float  # valid time analysed [min]
    peaks: FloatArray  # all movement peak speeds [m/s]
    pauses: FloatArray  # all pause durations [s]
    speeds: FloatArray  # all speeds [m/s]


def motion_stats(
    speed_tracks: Sequence[FloatArray], fps: float = FPS, dropped_fraction: float = 0.0
) -> MotionStats:
    """`MotionStats` of several (T,) speed series (NaN = unknown, breaks runs)."""
    all_v, peaks, durs, pauses = [], [], [], []
    valid_frames = 0
    paused_frames = 0
    for v in speed_tracks:
        ok = np.isfinite(v)
        valid_frames += int(ok.sum())
        all_v.append(v[ok])
        for s, n in _runs(ok & (v > V_MOVE)):
            if n / fps >= MIN_MOVE:
                peaks.append(float(np.max(v[s : s + n])))
                durs.append(n / fps)
        for _, n in _runs(ok & (v < V_PAUSE)):
            if n / fps > MIN_PAUSE:
                pauses.append(n / fps)
                paused_frames += n
    speeds = np.concatenate(all_v)
    pk, pa = np.array(peaks), np.array(pauses)
    minutes = valid_frames / fps / 60.0

    def pct(x: FloatArray, q: float) -> float:
        return float(np.percentile(x, q)) if x.size else math.nan

    return MotionStats(
        speed_pct=tuple(float(x) for x in np.percentile(speeds, SPEED_PCTS)),
        peak_median=pct(pk, 50),
        peak_p90=pct(pk, 90),
        move_duration_median=pct(np.array(durs), 50),
        moves_per_min=len(peaks) / minutes,
        pause_median=pct(pa, 50),
        pause_p90=pct(pa, 90),
        pause_fraction=paused_frames / max(valid_frames, 1),
        dropped_fraction=dropped_fraction,
        minutes=minutes,
        peaks=pk,
        pauses=pa,
        speeds=speeds,
    )


def _stats_of(tracks: Sequence[FloatArray], fps: float = FPS) -> MotionStats:
    """The whole pipeline (clean, smooth, speed, statistics) on raw (T, 3) tracks."""
    cleaned = [clean_track(p) for p in tracks]
    n = sum(p.shape[0] for p in tracks)
    dropped = sum(int((~np.isfinite(p).all(axis=1)).sum()) for p in cleaned)
    speeds = [track_speeds(smooth_track(p), fps) for p in cleaned]
    return motion_stats(speeds, fps, dropped / max(n, 1))


# ---------------------------------------------------------------------- data sources
def recorded_wrist_tracks(data_dir: Path) -> list[FloatArray]:
    """Both wrists (T, 3) [m] of every recorded trial (raw, faults kept)."""
    files = sorted(Path(data_dir).glob("Task*/Human*/trial*.txt"))
    tracks = []
    for f in files:
        rec = read_recording(f)
        tracks += [rec.point("l_wrist"), rec.point("r_wrist")]
    return tracks


def simulated_wrist_tracks(
    n_workers: int, rng: np.random.Generator, mode: Mode = "baseline"
) -> list[FloatArray]:
    """Both wrists (T, 3) [m] at 30 Hz of `n_workers` sampled workers, one 12-block episode each."""
    pop = sample_population(n_workers, rng)
    kl, kr = keypoint_index("l_wrist"), keypoint_index("r_wrist")
    tracks = []
    for p in pop:
        steps = standalone_rollout(
            SimulatedWorker(p, mode),
            sample_block_layout(rng),
            rng,
            dt=1.0 / FPS,
        )
        k = np.stack([s.keypoints for s in steps])
        tracks += [k[:, kl], k[:, kr]]
    return tracks


# ---------------------------------------------------------------------- experiments
def _rows(stats: dict[str, MotionStats]) -> list[list[str]]:
    names = list(stats)
    rows = [["metric", *names]]
    for i, q in enumerate(SPEED_PCTS):
        rows.append([f"wrist speed p{q} [m/s]", *(f"{stats[n].speed_pct[i]:.3f}" for n in names)])
    for label, attr, fmt in (
        ("movement peak speed median [m/s]", "peak_median", "{:.3f}"),
        ("movement peak speed p90 [m/s]", "peak_p90", "{:.3f}"),
        ("movement duration median [s]", "move_duration_median", "{:.2f}"),
        ("movements per minute", "moves_per_min", "{:.1f}"),
        ("pause duration median [s]", "pause_median", "{:.2f}"),
        ("pause duration p90 [s]", "pause_p90", "{:.2f}"),
        ("fraction of time paused", "pause_fraction", "{:.3f}"),
        ("frames dropped (NaN or > 0.1 m jump)", "dropped_fraction", "{:.4f}"),
        ("minutes analysed", "minutes", "{:.1f}"),
    ):
        rows.append([label, *(fmt.format(getattr(stats[n], attr)) for n in names)])
    return rows


def _plot(stats: dict[str, MotionStats], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 3.8))
    ax = fig.subplots(1, 3)
    for name, s in stats.items():
        v = np.sort(s.speeds)
        ax[0].plot(np.maximum(v, 1e-3), np.linspace(0, 1, v.size), label=name)
        if s.peaks.size:
            ax[1].hist(
                s.peaks, bins=np.linspace(0, 2.0, 41), density=True, histtype="step", label=name
            )
        if s.pauses.size:
            d = np.sort(s.pauses)
            ax[2].plot(d, 1.0 - np.arange(d.size) / d.size, label=name)
    ax[0].set(
        xscale="log", xlabel="wrist speed [m/s]", ylabel="fraction of frames", title="speed CDF"
    )
    ax[1].set(xlabel="peak speed per movement [m/s]", ylabel="density", title="movement peaks")
    ax[2].set(
        xscale="log",
        yscale="log",
        xlabel="pause duration [s]",
        ylabel="P(duration > d)",
        title="pauses (< 0.05 m/s, > 0.2 s)",
    )
    from matplotlib.ticker import LogFormatterSciNotation, NullFormatter, ScalarFormatter

    for a in ax:
        a.grid(alpha=0.3)
    ax[0].xaxis.set_major_formatter(LogFormatterSciNotation())
    ax[2].set_xticks([0.2, 0.5, 1.0, 2.0, 5.0])
    ax[2].xaxis.set_major_formatter(ScalarFormatter())
    for a in (ax[0], ax[2]):
        a.xaxis.set_minor_formatter(NullFormatter())
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def run_realism(
    folder: Path | None, out_dir: Path, *, n_workers: int = 20, seed: int = 0
) -> list[list[str]] | None:
    """Compare simulated and recorded wrist motion; writes realism.csv/png. None if no data
    (`folder` None or absent)."""
    if folder is None or not Path(folder).is_dir():
        log.warning("realism: motion comparison skipped, no recorded data at %s", folder)
        return None
    rng = np.random.default_rng(seed)
    rec = recorded_wrist_tracks(Path(folder))
    sim = simulated_wrist_tracks(n_workers, rng)
    sigma = estimate_noise_sd([clean_track(p) for p in rec])
    noisy = [p + rng.normal(0.0, sigma, p.shape) for p in sim]
    stats = {
        "recorded": _stats_of(rec),
        "simulated": _stats_of(sim),
        f"simulated + noise (sd {1000 * sigma:.1f} mm)": _stats_of(noisy),
    }
    rows = _rows(stats)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "realism.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    _plot(stats, out_dir / "realism.png")
    return rows


def _times(
    n_workers: int, seed: int, mode: Mode, robot_latency: float
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Task, surface, first-block and next-block times of `n_workers` sampled workers."""
    rng = np.random.default_rng(seed)
    task: list[float] = []
    surf: list[float] = []
    first: list[float] = []
    nxt: list[float] = []
    for p in sample_population(n_workers, rng):
        steps = standalone_rollout(
            SimulatedWorker(p, mode),
            sample_block_layout(rng),
            rng,
            robot_move_time=2.5,
            robot_latency=robot_latency,
        )
        tt = task_times(steps)
        task.append(tt.task)
        surf += tt.surfaces
        first += tt.first_blocks
        nxt += tt.next_blocks
    return task, surf, first, nxt


def run_timing(
    out_dir: Path, *, n_workers: int = 24, seed: int = 0, proactive_latency: float = 0.3
) -> list[list[str]]:
    """Times of sampled workers vs the paper's Table I; writes timing.csv.

    The baseline rows are the calibration (the worker's timing parameters were set so that
    these match). The proactive rows are an out-of-sample check, never tuned: the same
    workers in proactive mode with an idealised robot that starts turning
    `proactive_latency` [s] after the reach starts (the paper: intention recognised 0.5-1 s
    before the grasp).
    """
    paper_proactive = {
        "task (12 blocks)": (66.33, 13.46, 51.0, 90.0),
        "surface (3 blocks)": (15.25, 3.34, 10.0, 22.0),
        "block (1 block, 1 surface)": (6.36, 2.44, 3.0, 13.0),
    }
    rows = [["condition", "quantity [s]", "sim mean", "sim std", "sim min", "sim max",
             "paper mean", "paper std", "paper min", "paper max", "n"]]  # fmt: skip
    for cond, mode, lat, paper_tab in (
        ("baseline (calibrated)", "baseline", 0.0, PAPER_BASELINE),
        ("proactive (not tuned)", "proactive", proactive_latency, paper_proactive),
    ):
        task, surf, first, nxt = _times(n_workers, seed, mode, lat)  # type: ignore[arg-type]
        for (name, paper), vals in zip(paper_tab.items(), (task, surf, first), strict=True):
            x = np.array(vals)
            stats = (x.mean(), x.std(ddof=1), x.min(), x.max())
            rows.append([cond, name, *(f"{v:.2f}" for v in (*stats, *paper)), str(x.size)])
        x = np.array(nxt)
        stats = (x.mean(), x.std(ddof=1), x.min(), x.max())
        rows.append([cond, "next block in a surface", *(f"{v:.2f}" for v in stats),
                     "", "", "", "", str(x.size)])  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "timing.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    return rows


@dataclass(frozen=True)
class RealismDesign:
    """Sizes of the study: sampled workers for the timing table and the motion comparison."""

    timing_workers: int
    realism_workers: int
    seed: int = 0  # the workers', layouts' and noise's seed
    data: Path | None = None  # the recorded data; None: `data_dir()`


SIZES = Sizes(full=RealismDesign(24, 20), quick=RealismDesign(6, 4))


def analyse(results: list[EpisodeResult[None]], d: RealismDesign, out: Path) -> dict[str, Any]:
    """Write the timing table, then the motion comparison (no episodes: `results` is empty),
    and the summary every study writes (summary.json, summary.md)."""
    timing = run_timing(out, n_workers=d.timing_workers, seed=d.seed)
    timing_title = (
        "Timing (standalone rollouts, robot move 2.5 +- 0.5 s; per-block = 1st block of a surface)"
    )
    log.info("realism: timing table written (%s)", out / "timing.csv")
    folder = d.data if d.data is not None else data_dir()
    rows = run_realism(folder, out, n_workers=d.realism_workers, seed=d.seed)
    if rows is not None:
        log.info("realism: wrist motion comparison written (%s)", out / "realism.csv")
    quick = d == SIZES.quick
    doc = study_doc(
        "realism",
        quick,
        timing_workers=d.timing_workers,
        realism_workers=d.realism_workers,
        seed=d.seed,
        data=str(folder) if rows is not None else None,
        timing=timing,
        realism=rows,
    )
    write_json(out / "summary.json", doc)
    lines = [f"# Realism ({'quick' if quick else 'full'}), {doc['when']}", "", f"## {timing_title}"]
    lines += ["", markdown_table(timing[0], timing[1:])]
    lines += ["", "## Wrist motion, recorded vs simulated", ""]
    if rows is None:
        lines.append(f"skipped: no recorded data at {folder}")
    else:
        lines.append(markdown_table(rows[0], rows[1:]))
    write_summary(out, lines)
    return doc


def _no_jobs(d: RealismDesign) -> list[Any]:
    return []


def _workers(d: RealismDesign, n: int) -> RealismDesign:
    # as the command line always has: the timing table takes at least 20 workers
    return dataclasses.replace(d, timing_workers=max(n, 20), realism_workers=n)


STUDY = Study(
    "realism",
    SIZES,
    _no_jobs,
    analyse,
    options=(
        Option(
            "--data",
            Path,
            None,
            "recorded data folder (default: ../shared/data/human_assembly_data, if found)",
            lambda d, p: d if p is None else dataclasses.replace(d, data=p),
            quick=True,
        ),
        Option("--workers", int, 20, "sampled workers (the timing table: at least 20)", _workers),
        Option(
            "--seed",
            int,
            0,
            "seed of the workers, layouts and noise",
            lambda d, s: dataclasses.replace(d, seed=s),
            quick=True,
        ),
    ),
    out=Path("results/realism"),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("realism"))
