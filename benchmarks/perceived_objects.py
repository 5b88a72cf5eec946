"""Table I-style comparison with perceived vs exact objects (issue 13 item 4).

    python benchmarks/perceived_objects.py --workers 20 21 22 23 --jobs 2

Baseline, proactive and oracle on population workers of the `table1` preset (population_seed
0, paired as in `proact.experiments.table1`: layout seed 1000 + w, episode seed 5000 + w),
each with `perception.objects.kind` perceived (the default: YOLO-like detections, hand
occlusion, insertion misses and false alarms) and exact (the truth at once). Prints the mean
task time per cell, the proactive reduction against the baseline and its gap to the oracle,
and the object pipeline's counters (`EpisodeLog.meta["objects"]`) summed per cell.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

SYSTEMS = ("baseline", "proactive", "oracle")
KINDS = ("perceived", "exact")
COUNTERS = (
    "reports_true",
    "reports_false",
    "reports_missed",
    "reports_pending",
    "false_accepted",
    "retracted",
    "inferred",
    "tracker_missing",
    "tracker_extra",
    "map_removals",
)


def run_one(job: tuple[str, str, int]) -> dict[str, Any]:
    from proact.sim.episode import run_episode
    from proact.sim.scenario import Scenario, vary

    system, kind, w = job
    sc = vary(
        Scenario.preset("table1"),
        {
            "system": system,
            "worker": {"model": "population", "index": w},
            "layout": {"seed": 1000 + w},
            "perception": {"objects": {"kind": kind}},
        },
    )
    log = run_episode(scenario=sc, seed=5000 + w)
    return {
        "system": system,
        "kind": kind,
        "worker": w,
        "completed": log.completed,
        "t": log.duration,
        "objects": log.meta["objects"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[20, 21, 22, 23])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--systems", nargs="+", choices=SYSTEMS, default=list(SYSTEMS))
    args = ap.parse_args(argv)
    systems = tuple(s for s in SYSTEMS if s in args.systems)
    jobs = [(s, k, w) for k in KINDS for s in systems for w in args.workers]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run_one, jobs))
    cell: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        cell[(r["system"], r["kind"])].append(r)
    print(f"workers {args.workers} (population_seed 0, table1 pairing)")
    print("| objects | system | completed | mean task time [s] | per worker [s] |")
    print("|---|---|---|---|---|")
    mean: dict[tuple[str, str], float] = {}
    for k in KINDS:
        for s in systems:
            rs = cell[(s, k)]
            ts = [r["t"] for r in rs]
            mean[(s, k)] = float(np.mean(ts))
            done = sum(r["completed"] for r in rs)
            per = ", ".join(f"{t:.1f}" for t in ts)
            print(f"| {k} | {s} | {done}/{len(rs)} | {mean[(s, k)]:.1f} | {per} |")
    for k in KINDS if systems == SYSTEMS else ():
        b, p, o = (mean[(s, k)] for s in SYSTEMS)
        vs_b, vs_o = 100 * (p - b) / b, 100 * (p - o) / o
        print(f"{k}: proactive vs baseline {vs_b:+.1f} %, vs oracle {vs_o:+.1f} %")
    print("| objects | system | " + " | ".join(COUNTERS) + " |")
    print("|---|---|" + "---|" * len(COUNTERS))
    for k in KINDS:
        for s in systems:
            tot = [sum(int(r["objects"].get(c, 0)) for r in cell[(s, k)]) for c in COUNTERS]
            print(f"| {k} | {s} | " + " | ".join(str(v) for v in tot) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
