"""Many episodes: episodes per second with 1 vs 2 Dask workers (and a 1 vs 2 process pool),
and the simulation speed of single episodes (simulated seconds per wall second).

The design target: 2 Dask workers give >= 1.7x the episodes per second of 1. Each engine runs
the same batch of short episodes (the `short` preset, proactive, SSA, different seeds, cut at
`--time-limit`). Throughput is timed after the workers are up and have imported proact (a
warm-up task on each), so process start-up (~10 s of imports on a loaded machine) is not
counted; `run_jobs` itself includes it. Every configuration runs `--repeats` times,
alternating, and the median is reported. The machine is shared: the load average is printed
next to the numbers (a ratio measured on a loaded 2-core machine understates the scaling).

Run: .venv/bin/python benchmarks/bench_runner.py [--episodes N] [--repeats R] [--time-limit T]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

from proact.experiments.runner import SINGLE_THREAD_ENV, Job, run_job
from proact.sim import Scenario, run_episode
from proact.sim.scenario import vary


def _warm(_: int = 0) -> int:
    import proact.sim  # noqa: F401  (the import is the warm-up)

    return os.getpid()


def _batch(n: int, time_limit: float) -> list[Job]:
    sc = vary(Scenario.preset("short"), {"time_limit": time_limit})
    return [Job(sc, seed) for seed in range(n)]


def _dask_rate(jobs: list[Job], workers: int) -> float:
    from distributed import Client, LocalCluster, wait

    with (
        LocalCluster(
            host="127.0.0.1",
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        client.run(_warm)
        t0 = time.perf_counter()
        futures = client.map(run_job, jobs, pure=False)
        wait(futures)
        for f in futures:
            f.result()
        return len(jobs) / (time.perf_counter() - t0)


def _pool_rate(jobs: list[Job], workers: int) -> float:
    old = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            list(pool.map(_warm, range(4 * workers)))
            t0 = time.perf_counter()
            list(pool.map(run_job, jobs))
            return len(jobs) / (time.perf_counter() - t0)
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=12.0)
    ap.add_argument("--demo-time", type=float, default=60.0)
    a = ap.parse_args()
    print(f"load average before: {os.getloadavg()}, cpus: {os.cpu_count()}")

    # Simulation speed, one episode in this process.
    for name, limit in (("demo", a.demo_time), ("short", 60.0)):
        sc = vary(Scenario.preset(name), {"time_limit": limit})
        log = run_episode(scenario=sc, seed=0)
        print(
            f"sim speed, preset {name!r}: {log.duration:.1f} s simulated in {log.wall_time:.2f} s "
            f"wall = {log.duration / log.wall_time:.1f}x real time "
            f"(completed: {log.completed}, {int(log['n_inserted'][-1])} blocks)",
            flush=True,
        )

    jobs = _batch(a.episodes, a.time_limit)
    runs = {
        "dask 1 worker": lambda: _dask_rate(jobs, 1),
        "dask 2 workers": lambda: _dask_rate(jobs, 2),
        "pool 1 process": lambda: _pool_rate(jobs, 1),
        "pool 2 processes": lambda: _pool_rate(jobs, 2),
    }
    rates: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(a.repeats):
        for k, fn in runs.items():
            rates[k].append(fn())
            print(f"  {k}: {rates[k][-1]:.3f} episodes/s", flush=True)
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"\n{a.episodes} episodes x {a.repeats} repeats ('short', time limit {a.time_limit} s)")
    for k, v in med.items():
        print(f"{k:>18}: {v:.3f} episodes/s (median)")
    print(f"Dask scaling, 2 workers vs 1: {med['dask 2 workers'] / med['dask 1 worker']:.2f}x")
    print(f"pool scaling, 2 vs 1 process: {med['pool 2 processes'] / med['pool 1 process']:.2f}x")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
