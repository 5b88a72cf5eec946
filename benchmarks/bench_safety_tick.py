"""The safety filter's tick, idle against active, compiled screens against the NumPy reference.

    .venv/bin/python benchmarks/bench_safety_tick.py [--presets demo safety_lean] [--seed 0]
        [--repeat 5] [--max-ticks 600]

Records every `SafetyFilter.filter` call (state, estimate, nominal, dt) of one episode per
preset, then replays the calls into fresh filters of the same kind, the two paths interleaved
call by call (compiled `proact.control._pair_kernel` on, and off: the reference), and prints
the median time of a call [us] per tick kind (the arm's kinematics and the acceleration box
computed before each call, outside the timing, as the tick has them: the world's refresh and
the PD tracker ask first): "idle" (status idle, no row handed to the
solver), "idle+rows" (idle: the box projection meets the rows, e.g. approach caps near the
working hand), "active" (the command changed: closed form or quadprog) and "other" (no human,
infeasible, degenerate). Every replayed call is checked to give the recorded command and
`FilterInfo` bit for bit on both paths. Thread CPU time (robust to other processes' load).
Targets (issue 14): <= 100 us idle, <= 250 us active.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections import defaultdict
from typing import Any

import numpy as np

from proact.control import _pair_kernel
from proact.control.base import FilterInfo, acceleration_bounds
from proact.sim import Scenario
from proact.sim.build import build_episode
from proact.sim.episode import run


def _bits(info: FilterInfo) -> tuple[object, ...]:
    return tuple(
        np.float64(v).tobytes() if isinstance(v, float) else v for v in dataclasses.astuple(info)
    )


def record(preset: str, seed: int) -> tuple[Any, list[tuple[Any, ...]]]:
    """One episode of `preset`: its safety filter and every filter call with its result."""
    episode = build_episode(Scenario.preset(preset), np.random.default_rng(seed))
    filt = episode.system.safety
    calls: list[tuple[Any, ...]] = []
    inner = filt.filter

    def wrapper(state: Any, human: Any, u_nom: Any, dt: float) -> Any:
        u, info = inner(state, human, u_nom, dt)
        calls.append((state, human, np.array(u_nom), dt, np.array(u), info))
        return u, info

    filt.filter = wrapper  # type: ignore[method-assign]
    run(episode, seed=seed)
    filt.filter = inner  # type: ignore[method-assign]
    return filt, calls


def kind(info: FilterInfo) -> str:
    if info.status == "idle":
        return "idle" if info.n_active == 0 else "idle+rows"
    if info.status == "active":
        return "active"
    return "other"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["demo", "safety_lean"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--max-ticks", type=int, default=600, help="per kind and preset")
    a = ap.parse_args()
    compiled = _pair_kernel._get()
    print(f"compiled kernel: {'on' if compiled is not None else 'OFF (numba missing)'}")
    for preset in a.presets:
        filt, calls = record(preset, a.seed)
        by_kind: dict[str, list[tuple[Any, ...]]] = defaultdict(list)
        for c in calls:
            by_kind[kind(c[5])].append(c)
        print(f"\n{preset} (seed {a.seed}, {type(filt).__name__}): {len(calls)} filter calls")
        print(f"  {'kind':<10} {'calls':>6} {'compiled us':>12} {'reference us':>13} {'ratio':>6}")
        for k in ("idle", "idle+rows", "active", "other"):
            sample = by_kind.get(k, [])[: a.max_ticks]
            if not sample:
                continue
            times: dict[str, list[float]] = {"compiled": [], "reference": []}
            pm = float(getattr(filt.config, "position_margin", 0.0))
            for rep in range(a.repeat):
                for state, human, u_nom, dt, u_rec, info_rec in sample:
                    for path in (
                        ("compiled", "reference") if rep % 2 == 0 else ("reference", "compiled")
                    ):
                        _pair_kernel._kernel = compiled if path == "compiled" else None
                        # what the tick has computed before the filter runs: the arm's
                        # kinematics (world refresh) and the acceleration box (PD tracker)
                        filt.robot.capsule_kinematics(state.q)
                        acceleration_bounds(filt.robot, state.q, state.dq, dt, position_margin=pm)
                        t0 = time.thread_time()
                        u, info = filt.filter(state, human, u_nom, dt)
                        times[path].append(time.thread_time() - t0)
                        if u.tobytes() != u_rec.tobytes() or _bits(info) != _bits(info_rec):
                            raise AssertionError(f"{preset}: {path} path differs from the episode")
            _pair_kernel._kernel = compiled
            mc = 1e6 * statistics.median(times["compiled"])
            mr = 1e6 * statistics.median(times["reference"])
            print(f"  {k:<10} {len(sample):>6} {mc:>12.1f} {mr:>13.1f} {mc / mr:>6.2f}")
    print("\ntargets: idle <= 100 us, active <= 250 us (median)")


if __name__ == "__main__":
    main()
