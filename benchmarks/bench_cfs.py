"""CFS against SciPy SLSQP on the identical trajectory problem, horizons 20 and 50.

The problem (`proact.planning.demo.crossing_scene`): the Gen3 holding the container swings
from one side of a worker who leans in to the other; obstacles are the worker's 8 body
capsules plus 2 fixtures (10 capsules, 9 robot capsules, 90 pairs per step); the straight
joint path enters the forbidden zone. Both solvers get the same objective, limit rows and
distance constraints (CFS: linearised per iteration; SLSQP: exact, with analytic gradients)
and start from the same straight-line reference (`initial_trajectory`).

Printed per horizon: medians of wall time and of process CPU time (the machine is shared;
CPU time is the better estimate of an idle machine), iterations, objectives, relative
objective difference, feasibility and the SLSQP/CFS ratio; also CFS's time to its first
feasible iterate. Set `OPENBLAS_NUM_THREADS` (default here: 1) to change BLAS threading.

With `--baseline REV` (a git revision, e.g. one before a speed change) the CFS of that
revision (its src/proact/planning/cfs.py and kinematics.py, loaded from `git show` under
other module names) runs side by side on the same problems, interleaved run by run with the
current one so that both see the same machine load; printed: its medians, the speed-up and
the objective difference between the two.

Run: .venv/bin/python benchmarks/bench_cfs.py [--repeat N] [--slsqp-repeat M] [--horizons 20 50]
     [--baseline REV]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # tiny matrices: threads only cost

import argparse
import statistics
import subprocess
import sys
import time
import types
from pathlib import Path

from proact.geometry import Capsules
from proact.planning.cfs import CFSConfig, CFSPlanner, PlanResult
from proact.planning.demo import crossing_scene
from proact.planning.reference import solve_slsqp


def timed(fn: object, *args: object) -> tuple[PlanResult, float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    res = fn(*args)  # type: ignore[operator]
    return res, time.perf_counter() - t0, time.process_time() - c0


def load_baseline(rev: str) -> types.ModuleType:
    """The cfs module of git revision `rev`, importing that revision's kinematics."""
    root = Path(__file__).resolve().parents[1]

    def source(path: str) -> str:
        return subprocess.run(
            ["git", "show", f"{rev}:{path}"], cwd=root, check=True, capture_output=True, text=True
        ).stdout

    mods = {}
    for name, path, subst in (
        ("_baseline_kinematics", "src/proact/planning/kinematics.py", None),
        (
            "_baseline_cfs",
            "src/proact/planning/cfs.py",
            ("from proact.planning.kinematics import", "from _baseline_kinematics import"),
        ),
    ):
        src = source(path)
        if subst is not None:
            src = src.replace(*subst)
        mod = types.ModuleType(name)
        mod.__file__ = f"{rev}:{path}"
        sys.modules[name] = mod
        exec(compile(src, mod.__file__, "exec"), mod.__dict__)
        mods[name] = mod
    return mods["_baseline_cfs"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="CFS runs per horizon")
    ap.add_argument("--slsqp-repeat", type=int, default=1, help="SLSQP runs per horizon")
    ap.add_argument("--horizons", type=int, nargs="+", default=[20, 50])
    ap.add_argument("--flexion", type=float, default=0.2, help="worker lean [rad]")
    ap.add_argument("--swing", type=float, default=0.6, help="base swing [rad]")
    ap.add_argument("--dt", type=float, default=0.1, help="plan step [s]")
    ap.add_argument("--baseline", default=None, help="git revision whose CFS runs alongside")
    args = ap.parse_args()
    base = load_baseline(args.baseline) if args.baseline else None

    scene = crossing_scene(args.flexion, swing=args.swing)
    print(
        f"scene: flexion {args.flexion} rad, swing +-{args.swing} rad, "
        f"{len(scene.obstacles)} obstacle capsules x {scene.robot.n_capsules} robot capsules; "
        f"dt {args.dt} s; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cpus"
    )
    header = (
        f"{'n':>3} {'solver':>6} {'wall med [ms]':>14} {'cpu med [ms]':>13} {'iters':>6} "
        f"{'objective':>12} {'feasible':>8} {'min clr [m]':>11}"
    )
    for n in args.horizons:
        planner = CFSPlanner(scene.robot, CFSConfig(horizon=n, dt=args.dt))
        prob = planner.problem(scene.q_start, None, scene.q_goal, scene.obstacles, scene.d_min)
        planner.plan(prob)  # warm-up (imports, caches)
        if base is not None:
            bplanner = base.CFSPlanner(scene.robot, base.CFSConfig(horizon=n, dt=args.dt))
            bprob = bplanner.problem(
                scene.q_start, None, scene.q_goal, scene.obstacles, scene.d_min
            )
            bplanner.plan(bprob)
            cfs_runs, base_runs = [], []
            for _ in range(args.repeat):  # interleaved: both see the same load
                cfs_runs.append(timed(planner.plan, prob))
                base_runs.append(timed(bplanner.plan, bprob))
        else:
            cfs_runs = [timed(planner.plan, prob) for _ in range(args.repeat)]
        sl_runs = [timed(solve_slsqp, planner, prob) for _ in range(args.slsqp_repeat)]
        # CFS's first feasible iterate: the smallest iteration budget giving a feasible plan.
        first = None
        for k in range(1, 8):
            p1 = CFSPlanner(scene.robot, CFSConfig(horizon=n, dt=args.dt, max_iterations=k))
            r1, w1, c1 = timed(p1.plan, prob)
            if r1.feasible:
                first = (k, w1, c1, r1.objective)
                break
        print()
        print(header)
        rows = []
        for name, runs in (("CFS", cfs_runs), ("SLSQP", sl_runs)):
            res = runs[-1][0]
            wall = statistics.median(r[1] for r in runs)
            cpu = statistics.median(r[2] for r in runs)
            rows.append((wall, cpu, res))
            print(
                f"{n:>3} {name:>6} {wall * 1e3:>14.2f} {cpu * 1e3:>13.2f} {res.iterations:>6} "
                f"{res.objective:>12.8f} {res.feasible!s:>8} {res.min_clearance:>11.2e}"
            )
        (cw, cc, cr), (sw, sc_, sr) = rows
        rel = abs(cr.objective - sr.objective) / abs(sr.objective)
        print(
            f"    ratio SLSQP/CFS: wall {sw / cw:.1f}x, cpu {sc_ / cc:.1f}x; "
            f"relative objective difference {rel:.2e} ({'<=' if rel <= 1e-4 else '>'} 1e-4); "
            f"CFS status {cr.status!r}, {cr.qp_solves} QP solves"
        )
        if base is not None:
            br = base_runs[-1][0]
            bw = statistics.median(r[1] for r in base_runs)
            bc = statistics.median(r[2] for r in base_runs)
            relb = abs(cr.objective - br.objective) / abs(br.objective)
            print(
                f"    baseline CFS ({args.baseline}): wall {bw * 1e3:.2f} ms, "
                f"cpu {bc * 1e3:.2f} ms, "
                f"{br.iterations} iterations, objective {br.objective:.10f}; "
                f"speed-up wall {bw / cw:.2f}x, cpu {bc / cc:.2f}x; "
                f"objective difference current vs baseline {relb:.2e}"
            )
        # Replanning: the worker moved 3 cm toward the robot; both solvers start from the
        # previous (converged) plan, as the replanner does.
        moved = Capsules(
            scene.obstacles.a - [0.03, 0.0, 0.0],
            scene.obstacles.b - [0.03, 0.0, 0.0],
            scene.obstacles.radius,
            scene.obstacles.names,
        )
        prob2 = planner.problem(scene.q_start, None, scene.q_goal, moved, scene.d_min)
        warm = cr.trajectory[1:]
        w_runs = [timed(planner.plan, prob2, warm) for _ in range(args.repeat)]
        ws_runs = [timed(solve_slsqp, planner, prob2, warm) for _ in range(args.slsqp_repeat)]
        wr, wsr = w_runs[-1][0], ws_runs[-1][0]
        ww = statistics.median(r[1] for r in w_runs)
        wc = statistics.median(r[2] for r in w_runs)
        sw2 = statistics.median(r[1] for r in ws_runs)
        sc2 = statistics.median(r[2] for r in ws_runs)
        rel2 = abs(wr.objective - wsr.objective) / abs(wsr.objective)
        print(
            f"    warm replan (worker 3 cm closer): CFS wall {ww * 1e3:.2f} ms, "
            f"cpu {wc * 1e3:.2f} ms, "
            f"{wr.iterations} iterations, feasible {wr.feasible}; SLSQP wall {sw2 * 1e3:.1f} ms, "
            f"cpu {sc2 * 1e3:.1f} ms, {wsr.iterations} iterations, feasible {wsr.feasible}; "
            f"ratio wall {sw2 / ww:.1f}x, cpu {sc2 / wc:.1f}x; objective difference {rel2:.2e}"
        )
        if first is not None:
            k, w1, c1, j1 = first
            print(
                f"    CFS first feasible iterate: iteration {k}, wall {w1 * 1e3:.2f} ms, "
                f"cpu {c1 * 1e3:.2f} ms, objective {j1:.6f} "
                f"({(j1 - cr.objective) / cr.objective:+.2%} vs converged)"
            )


if __name__ == "__main__":
    main()
