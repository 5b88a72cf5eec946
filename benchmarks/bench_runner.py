"""Many episodes: episodes per second with 1 vs 2 Dask workers (and the process pool), and the
simulation speed of one episode (simulated seconds per wall second).

The design target: 2 Dask workers give >= 1.7x the episodes per second of 1. Each engine runs
the same batch of short episodes (the `short` preset: blocks 1-3, proactive, SSA, different
seeds); every configuration is run `REPEATS` times, alternating, and the median is reported.
The machine is shared: the load average is printed next to the numbers (a ratio measured on a
loaded 2-core machine understates the scaling).

Run: .venv/bin/python benchmarks/bench_runner.py [--episodes N] [--repeats R]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from proact.experiments.runner import Engine, Job, run_jobs
from proact.sim import Scenario, run_episode


def _batch(n: int, time_limit: float) -> list[Job]:
    sc = Scenario.preset("short").model_copy(update={"time_limit": time_limit})
    return [Job(sc, seed) for seed in range(n)]


def _rate(jobs: list[Job], engine: Engine) -> float:
    t0 = time.perf_counter()
    run_jobs(jobs, engine=engine)
    return len(jobs) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=30.0)
    a = ap.parse_args()
    print(f"load average before: {os.getloadavg()}, cpus: {os.cpu_count()}")

    # Simulation speed: one demo episode (12 blocks) and one short episode, serially.
    for name in ("demo", "short"):
        log = run_episode(scenario=Scenario.preset(name), seed=0)
        print(
            f"sim speed, preset {name!r}: {log.duration:.1f} s simulated in {log.wall_time:.2f} s "
            f"wall = {log.duration / log.wall_time:.1f}x real time "
            f"(completed: {log.completed})"
        )

    jobs = _batch(a.episodes, a.time_limit)
    engines = {
        "dask 1 worker": Engine(workers=1, dask="local"),
        "dask 2 workers": Engine(workers=2, dask="local"),
        "pool 1 process": Engine(workers=1),
        "pool 2 processes": Engine(workers=2),
    }
    rates: dict[str, list[float]] = {k: [] for k in engines}
    for _ in range(a.repeats):
        for k, e in engines.items():
            rates[k].append(_rate(jobs, e))
            print(f"  {k}: {rates[k][-1]:.3f} episodes/s", flush=True)
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"\n{a.episodes} episodes x {a.repeats} repeats ('short', time limit {a.time_limit} s)")
    for k, v in med.items():
        print(f"{k:>18}: {v:.3f} episodes/s (median)")
    print(f"Dask scaling, 2 workers vs 1: {med['dask 2 workers'] / med['dask 1 worker']:.2f}x")
    print(f"pool, 2 vs 1 process: {med['pool 2 processes'] / med['serial']:.2f}x")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
