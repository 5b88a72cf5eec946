"""Keypoint filter: time per update (medians), lag, bound coverage, glitches rejected.

Run: .venv/bin/python benchmarks/bench_filter.py [--quick]

1. Timing (medians over one replayed trial): filter update, estimate, 10-step prediction, and
   side by side the bare `BodyModel.capsules` of the raw keypoints (what perception would cost
   with no filter at all) as the reference ratio.
2. Lag on noise-free inputs: a 5 cm step, 0.5-2 m/s ramps, a minimum-jerk reach.
3. Bound coverage on synthetic motion through the simulated sensor (default fault model).
4. The recorded trials (../shared if present, else the tests/data excerpts): measurements
   rejected per trial vs raw frame-to-frame jumps > 0.1 m.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

from proact.human.body import PARTS, BodyModel, keypoint_index
from proact.human.recorded import read_recording
from proact.perception.filter import KeypointFilter
from proact.perception.sources import RawFrame, RecordedSource, SensorConfig, SimulatedSensor
from proact.perception.synthetic import min_jerk, synthetic_motion

ROOT = Path(__file__).parents[1]
SHARED = ROOT / ".." / "shared" / "data" / "human_assembly_data"
EXCERPTS = ROOT / "tests" / "data" / "human_assembly"
DT = 1.0 / 30.0
WR = keypoint_index("r_wrist")


def trials() -> list[Path]:
    if SHARED.is_dir():
        return sorted(SHARED.glob("Task*/Human*/trial*.txt"))
    return sorted(EXCERPTS.glob("*.txt"))


def timing() -> None:
    path = next((p for p in trials() if "Task5/Human2/trial2" in str(p)), trials()[0])
    kp = read_recording(path).to_world()
    src = RecordedSource(kp, fps=30.0)
    frames = [src.frames_until(src.stamp(i)) for i in range(len(src))]
    f, body = KeypointFilter(), BodyModel()
    t_up, t_est, t_pred, t_raw = [], [], [], []
    taus = [0.1 * k for k in range(1, 11)]
    for i, fr in enumerate(frames):
        t = src.stamp(i)
        t0 = time.perf_counter()
        f.update_all(fr)
        t1 = time.perf_counter()
        f.estimate(t)
        t2 = time.perf_counter()
        f.predict(t, taus)
        t3 = time.perf_counter()
        body.capsules(np.nan_to_num(kp[i]))
        t4 = time.perf_counter()
        t_up.append(t1 - t0)
        t_est.append(t2 - t1)
        t_pred.append(t3 - t2)
        t_raw.append(t4 - t3)
    raw = statistics.median(t_raw)
    print(f"timing on {path.relative_to(path.parents[2])} ({len(frames)} frames), medians:")
    for name, ts in (
        ("update", t_up),
        ("estimate", t_est),
        ("update + estimate", [a + b for a, b in zip(t_up, t_est, strict=True)]),
        ("predict (10 horizons)", t_pred),
        ("BodyModel.capsules only", t_raw),
    ):
        m = statistics.median(ts)
        print(f"  {name:24s} {m * 1e6:8.1f} us   x{m / raw:5.1f} of bare capsules")


def run_track(track: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = KeypointFilter()
    err, bound = [], []
    for i, x in enumerate(track):
        kp = pose.copy()
        kp[WR] = x
        f.update(RawFrame(i * DT, kp))
        s = f.keypoints(i * DT)
        err.append(np.linalg.norm(s.position[WR] - x))
        bound.append(s.pos_bound[WR])
    return np.array(err), np.array(bound)


def lag() -> None:
    _, kp = synthetic_motion(np.random.default_rng(0), 0.1, DT)
    pose = kp[0]
    print("lag (noise-free, 30 Hz, no latency):")
    h = 0.05
    e, b = run_track(np.array([pose[WR] + [0, 0, h * (i >= 20)] for i in range(60)]), pose)
    settle = next(i for i in range(20, 60) if (e[i:] < 0.1 * h).all()) - 20
    print(
        f"  5 cm step: settles to 10% in {settle} frames ({settle * DT * 1e3:.0f} ms), "
        f"overshoot {e[21:].max() / h:.0%}, bound holds truth: {bool((e <= b).all())}"
    )
    for v in (0.5, 1.0, 2.0):
        tr = np.array([pose[WR] + [0, v * max(i - 20, 0) * DT, 0] for i in range(60)])
        e, b = run_track(tr, pose)
        print(
            f"  ramp {v} m/s from rest: max lag error {e.max() * 1e3:.1f} mm, after 0.2 s "
            f"{e[26] * 1e3:.2f} mm, bound holds truth: {bool((e <= b).all())}"
        )
    s = np.clip((np.arange(60) * DT - 0.3) / 0.5, 0, 1)
    tr = pose[WR] + min_jerk(s)[:, None] * np.array([-0.4, 0.0, 0.0])
    e, b = run_track(tr, pose)
    print(
        f"  min-jerk reach 0.4 m in 0.5 s (peak 1.5 m/s): max error {e.max() * 1e3:.1f} mm, "
        f"bound holds truth: {bool((e <= b).all())}"
    )


def coverage(seed: int, cfg: SensorConfig, duration: float) -> tuple[float, float, float, float]:
    rng = np.random.default_rng(seed)
    dt = 1.0 / 120.0
    t, kp = synthetic_motion(rng, duration, dt)
    sensor = SimulatedSensor(cfg, rng)
    f, body = KeypointFilter(), BodyModel()
    hit, hit_v, bounds, errs = [], [], [], []
    for i, ti in enumerate(t):
        est = f.step(ti, sensor.observe(ti, kp[i]))
        if ti < 0.5 or i == len(t) - 1 or not est.valid:
            continue
        a, b, _ = body.segments(kp[i])
        a1, b1, _ = body.segments(kp[i + 1])
        a0, b0, _ = body.segments(kp[i - 1])
        idx = [PARTS.index(n) for n in est.capsules.names]
        e = np.maximum(
            np.linalg.norm(est.capsules.a - a[idx], axis=1),
            np.linalg.norm(est.capsules.b - b[idx], axis=1),
        )
        ev = np.maximum(
            np.linalg.norm(est.vel_a - (a1 - a0)[idx] / (2 * dt), axis=1),
            np.linalg.norm(est.vel_b - (b1 - b0)[idx] / (2 * dt), axis=1),
        )
        hit.extend(e <= est.pos_bound)
        hit_v.extend(ev <= est.vel_bound)
        bounds.extend(est.pos_bound)
        errs.extend(e)
    return (
        float(np.mean(hit)),
        float(np.mean(hit_v)),
        float(np.median(bounds)),
        float(np.median(errs)),
    )


def coverage_table(quick: bool) -> None:
    duration = 10.0 if quick else 30.0
    seeds = range(2 if quick else 5)
    print(f"bound coverage, synthetic reaches (peak 0.4-1.6 m/s), {len(seeds)} x {duration:.0f} s:")
    head = ("sensor", "pos cov", "vel cov", "median bound", "median err")
    print(f"  {head[0]:36s} {head[1]:>8s} {head[2]:>8s} {head[3]:>13s} {head[4]:>11s}")
    cases = [
        ("default (1 cm, 50 ms, faults)", SensorConfig()),
        ("default, no latency", SensorConfig(latency=0.0, latency_jitter=0.0)),
        ("2 cm noise (filter told 1 cm)", SensorConfig(noise_std=0.02)),
        ("no faults, 1 cm noise, 50 ms", SensorConfig(drop_prob=0, miss_prob=0, jump_prob=0)),
    ]
    for name, cfg in cases:
        res = [coverage(s, cfg, duration) for s in seeds]
        pos, vel, bnd, err = (np.mean([r[k] for r in res]) for k in range(4))
        print(f"  {name:36s} {pos:8.2%} {vel:8.2%} {bnd * 1e3:10.1f} mm {err * 1e3:8.1f} mm")


def outliers(kp: np.ndarray, half: int = 7, threshold: float = 0.1) -> np.ndarray:
    """(T, 9) frames where a keypoint is > `threshold` [m] from the median of the +-`half`
    frames around it: the glitches of the recording (a one-frame spike or a short stuck run)."""
    T = kp.shape[0]
    out = np.zeros(kp.shape[:2], dtype=bool)
    for i in range(T):
        win = kp[max(0, i - half) : i + half + 1]
        ok = np.isfinite(win).all(axis=2)  # (w, 9)
        for k in np.flatnonzero(ok.any(axis=0)):
            med = np.median(win[ok[:, k], k], axis=0)
            out[i, k] = bool(np.linalg.norm(kp[i, k] - med) > threshold)
    return out


def recorded() -> None:
    files = trials()
    print(f"recorded trials ({'../shared' if SHARED.is_dir() else 'tests/data excerpts'}):")
    print("  glitch = keypoint > 0.1 m from the median of the 15 frames around it")
    head = ("trial", "frames", "glitches", "rejected", "of them glitches", "NaN out")
    print(f"  {head[0]:26s} {head[1]:>6s} {head[2]:>8s} {head[3]:>8s} {head[4]:>16s} {head[5]:>7s}")
    tot = np.zeros(4, dtype=int)
    for path in files:
        kp = read_recording(path).to_world()
        src = RecordedSource(kp, fps=30.0)
        f = KeypointFilter()
        nan_out = 0
        rejected = np.zeros(kp.shape[:2], dtype=bool)
        for i in range(len(src)):
            f.update_all(src.frames_until(src.stamp(i)))
            rejected[i] = f.last_rejected
            e = f.estimate(src.stamp(i))
            arrays = (e.capsules.a, e.capsules.b, e.vel_a, e.vel_b, e.pos_bound, e.vel_bound)
            nan_out += not all(np.isfinite(a).all() for a in arrays)
        glitch = outliers(kp)
        row = (int(glitch.sum()), int(rejected.sum()), int((glitch & rejected).sum()), nan_out)
        tot += row
        name = "/".join(path.parts[-3:]) if SHARED.is_dir() else path.name
        print(f"  {name:26s} {len(src):6d} {row[0]:8d} {row[1]:8d} {row[2]:16d} {row[3]:7d}")
    print(f"  {'total':26s} {'':6s} {tot[0]:8d} {tot[1]:8d} {tot[2]:16d} {tot[3]:7d}")
    print(
        f"  rejected {tot[2] / max(tot[0], 1):.0%} of the glitch frames; "
        f"{tot[2] / max(tot[1], 1):.0%} of rejections were glitch frames"
    )


def main() -> None:
    quick = "--quick" in sys.argv
    timing()
    lag()
    coverage_table(quick)
    recorded()


if __name__ == "__main__":
    main()
