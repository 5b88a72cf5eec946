"""Simulation speed: simulated seconds per second of CPU and wall time, and where a tick goes.

    .venv/bin/python benchmarks/bench_sim.py [--episodes 3] [--scenario demo]

1. Runs `--episodes` episodes of the scenario (seeds 0, 1, ...) and prints, per episode and
   as the median, simulated time / wall time and simulated time / process CPU time.
2. Runs one more episode with every stage of the control tick timed (perf_counter around
   the stage's method) and prints each stage's mean time per control tick, and the median of
   the whole tick and of the safety filter's call.
3. Times the start-up of a fresh process (`import proact.sim, proact.experiments.runner`, what
   a study's worker pays before its first episode): median wall and CPU of `--startup` runs.
The targets (DESIGN section 8, issue 14): a 12-block episode >= 50x faster than real time on
one core, a control tick <= 600 us median, a safety-filter tick <= 100 us idle, start-up
<= 1.5 s. For a before/after comparison against another checkout use `bench_speed.py`.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

from proact.sim import Scenario, run_episode
from proact.sim.build import build_episode
from proact.sim.episode import run


def speed(scenario: Scenario, seed: int) -> tuple[float, float, float, bool]:
    w0, c0 = time.perf_counter(), time.process_time()
    log = run_episode(scenario=scenario, seed=seed)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return log.duration, wall, cpu, log.completed


def timed(
    obj: Any, name: str, acc: dict[str, float], label: str, calls: list[float] | None = None
) -> None:
    """Wrap `obj.name` to add its time to acc[label] (and append each call's to `calls`)."""
    fn: Callable[..., Any] = getattr(obj, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            dt = time.perf_counter() - t0
            acc[label] += dt
            if calls is not None:
                calls.append(dt)

    setattr(obj, name, wrapper)


def startup(runs: int) -> None:
    """Median wall and CPU time of a fresh process importing the simulation and the runner."""
    code = "import sys, proact.sim, proact.experiments.runner; print('torch' in sys.modules)"
    walls, cpus = [], []
    torch = ""
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        res = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        torch = res.stdout.strip()
    print(
        f"\nstart-up (fresh process, import proact.sim + runner; {runs} runs): median wall "
        f"{statistics.median(walls):.2f} s, cpu {statistics.median(cpus):.2f} s "
        f"(target <= 1.5 s; torch imported: {torch})"
    )


def breakdown(scenario: Scenario, seed: int) -> None:
    acc: dict[str, float] = defaultdict(float)
    episode = build_episode(scenario, np.random.default_rng(seed))
    system = episode.system
    ticks: list[float] = []
    safety: list[float] = []
    timed(system, "tick", acc, "tick (all stages below)", ticks)
    timed(system.perception, "step", acc, "  perception")
    if system.intention is not None:
        timed(system.intention, "update", acc, "  intention")
    timed(system.decider, "decide", acc, "  policy (decider)")
    timed(system.presenter.goals, "display_surface", acc, "  goals (IK)")
    timed(system.planner, "update", acc, "  planner update")
    timed(system.planner, "reference", acc, "  planner reference")
    timed(system.tracker, "control", acc, "  PD tracking")
    timed(system.safety, "filter", acc, "  safety filter", safety)
    timed(episode.worker, "step", acc, "worker")
    w0 = time.perf_counter()
    log = run(episode, seed=seed)
    wall = time.perf_counter() - w0
    n = len(log["t"])
    print(f"\nper control tick ({n} ticks, {log.duration:.1f} s simulated, {wall:.2f} s wall):")
    for k in sorted(acc, key=lambda k: -acc[k]):
        print(f"  {k:<28s} {1e6 * acc[k] / n:9.1f} us")
    print(f"  {'whole episode / tick':<28s} {1e6 * wall / n:9.1f} us")
    print(
        f"median control tick {1e6 * statistics.median(ticks):.0f} us (target <= 600), "
        f"median safety filter {1e6 * statistics.median(safety):.0f} us"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--scenario", default="demo")
    ap.add_argument("--breakdown-seed", type=int, default=0)
    ap.add_argument("--startup", type=int, default=3, help="start-up runs (0: skip)")
    args = ap.parse_args()
    sc = Scenario.preset(args.scenario)
    rows = []
    for seed in range(args.episodes):
        sim, wall, cpu, done = speed(sc, seed)
        rows.append((sim / wall, sim / cpu))
        print(
            f"seed {seed}: {sim:6.1f} s simulated, wall {wall:6.2f} s ({sim / wall:5.1f}x), "
            f"cpu {cpu:6.2f} s ({sim / cpu:5.1f}x), {'completed' if done else 'INCOMPLETE'}"
        )
    if rows:
        print(
            f"median: {statistics.median(r[0] for r in rows):.1f}x wall, "
            f"{statistics.median(r[1] for r in rows):.1f}x cpu (target >= 50x)"
        )
    breakdown(sc, args.breakdown_seed)
    if args.startup:
        startup(args.startup)


if __name__ == "__main__":
    main()
