"""Closed-loop estimate error per body part, against the true part speed (issue 12).

For every tick of an episode the planning centres plain SSA reads (`HumanEstimate.capsules`,
predicted to t + control_dt) are compared with the truth at t + control_dt (the next tick's
keypoints): e_n [m] = D_est - D_true, the estimate's error along the separation to the arm
(positive: the estimate is farther than the truth, the unsafe side), with the robot's
capsules at t + control_dt for both. The part's approach speed v_a [m/s] is the true
part's closing speed toward the arm (-dD_true/dt with the arm frozen). Printed per part:
quantiles of e_n over ticks within `--near` of the arm, binned by v_a, and the least-squares
e_n ~ e0 + tau v_a over the approaching ticks.

    python benchmarks/estimate_error.py --attack long_lean --controller ssa
    python benchmarks/estimate_error.py --tuning 0,1 --controller ssa
    python benchmarks/estimate_error.py --preset safety_touch --seed 0
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from proact.experiments.common import population
from proact.experiments.redteam import redteam_scenario
from proact.human.body import PARTS, BodyModel
from proact.sim import Scenario
from proact.sim.build import build_episode
from proact.sim.distances import body_segments_batch, part_distances_batch
from proact.sim.episode import run
from proact.sim.scenario import vary


def _scenarios(args: argparse.Namespace) -> list[tuple[str, Scenario, int]]:
    out = []
    for a in args.attack or []:
        out.append(
            (a, redteam_scenario(a, "none", args.controller, args.seed, time_limit=25.0), args.seed)
        )
    if args.tuning:
        pop = population("tuning")
        base = Scenario.preset("table1")
        for w in (int(x) for x in args.tuning.split(",")):
            sc = vary(
                base,
                {
                    "system": "proactive",
                    "worker": pop.worker(w, base.worker.population_size),
                    "layout": {"seed": pop.layout(w)},
                    "safety": {"controller": args.controller},
                    "time_limit": 200,
                },
            )
            out.append((f"tuning{w}", sc, pop.seed(w)))
    for preset in args.preset or []:  # as `proact study safety` runs it (full size)
        sc = vary(Scenario.preset(preset), {"safety": {"controller": args.controller}})
        out.append((preset, sc, args.seed))
    return out


def measure(name: str, scenario: Scenario, seed: int, extra: dict[str, Any]) -> dict[str, Any]:
    if extra:
        scenario = vary(scenario, extra)
    ep = build_episode(scenario, np.random.default_rng(seed))
    caps: list[tuple[np.ndarray, np.ndarray]] = []
    orig = ep.system.safety.filter

    def spy(state, human, u, dt):  # type: ignore[no-untyped-def]
        c = human.capsules
        a = np.full((len(PARTS), 3), np.nan)
        b = np.full((len(PARTS), 3), np.nan)
        if human.valid and c.names is not None:
            for i, n in enumerate(c.names):
                if n in PARTS and (human.person is None or human.person[i] == 0):
                    j = PARTS.index(n)
                    a[j], b[j] = c.a[i], c.b[i]
        caps.append((a, b))
        return orig(state, human, u, dt)

    ep.system.safety.filter = spy  # type: ignore[method-assign]
    log = run(ep, seed=seed)
    body = BodyModel()
    kp = log["keypoints"]
    rob = log["robot_capsules"]
    robot_r = np.array([s.radius for s in ep.world.robot.capsule_specs])
    ta, tb, r = body_segments_batch(body, kp)
    ea = np.stack([c[0] for c in caps])
    eb = np.stack([c[1] for c in caps])
    n = min(len(ea), len(kp)) - 2
    dt = scenario.rates.control_dt
    # estimate made at tick i for t_i + dt vs the truth at tick i + 1, arm at tick i + 1
    d_true = part_distances_batch(rob[1 : n + 1], robot_r, ta[1 : n + 1], tb[1 : n + 1], r)
    d_est = part_distances_batch(rob[1 : n + 1], robot_r, ea[:n], eb[:n], r)
    d_next = part_distances_batch(rob[1 : n + 1], robot_r, ta[2 : n + 2], tb[2 : n + 2], r)
    v_a = (d_true - d_next) / dt  # true part closing speed, arm frozen [m/s]
    e = d_est - d_true
    avoid = np.array([ep.spec.rules[q].avoid for q in PARTS])
    Dav = np.where(avoid[None, :], d_true, np.inf)
    i, j = np.unravel_index(int(np.nanargmin(Dav)), Dav.shape)
    closest = {
        "part": PARTS[j],
        "t": round(float(log["t"][i + 1]), 2),
        "D_true": round(float(d_true[i, j]), 3),
        "D_est": round(float(d_est[i, j]), 3),
        "v_part": round(float(v_a[i, j]), 3),
    }
    e = np.where(avoid[None, :], d_est - d_true, np.nan)
    return {"name": name, "e": e, "D": d_true, "v": v_a, "min": closest}


def report(rs: list[dict[str, Any]], near: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    e = np.concatenate([r["e"] for r in rs])
    D = np.concatenate([r["D"] for r in rs])
    v = np.concatenate([r["v"] for r in rs])
    for j, part in enumerate(PARTS):
        m = (D[:, j] < near) & np.isfinite(e[:, j]) & np.isfinite(v[:, j])
        if m.sum() < 20:
            continue
        ej, vj = e[m, j], v[m, j]
        row: dict[str, Any] = {
            "n": int(m.sum()),
            "p50": np.percentile(ej, 50),
            "p90": np.percentile(ej, 90),
            "p99": np.percentile(ej, 99),
        }
        bins = [(-9, 0.0), (0.0, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, 9)]
        for lo, hi in bins:
            k = (vj >= lo) & (vj < hi)
            if k.sum() >= 5:
                row[f"v[{lo},{hi})"] = (
                    int(k.sum()),
                    round(float(np.percentile(ej[k], 50)), 4),
                    round(float(np.percentile(ej[k], 90)), 4),
                )
        ap = vj > 0.05
        if ap.sum() >= 10:
            A = np.stack([np.ones(ap.sum()), vj[ap]], 1)
            coef = np.linalg.lstsq(A, ej[ap], rcond=None)[0]
            row["fit e0,tau"] = (round(float(coef[0]), 4), round(float(coef[1]), 4))
        out[part] = {
            k: (round(float(x), 4) if isinstance(x, float | np.floating) else x)
            for k, x in row.items()
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--attack", action="append")
    p.add_argument("--tuning", default="")
    p.add_argument("--preset", action="append", help="a scenario preset, e.g. safety_touch")
    p.add_argument("--controller", default="ssa")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--near", type=float, default=0.45)
    p.add_argument("--extra", default="{}")
    args = p.parse_args()
    rs = []
    for name, sc, seed in _scenarios(args):
        r = measure(name, sc, seed, json.loads(args.extra))
        print(name, "closest avoided", r["min"], flush=True)
        rs.append(r)
    for part, row in report(rs, args.near).items():
        print(part, row)


if __name__ == "__main__":
    main()
