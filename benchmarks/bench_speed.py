"""Speed of this checkout against a baseline checkout, in one interleaved run (issue 14).

    .venv/bin/python benchmarks/bench_speed.py [--baseline /work/main/src] [--rounds 3]
        [--study-episodes 20] [--study-time 4] [--skip-study]

Every measurement runs in a fresh process with PYTHONPATH set to one of the two source trees,
the trees alternating (A B, B A, ...), so both see the same machine load; medians and the
ratio this/baseline are printed (the machine is shared: compare ratios, not absolute times).

1. start-up: wall time of `python -c "import proact.sim, proact.experiments.runner"` and
   whether torch got imported; and the whole of what a study's worker process does before its
   first tick: those imports, then building the first episode (`build_episode`, the `short`
   preset) and loading the safety filter's compiled kernel where the tree has one (numba's
   import and its on-disk cache, which the first tick would load), with the worker's
   single-threaded BLAS (`SINGLE_THREAD_ENV`); `--bytecode-cache`
   measures both with compiled bytecode kept between runs (`PYTHONPYCACHEPREFIX` under the
   system's temporary directory, a warm-up run first; neither tree is written to), as an
   installed or repeatedly run checkout has it (this environment sets
   PYTHONDONTWRITEBYTECODE, so every process compiles proact's ~80 modules again); without
   it, each tree is measured as it is: with the bytecode next to its sources where it has
   some (`make bytecode`, which `make demo` / `make test` run; Python reads it whatever
   PYTHONDONTWRITEBYTECODE says); the run prints how many of each tree's modules have
   up-to-date bytecode there;
2. the demo episode (seed 0), one per round and tree: simulated seconds per CPU second and per
   wall second, the median CPU time of a control tick (`System.tick`) and of the stages'
   calls (thread CPU time, so that other processes' load does not count), and the stages'
   shares of the tick;
3. a study of `--study-episodes` short episodes (the `short` preset cut at `--study-time`
   simulated seconds, seeds 0..) through `run_jobs` on 1 and on 2 worker processes, the whole
   process timed (start-up included): the 2-worker speed-up over 1.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1] / "src"

STARTUP = "import sys; import proact.sim, proact.experiments.runner; print('torch' in sys.modules)"

FIRST_EPISODE = r"""
import sys
import numpy as np
import proact.sim, proact.experiments.runner
from proact.sim import Scenario
from proact.sim.build import build_episode
build_episode(Scenario.preset("short"), np.random.default_rng(0))
try:  # a tree with the compiled pair kernel loads it at its first tick: count it here
    from proact.control._pair_kernel import warm
    warm()
except ImportError:
    pass
print('torch' in sys.modules)
"""

# A study worker's threading (`proact.experiments.runner.SINGLE_THREAD_ENV`), spelt out here so
# that the baseline tree need not have the constant.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

EPISODE = r"""
import json, sys, time
from collections import defaultdict
import numpy as np
from proact.sim import Scenario
from proact.sim.build import build_episode
from proact.sim.episode import run

episode = build_episode(Scenario.preset("demo"), np.random.default_rng(0))
system = episode.system
calls = defaultdict(list)

def timed(obj, name, label):
    fn = getattr(obj, name)
    def wrapper(*args, **kwargs):
        t0 = time.thread_time()  # CPU of this thread: robust to the machine's load
        try:
            return fn(*args, **kwargs)
        finally:
            calls[label].append(time.thread_time() - t0)
    setattr(obj, name, wrapper)

timed(system, "tick", "tick")
# the tick's frame intake: `take` where the tree has it (it replaced `step` in the tick)
timed(system.perception, "take" if hasattr(system.perception, "take") else "step",
      "perception step")
timed(system.perception, "estimate", "perception estimate")
timed(system.planner, "update", "replan update")
timed(system.planner, "reference", "replan reference")
timed(system.tracker, "control", "PD")
timed(system.safety, "filter", "safety filter")
timed(episode.worker, "step", "worker")
c0, w0 = time.process_time(), time.perf_counter()
log = run(episode, seed=0)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
print(json.dumps({
    "sim": log.duration, "cpu": cpu, "wall": wall, "ticks": len(log["t"]),
    "completed": bool(log.completed),
    "median_us": {k: 1e6 * float(np.median(v)) for k, v in calls.items()},
    "total_s": {k: float(np.sum(v)) for k, v in calls.items()},
}))
"""

STUDY = r"""
import sys
from proact.experiments.runner import Engine, Job, run_jobs
from proact.sim import Scenario
from proact.sim.scenario import vary

