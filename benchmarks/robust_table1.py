"""Robust SSA on Table I's episodes, paired with SSA (issue 12: "robust SSA completes 100 % of
Table I episodes, within 10 % of SSA's task time").

    python benchmarks/robust_table1.py --workers 30 --jobs 2 [--table1 runs/<table1 run>]

The proactive system on the first `--workers` workers of Table I's random-layout population
(`proact.experiments.table1`: the same scenario, layout seed and episode seed), once with the
shipped safety controller (SSA) and once with `safety.controller: robust_ssa`. With `--table1`
the SSA episodes are read from that Table I run's `episodes.csv` instead of being run again (the
same episodes: Table I's proactive rows). Prints completion, contacts, the paired change of the
mean task time (bootstrap 95 % CI over workers), how many episodes are within 10 % of SSA's
time (and which are not), and the minimum distances to the avoided parts; `--csv` writes the
per-episode rows. `--population tuning` gives the same episodes for Table I's tuning workers.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments import table1 as t1
from proact.experiments.common import paired_bootstrap, paired_reduction
from proact.experiments.runner import Engine, Job, run_jobs
from proact.sim.scenario import vary


def _jobs(n: int, pop_name: str, controller: str) -> list[Job[Any]]:
    """Table I's own proactive population jobs (`table1.jobs`), with `controller`."""
    design = t1.Table1Design(
        paper_workers=0, paper_trials=0, population_workers=n, population=pop_name
    )
    out: list[Job[Any]] = []
    for job in t1.jobs(design):
        if job.scenario.system != "proactive":
            continue
        sc = job.scenario
        if controller != "ssa":
            sc = vary(sc, {"safety": {"controller": controller}})
        out.append(Job(sc, seed=job.seed, tags=job.tags))
    return out


def _rows(n: int, pop_name: str, controller: str, jobs: int) -> list[dict[str, float]]:
    res = run_jobs(_jobs(n, pop_name, controller), engine=Engine(workers=jobs))
    return [
        {
            "completed": float(r.record.completed),
            "task_time": r.record.task_time,
            "min_d": r.record.min_distance_avoided,
            "contacts": float(r.record.contacts_avoided),
        }
        for r in res
    ]


def _from_table1(folder: Path, n: int) -> list[dict[str, float]]:
    path = folder / "episodes.csv"
    if not path.is_file():
        raise SystemExit(f"{path}: no such file (a `proact study table1` results folder?)")
    by: dict[int, dict[str, float]] = {}
    with path.open() as f:
        for r in csv.DictReader(f):
            if r["population"] == "population" and r["system"] == "proactive":
                by[int(r["worker"])] = {
                    "completed": float(r["completed"] == "True"),
                    "task_time": float(r["task_time"]),
                    "min_d": float(r["min_distance_avoided"]),
                    "contacts": float(r["contacts_avoided"]),
                }
    missing = [w for w in range(n) if w not in by]
    if missing:
        raise SystemExit(f"{path}: no proactive population rows for workers {missing}")
    return [by[w] for w in range(n)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--population", default="evaluation")
    ap.add_argument("--table1", type=Path, default=None, help="reuse SSA rows of this run")
    ap.add_argument("--csv", type=Path, default=None, help="write the per-episode rows here")
    a = ap.parse_args()
    if a.table1 is not None and a.population != "evaluation":
        raise SystemExit("--table1 rows are Table I's evaluation population")
    ssa = (
        _from_table1(a.table1, a.workers)
        if a.table1
        else _rows(a.workers, a.population, "ssa", a.jobs)
    )
    rob = _rows(a.workers, a.population, "robust_ssa", a.jobs)
    for name, rows in (("SSA", ssa), ("robust SSA", rob)):
        d = [r["min_d"] for r in rows]
        print(
            f"{name}: {int(sum(r['completed'] for r in rows))}/{len(rows)} complete, "
            f"{int(sum(r['contacts'] for r in rows))} contacts, min distance {min(d):.3f} m "
            f"(median of episode minima {float(np.median(d)):.3f} m), mean task "
            f"{np.mean([r['task_time'] for r in rows]):.2f} s"
        )
    both = [(s["task_time"], r["task_time"]) for s, r in zip(ssa, rob, strict=True)]
    x = np.array([p for p in both if np.isfinite(p[0]) and np.isfinite(p[1])])
    ratio = x[:, 1] / x[:, 0] - 1.0
    ci = paired_bootstrap(paired_reduction, x, np.random.default_rng(0))
    over = [
        f"{w} ({100 * (r['task_time'] / s['task_time'] - 1):+.1f} %)"
        for w, (s, r) in enumerate(zip(ssa, rob, strict=True))
        if not r["task_time"] <= 1.10 * s["task_time"]
    ]
    print(f"over +10 % of SSA (worker, change): {', '.join(over) if over else 'none'}")
    if a.csv is not None:
        with a.csv.open("w", newline="") as f:
            out = csv.writer(f)
            out.writerow(["worker", "controller", *rob[0].keys()])
            for w, (s, r) in enumerate(zip(ssa, rob, strict=True)):
                out.writerow([w, "ssa", *s.values()])
                out.writerow([w, "robust_ssa", *r.values()])
    print(
        f"robust vs SSA, mean task time: {-100 * ci['value']:+.1f} % (95 % CI "
        f"[{-100 * ci['ci95_hi']:+.1f}, {-100 * ci['ci95_lo']:+.1f}] %, {len(x)} paired workers); "
        f"per episode median {100 * float(np.median(ratio)):+.1f} %, "
        f"from {100 * ratio.min():+.1f} to {100 * ratio.max():+.1f} %; "
        f"within 10 %: {int((ratio <= 0.10).sum())} of {len(x)}"
    )


if __name__ == "__main__":
    main()
