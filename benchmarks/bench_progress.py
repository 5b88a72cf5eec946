"""Task graph sizes, build times and progress-tracker update times (medians).

Run: .venv/bin/python benchmarks/bench_progress.py
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from proact.task import ProgressTracker, TaskGraph, TrackerConfig, task_path


def _median_time(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'task':10s} {'states':>7s} {'edges':>6s} {'build [ms]':>11s} "
          f"{'tracker init [ms]':>18s} {'update median [us]':>19s} {'p90 [us]':>9s}")  # fmt: skip
    for name in ("container", "engine"):
        path = task_path(name)
        build = _median_time(lambda p=path: TaskGraph.from_yaml(p), 7)  # type: ignore[misc]
        g = TaskGraph.from_yaml(path)
        init = _median_time(lambda g=g: ProgressTracker(g), 7)  # type: ignore[misc]
        tr = ProgressTracker(g, TrackerConfig(p_miss=0.05, p_false=0.02))
        # A stream of true operations in a random valid order, 10% replaced by random ones.
        events: list[str] = []
        for _ in range(200):
            s = g.initial
            while s != g.goal:
                op = str(rng.choice(g.allowed_operations(s)))
                s = g.next_state(s, op)
                events.append(op if rng.random() > 0.1 else str(rng.choice(g.op_ids)))
        times = []
        for k, ev in enumerate(events):
            if k % len(g.op_ids) == 0:
                tr.reset()
            t0 = time.perf_counter()
            tr.update(ev)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times) * 1e6
        p90 = float(np.percentile(times, 90)) * 1e6
        print(f"{name:10s} {g.n_states:7d} {len(g.transitions):6d} {build * 1e3:11.1f} "
              f"{init * 1e3:18.1f} {med:19.1f} {p90:9.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