n, limit, workers = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
sc = vary(Scenario.preset("short"), {"time_limit": limit})
results = run_jobs([Job(sc, seed) for seed in range(n)], engine=Engine(workers=workers))
print(len(results))
"""


def _run(
    src: Path, code: str, *args: str, env_extra: dict[str, str] | None = None
) -> tuple[float, float, str]:
    """Run `code` in a fresh interpreter on the tree `src` (with `env_extra` set): wall [s],
    CPU of the process and its children [s], and the last line printed."""
    env = dict(os.environ, PYTHONPATH=str(src), **(env_extra or {}))
    if env.get("PYTHONDONTWRITEBYTECODE") == "":
        del env["PYTHONDONTWRITEBYTECODE"]  # an empty value asks for bytecode to be written
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if res.returncode != 0:
        raise RuntimeError(f"{src}: child failed:\n{res.stderr[-3000:]}")
    return wall, cpu, res.stdout.strip().splitlines()[-1]


def bytecode_state(src: Path) -> tuple[int, int]:
    """(modules of `src`/proact with up-to-date bytecode next to them, modules): a `.pyc` in
    `__pycache__` for this interpreter whose header records the source's mtime and size (the
    check the import system makes; `sys.pycache_prefix` is not consulted)."""
    import importlib.util

    fresh = total = 0
    for py in sorted((src / "proact").rglob("*.py")):
        total += 1
        pyc = Path(importlib.util.cache_from_source(str(py), optimization=""))
        pyc = py.parent / "__pycache__" / pyc.name
        try:
            head = pyc.read_bytes()[:16]
        except OSError:
            continue
        st = py.stat()
        flags = int.from_bytes(head[4:8], "little")
        ok = head[:4] == importlib.util.MAGIC_NUMBER and flags == 0
        ok = ok and int.from_bytes(head[8:12], "little") == int(st.st_mtime) & 0xFFFFFFFF
        fresh += ok and int.from_bytes(head[12:16], "little") == st.st_size & 0xFFFFFFFF
    return fresh, total


def _med(xs: list[float]) -> float:
    return statistics.median(xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, default=Path("/work/main/src"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--startup-rounds", type=int, default=5)
    ap.add_argument("--study-episodes", type=int, default=20)
    ap.add_argument("--study-time", type=float, default=4.0)
    ap.add_argument("--skip-study", action="store_true")
    ap.add_argument("--bytecode-cache", action="store_true", help="start-up with cached bytecode")
    a = ap.parse_args()
    trees = {"baseline": a.baseline.resolve(), "this": HERE}
    print(f"baseline {trees['baseline']}, this {trees['this']}")
    print(f"load average {os.getloadavg()}, cpus {os.cpu_count()}", flush=True)
    for name, src in trees.items():
        fresh, total = bytecode_state(src)
        print(f"  {name}: {fresh} of {total} modules with up-to-date bytecode beside the sources")

    def order(k: int) -> list[str]:
        return ["baseline", "this"] if k % 2 == 0 else ["this", "baseline"]

    # 1. start-up
    cache: dict[str, dict[str, str]] = {k: {} for k in trees}
    if a.bytecode_cache:
        root = Path(tempfile.gettempdir()) / "bench_speed_pycache"
        for name in trees:
            cache[name] = {"PYTHONPYCACHEPREFIX": str(root / name), "PYTHONDONTWRITEBYTECODE": ""}
            _run(trees[name], FIRST_EPISODE, env_extra=cache[name])  # warm-up: writes the cache
        print(f"start-up with bytecode cached under {root}")
    start: dict[str, list[float]] = {k: [] for k in trees}
    start_cpu: dict[str, list[float]] = {k: [] for k in trees}
    first: dict[str, list[float]] = {k: [] for k in trees}
    first_cpu: dict[str, list[float]] = {k: [] for k in trees}
    torch_seen: dict[str, str] = {}
    for k in range(a.startup_rounds):
        for name in order(k):
            wall, cpu, out = _run(trees[name], STARTUP, env_extra=cache[name])
            start[name].append(wall)
            start_cpu[name].append(cpu)
            torch_seen[name] = out
            wall, cpu, _ = _run(trees[name], FIRST_EPISODE, env_extra={**WORKER_ENV, **cache[name]})
            first[name].append(wall)
            first_cpu[name].append(cpu)
    print("\nstart-up (import proact.sim + runner, whole process, median):")
    for name in trees:
        print(
            f"  {name:>8}: wall {_med(start[name]):.2f} s, cpu {_med(start_cpu[name]):.2f} s "
            f"(torch imported: {torch_seen[name]})"
        )
    print(
        f"  ratio this/baseline: wall {_med(start['this']) / _med(start['baseline']):.2f}, "
        f"cpu {_med(start_cpu['this']) / _med(start_cpu['baseline']):.2f}",
        flush=True,
    )
    print("worker start-up (imports + the first episode built, single-threaded, median):")
    for name in trees:
        print(f"  {name:>8}: wall {_med(first[name]):.2f} s, cpu {_med(first_cpu[name]):.2f} s")
    print(
        f"  ratio this/baseline: wall {_med(first['this']) / _med(first['baseline']):.2f}, "
        f"cpu {_med(first_cpu['this']) / _med(first_cpu['baseline']):.2f}",
        flush=True,
    )
    if a.rounds == 0:
        return

    # 2. the demo episode
    eps: dict[str, list[dict[str, Any]]] = {k: [] for k in trees}
    for k in range(a.rounds):
        for name in order(k):
            _, _, out = _run(trees[name], EPISODE)
            eps[name].append(json.loads(out))
            e = eps[name][-1]
            print(
                f"  round {k} {name:>8}: {e['sim'] / e['cpu']:5.1f}x real time per CPU s, "
                f"tick median {e['median_us']['tick']:.0f} us",
                flush=True,
            )
    print("\ndemo episode, seed 0 (medians over rounds):")
    summary: dict[str, dict[str, float]] = {}
    for name in trees:
        rows = eps[name]
        s = {
            "x_cpu": _med([r["sim"] / r["cpu"] for r in rows]),
            "x_wall": _med([r["sim"] / r["wall"] for r in rows]),
            "cpu_per_tick_us": _med([1e6 * r["cpu"] / r["ticks"] for r in rows]),
        }
        for key in rows[0]["median_us"]:
            s[f"median {key} us"] = _med([r["median_us"][key] for r in rows])
        for key in rows[0]["total_s"]:
            s[f"share {key}"] = _med([r["total_s"][key] / r["total_s"]["tick"] for r in rows])
        # per tick on average: the take may do the estimate's work ahead (`take(ahead=...)`),
        # so the two stages are also summed
        for key in rows[0]["total_s"]:
            s[f"mean {key} us/tick"] = _med([1e6 * r["total_s"][key] / r["ticks"] for r in rows])
        s["mean perception take+estimate us/tick"] = _med(
            [1e6 * (r["total_s"]["perception step"] + r["total_s"]["perception estimate"])
             / r["ticks"] for r in rows]
        )  # fmt: skip
        summary[name] = s
        print(f"  {name}: {rows[0]['ticks']} ticks, completed {rows[0]['completed']}")
    print(f"  {'':<34}{'baseline':>12}{'this':>12}{'this/base':>11}")
    for key in summary["this"]:
        b, t = summary["baseline"].get(key, float("nan")), summary["this"][key]
        print(f"  {key:<34}{b:12.3f}{t:12.3f}{t / b:11.2f}")

    # 3. the study, whole process
    if a.skip_study:
        return
    study: dict[tuple[str, int], list[float]] = {}
    for k in range(max(1, a.rounds - 1)):
        for name in order(k):
            for workers in (1, 2) if k % 2 == 0 else (2, 1):
                wall, cpu, _ = _run(
                    trees[name], STUDY, str(a.study_episodes), str(a.study_time), str(workers)
                )
                study.setdefault((name, workers), []).append(wall)
                print(
                    f"  round {k} {name:>8} {workers} worker(s): wall {wall:.1f} s, "
                    f"cpu {cpu:.1f} s",
                    flush=True,
                )
    print(
        f"\nstudy of {a.study_episodes} 'short' episodes cut at {a.study_time} s, whole process "
        "(median wall):"
    )
    for name in trees:
        one, two = _med(study[(name, 1)]), _med(study[(name, 2)])
        print(
            f"  {name:>8}: 1 worker {one:.1f} s, 2 workers {two:.1f} s, speed-up {one / two:.2f}x"
        )
    print(f"load average after {os.getloadavg()}")


if __name__ == "__main__":
    main()
