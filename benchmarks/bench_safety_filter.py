"""One safety-filter tick: proact's SSA (closed form / quadprog, nothing rebuilt) against the same
filter written as an OSQP problem set up afresh every tick (the common practice).

Both sides do the same work before the solve (FK, all robot x avoided-human distances and
gradients, the drift, the rows (G, h) and the acceleration box, via `SSA.build`); they differ
only in how the QP is solved. Printed: medians over interleaved repetitions [us], the ratio, the
breakdown of proact's tick, and how far OSQP's answer (default settings) is from the exact one
and how much it violates the safety rows.

The breakdown also compares the closed-form drift (default) with the finite-difference one
(a second FK + distance evaluation), which the filter used before.

Run: .venv/bin/python benchmarks/bench_safety_filter.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import osqp
import scipy.sparse as sp

from proact.container import robot_with_container
from proact.control import (
    SSA,
    PDTracker,
    RobotState,
    RobustSSA,
    SSAConfig,
    braking_control,
    solve_projection,
)
from proact.control.safety_index import evaluate_pairs
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.robot import pair_distances

Q_HOME = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.9, 0.0])
_KP_REL = np.array(
    [
        [-0.08, 0.0, 0.72],
        [0.0, 0.0, 0.55],
        [0.0, -0.2, 0.52],
        [-0.1, -0.25, 0.25],
        [-0.3, -0.2, 0.15],
        [0.0, 0.2, 0.52],
        [0.05, 0.25, 0.25],
        [0.0, 0.22, 0.0],
        [0.05, 0.0, 0.05],
    ]
)


def worker(x0: float, v: float) -> HumanEstimate:
    kp = _KP_REL.copy()
    kp[:, 0] += x0
    caps = BodyModel().capsules(kp)
    n = len(caps)
    vel = np.tile([v, 0.0, 0.0], (n, 1))
    return HumanEstimate(caps, vel, vel.copy(), np.full(n, 0.02), np.full(n, 0.1), True, 0.0, 0.0)


def osqp_tick(
    filt: SSA, state: RobotState, human: HumanEstimate, u_nom: np.ndarray, dt: float
) -> tuple[np.ndarray, str]:
    """The same filter with its QP set up in a fresh OSQP solver (default settings)."""
    prob = filt.build(state, human, dt)
    dof = u_nom.shape[0]
    if prob.G.shape[0] == 0:
        return np.clip(u_nom, prob.lo, prob.hi), "no rows"
    P = sp.identity(dof, format="csc")
    A = sp.csc_matrix(np.vstack([prob.G, np.eye(dof)]))
    lo = np.concatenate([np.full(prob.G.shape[0], -np.inf), prob.lo])
    hi = np.concatenate([prob.h, prob.hi])
    solver = osqp.OSQP()
    solver.setup(P, -u_nom, A, lo, hi, verbose=False)
    res = solver.solve()
    if res.info.status != "solved" or res.x is None or not np.isfinite(res.x).all():
        return braking_control(filt.robot, state.dq, dt), str(res.info.status)  # brake
    return np.asarray(res.x), "solved"


def median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


def interleaved(fns: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """Median time [us] of each function, run round-robin so load changes hit all alike."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():  # warm-up
        for _ in range(20):
            f()

    for _ in range(repeat):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
    return {k: median_us(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=400)
    args = ap.parse_args()
    robot = robot_with_container()
    spec = SafetySpec.default()
    dt = 0.001  # [s] the arm's 1 kHz command period
    state = RobotState(Q_HOME, np.full(robot.dof, 0.05))
    u_nom = np.full(robot.dof, 0.5)
    scenes = {
        "idle (worker 1 m away)": worker(2.0, 0.0),
        "leaning in 0.3 m/s": worker(1.06, -0.3),
        "approaching 0.2 m/s": worker(1.09, -0.2),
        "inside d_min, 0.3 m/s": worker(1.0, -0.3),
    }
    print(f"robot: {robot.n_capsules} capsules; dt = {dt * 1e3:.0f} ms; medians of {args.repeat}")
    header = (
        f"{'scene':24s} {'filter':10s} {'rows':>4s} {'proact solver':>15s} {'proact [us]':>12s} "
        f"{'OSQP rebuilt [us]':>18s} {'ratio':>6s} {'OSQP status':>18s} {'|du| OSQP':>10s} "
        f"{'viol OSQP':>10s}"
    )
    print(header)
    for scene, human in scenes.items():
        for cls in (SSA, RobustSSA):
            filt = cls(robot, spec)
            u, info = filt.filter(state, human, u_nom, dt)
            u_osqp, osqp_status = osqp_tick(filt, state, human, u_nom, dt)
            prob = filt.build(state, human, dt)
            viol = 0.0
            if prob.G.shape[0] and osqp_status == "solved":
                norm = np.linalg.norm(prob.G, axis=1)
                viol = float(np.max((prob.G @ u_osqp - prob.h) / norm, initial=0.0))
            t = interleaved(
                {
                    "proact": lambda f=filt, h=human: f.filter(state, h, u_nom, dt),
                    "osqp": lambda f=filt, h=human: osqp_tick(f, state, h, u_nom, dt),
                },
                args.repeat,
            )
            du = np.linalg.norm(u_osqp - u) if osqp_status == "solved" else float("nan")
            print(
                f"{scene:24s} {cls.__name__:10s} {prob.G.shape[0]:4d} {info.solver:>15s} "
                f"{t['proact']:12.1f} {t['osqp']:18.1f} {t['osqp'] / t['proact']:6.2f} "
                f"{osqp_status:>18s} {du:10.2e} {max(viol, 0.0):10.2e}"
            )
    # Breakdown of one active SSA tick (quadprog).
    filt = SSA(robot, spec)
    human = scenes["leaning in 0.3 m/s"]
    prob = filt.build(state, human, dt)
    caps, va, vb = human.capsules, human.vel_a, human.vel_b
    brake = braking_control(robot, state.dq, dt)
    far = scenes["idle (worker 1 m away)"]
    robust = RobustSSA(robot, spec)
    fd_filt = SSA(robot, spec, SSAConfig(drift="finite_difference"))
    tracker = PDTracker(robot)
    q_ref = Q_HOME + 0.1

    def control_tick(h: HumanEstimate) -> object:
        """One control tick without replanning: state, PD nominal toward q_ref, SSA filter."""
        st = RobotState(state.q, state.dq)
        return filt.filter(st, h, tracker.control(st, q_ref, dt=dt), dt)

    parts = interleaved(
        {
            "pair_distances (FK + distances + gradients)": lambda: pair_distances(
                robot, state.q, caps
            ),
            "evaluate_pairs (+ rates)": lambda: evaluate_pairs(
                robot, state.q, state.dq, caps, va, vb
            ),
            "build (eval + analytic drift + rows + box)": lambda: filt.build(state, human, dt),
            "build, drift='finite_difference'": lambda: fd_filt.build(state, human, dt),
            "solve_projection": lambda: solve_projection(
                u_nom, prob.G, prob.h, prob.lo, prob.hi, brake=brake
            ),
            "whole tick": lambda: filt.filter(state, human, u_nom, dt),
            "control tick (state + PD nominal + SSA), active": lambda: control_tick(human),
            "control tick (state + PD nominal + SSA), idle": lambda: control_tick(far),
            "idle tick (worker 1 m away), SSA": lambda: filt.filter(state, far, u_nom, dt),
            "idle tick (worker 1 m away), RobustSSA": lambda: robust.filter(state, far, u_nom, dt),
        },
        args.repeat,
    )
    print("\nbreakdown of an active SSA tick, leaning-in scene, and idle ticks (medians [us]):")
    for k, v in parts.items():
        print(f"  {k:46s} {v:8.1f}")


if __name__ == "__main__":
    main()
