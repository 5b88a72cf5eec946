"""Where the intention network loses against perfect intention, per surface change.

Runs rows of the ablation (`proact.experiments.ablation`, default no_network, proactive,
oracle) on the same (worker, layout, seed) triples of one population
(`proact.experiments.ablation.jobs`), keeps every episode's log under ``--out``
(``ROW_WWW/``; an existing log is not run again), and reports per row:

- task time and the worker's wait [s] (means over the workers every row completed), reach
  recall, mean lead [s], false alerts per episode;
- per *surface change* (the reach for the first block of a surface, other than the task's
  first: the block the robot must turn for), from the logs: `already`, the fraction where
  the robot's goal was that surface at the reach start (pre-positioning, anticipation);
  `turn` [s], reach start -> the goal becomes the surface (the others); `ready` [s], reach
  start -> the surface faces the worker, settled; `grasp` [s]; `wait` [s], the worker's time
  in a 'wait*' phase from the reach start to the block's insertion; `wrong`, goal changes to
  another surface before the right one;
- the network's share of what perfect intention buys over the constant "other",
  (T_other - T_network) / (T_other - T_perfect), of task time and of the worker's wait, with
  a paired percentile bootstrap 95 % interval over workers (`network_share`), and the paired
  reduction vs the baseline when a baseline row is there.

Rows the logs do not hold (e.g. baseline and oracle, which a policy change does not touch) can
be read from an ablation run of the same population (``--ablation
runs/<out>/ablation/episodes.csv``) or from a Table I run of the same population (``--table1
runs/<out>/table1/episodes.csv``:
its random-layout workers are the ablation's triples, layout 1000 + i, seed 5000 + i on the
evaluation population); such rows have no per-surface-change figures.

    python benchmarks/intention_lag.py --workers 24 --jobs 2 --population tuning --out DIR
    python benchmarks/intention_lag.py --workers 24 --population evaluation --out DIR \\
        --rows proactive,no_network --table1 runs/x/table1/episodes.csv --analyse

``--replay`` (with the proactive logs of an earlier build in ``--out``) replays turn bars
(`PolicyConfig.display_threshold`, `display_k`) on their logged intention frames
(`replay_turn`): how the shipped bar was chosen.

``--record`` runs the proactive row with the reach cue off and keeps, per intention frame,
what the intention stage saw (perceived keypoints, perceived blocks, the network's
probabilities, the believed task state) in ``cue_WWW.npz`` beside the logs; ``--cue-replay``
replays reach-cue settings (`proact.intention.cue.ReachCueConfig`) on those frames
(`replay_cue`): per surface change, the turn time and wrong turns of the shipped turn bar on
the fused probabilities, and the false turns over the whole episode. How the cue's
parameters were chosen (tuning workers only).
"""

from __future__ import annotations

import argparse
import csv
import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.container import surface_of_block
from proact.experiments.ablation import AblationDesign, jobs, network_share
from proact.experiments.common import paired_bootstrap, paired_reduction
from proact.intention.cue import ReachCue, ReachCueConfig, fuse
from proact.policy import CollaborationPolicy, DisplaySurface, PolicyConfig
from proact.sim import Scenario
from proact.sim.episode import EpisodeLog, run_episode
from proact.sim.metrics import summarize
from proact.task import container_task

_RECORD_KEYS = (
    "completed",
    "task_time",
    "worker_wait_time",
    "reaches",
    "reaches_recognised",
    "lead_time_mean",
    "alerts_false",
    "contacts_avoided",
)


@dataclass(frozen=True)
class SurfaceChange:
    """One reach for the first block of a surface (module docstring); times [s] from the
    reach start, NaN when it never happened in the episode."""

    block: int
    surface: int
    reach_start: float  # [s] episode time
    first: bool  # the task's first surface (the robot's first move, not a turn)
    already: bool
    turn: float
    ready: float
    grasp: float
    wait: float
    wrong: int


def surface_changes(log: EpisodeLog) -> list[SurfaceChange]:
    """Every reach for the first block of a surface in `log`, in order (module docstring)."""
    t = log["t"]
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else 0.0
    ti = log["true_intention"].astype(int)
    goal = log["goal_surface"].astype(int)
    face = log["facing_surface"].astype(int)
    settled = log["settled"].astype(bool)
    phases = [str(p) for p in log.meta["phases"]]
    waiting = np.isin(log["phase"], [i for i, p in enumerate(phases) if p.startswith("wait")])
    inserted = log["n_inserted"].astype(int)
    grasps = [(e["t"], e["block"]) for e in log.events if e["kind"] == "grasp"]

    def first_at(start: int, ok: np.ndarray) -> int:
        hit = np.flatnonzero(ok[start:])
        return start + int(hit[0]) if hit.size else n

    out: list[SurfaceChange] = []
    seen: set[int] = set()
    k = 1
    while k < n:
        b = int(ti[k])
        if b <= 0 or ti[k - 1] == b:
            k += 1
            continue
        start = k
        while k < n and ti[k] == b:
            k += 1
        surf = surface_of_block(b)
        if surf in seen:
            continue
        seen.add(surf)
        turn = first_at(start, goal == surf)
        ready = first_at(start, (face == surf) & settled)
        done = first_at(start, inserted > inserted[start])
        g = next((tg for tg, gb in grasps if gb == b and tg >= t[start] - 1e-9), np.nan)
        wrong = int(np.count_nonzero(np.diff(goal[start : min(turn, n)]) != 0))

        def rel(j: int, start: int = start) -> float:
            return (j - start) * dt if j < n else float("nan")

        out.append(
            SurfaceChange(
                block=b,
                surface=surf,
                reach_start=float(t[start]),
                first=len(seen) == 1,
                already=bool(goal[start] == surf),
                turn=rel(turn),
                ready=rel(ready),
                grasp=float(g - t[start]),
                wait=float(np.count_nonzero(waiting[start:done])) * dt,
                wrong=wrong,
            )
        )
    return out


def replay_turn(log: EpisodeLog, config: PolicyConfig) -> list[tuple[float, int]]:
    """Replay `config`'s policy on the logged intention frames of a proactive episode, per
    surface change the robot had to turn for (`surface_changes`, not the first surface, not
    already shown): (seconds from the reach start until the policy's target is the right
    surface, capped at the grasp + 0.3 s; wrong targets adopted before it). Open loop: the
    worker and the tracked task state are the log's (no held-block override, no
    anticipation), so it compares decision rules on the same probabilities."""
    graph = container_task()
    t, probs = log["t"], log["probs"]
    tracked = log["n_tracked"].astype(int)
    inserted = [e["block"] for e in log.events if e["kind"] == "insert" and e.get("accepted", True)]
    goal = log["goal_surface"].astype(int)
    new = np.flatnonzero(np.any(probs[1:] != probs[:-1], axis=1)) + 1  # intention frames
    out: list[tuple[float, int]] = []
    for c in surface_changes(log):
        if c.first or c.already or not np.isfinite(c.grasp):
            continue
        k0 = int(np.searchsorted(t, c.reach_start - 1e-9))
        cap = c.grasp + 0.3
        pol = CollaborationPolicy(graph, config.with_changes({"anticipate": False}))
        pol.reset(DisplaySurface(int(goal[k0])) if goal[k0] > 0 else None)
        cur, wrong, when = int(goal[k0]), 0, cap
        for k in new[(new >= k0 - 3) & (t[new] <= c.reach_start + cap)]:
            state = graph.state(inserted[: tracked[k]])
            d = pol.step_proba(probs[k], state)
            target = int(d.target.surface) if d.target is not None else 0
            if target != cur:
                wrong += int(target != c.surface)
                cur = target
            if cur == c.surface:
                when = max(float(t[k] - c.reach_start), 0.0)
                break
        out.append((when, wrong))
    return out


def _replay(folders: list[Path]) -> None:
    """The sweep the shipped turn bar was chosen on (module docstring, ``--replay``)."""
    logs = [EpisodeLog.load(f) for f in folders if (f / "episode.json").exists()]
    base = Scenario.preset("table1").policy
    variants: list[dict[str, Any]] = [{"display_threshold": None, "display_k": None}]
    variants += [
        {"display_threshold": th, "display_k": k}
        for th in (0.5, 0.55, 0.6, 0.65, 0.7)
        for k in (1, 2)
    ]
    for v in variants:
        res = np.array([r for log in logs for r in replay_turn(log, base.with_changes(v))])
        if res.size:
            print(f"{v}: n={len(res)} turn {res[:, 0].mean():.3f} s, wrong {int(res[:, 1].sum())}")


def _record(args: tuple[Scenario, int, str]) -> str:
    """Run one proactive episode with the cue off, keeping the intention stage's inputs."""
    from proact.sim import system as system_module

    scenario, seed, folder = args
    path = Path(folder)
    out = path.parent / f"cue_{path.name.rsplit('_', 1)[1]}.npz"
    if out.exists() and (path / "episode.json").exists():
        return folder
    frames: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, int]] = []
    original = system_module.System._intend

    def intend(self: system_module.System, t: float) -> bool:
        new = original(self, t)
        if new and self.intention is not None:
            kp = self.perception.keypoints_now(t)
            frames.append(
                (t, kp.copy(), self._objects.copy(), self._probs.copy(), self.progress.state.index)
            )
        return new

    system_module.System._intend = intend  # type: ignore[method-assign]
    try:
        sc = scenario.with_changes({"reach_cue": {"enabled": False}})
        run_episode(scenario=sc, seed=seed).save(path)
    finally:
        system_module.System._intend = original  # type: ignore[method-assign]
    np.savez_compressed(
        out,
        t=np.array([f[0] for f in frames]),
        keypoints=np.stack([f[1] for f in frames]),
        objects=np.stack([f[2] for f in frames]),
        probs=np.stack([f[3] for f in frames]),
        state=np.array([f[4] for f in frames]),
    )
    return folder


def fused_probs(frames: dict[str, np.ndarray], config: ReachCueConfig) -> np.ndarray:
    """(n_frames, 13) the recorded network probabilities fused with `config`'s cue."""
    graph = container_task()
    cue = ReachCue(config)
    cand: dict[int, np.ndarray] = {}
    out = np.empty_like(frames["probs"])
    for i in range(len(frames["t"])):
        s = int(frames["state"][i])
        if s not in cand:
            st = graph.state(s)
            ops = [graph.operation_of_intention(b) for b in range(1, 13)]
            cand[s] = np.array([o is not None and graph.violation(st, o) is None for o in ops])
        kp, obj = frames["keypoints"][i], frames["objects"][i]
        ll = cue.update(float(frames["t"][i]), kp, obj, cand[s])
        out[i] = fuse(frames["probs"][i], ll) if config.enabled else frames["probs"][i]
    return out


def replay_cue(
    log: EpisodeLog, frames: dict[str, np.ndarray], cue: ReachCueConfig, policy: PolicyConfig
) -> tuple[list[tuple[float, int]], int, int]:
    """(per surface change `replay_turn` on the fused probabilities, false turns, reaches
    recognised before the grasp) of one recorded episode. A false turn: over the whole
    episode, open loop (the log's task state, no anticipation, no held-block override), the
    policy's target changes to a surface other than that of the next reach the worker starts.
    """
    fused = fused_probs(frames, cue)
    t = log["t"]
    idx = np.searchsorted(t, frames["t"] - 1e-9)
    probs = np.array(log["probs"], copy=True)
    for j, k in enumerate(idx):
        end = idx[j + 1] if j + 1 < len(idx) else len(t)
        probs[k:end] = fused[j]
    log.arrays["probs"] = probs
    turns = replay_turn(log, policy)
    graph = container_task()
    ti = log["true_intention"].astype(int)
    pol = CollaborationPolicy(graph, policy.with_changes({"anticipate": False}))
    false = 0
    for j, k in enumerate(idx):
        d = pol.step_proba(fused[j], graph.state(int(frames["state"][j])))
        if d.changed and d.target is not None:
            nxt = ti[k:][ti[k:] > 0]
            if nxt.size and surface_of_block(int(nxt[0])) != d.target.surface:
                false += 1
    recognised = 0
    for c in surface_changes(log):
        if not np.isfinite(c.grasp):
            continue
        sel = (frames["t"] >= c.reach_start) & (frames["t"] <= c.reach_start + c.grasp)
        if np.any(np.argmax(fused[sel], axis=1) == c.block):
            recognised += 1
    return turns, false, recognised


def _cue_replay(folders: list[Path], extra: list[str]) -> None:
    """The sweep the cue's settings were chosen on (module docstring, ``--cue-replay``)."""
    data = []
    for f in folders:
        npz = f.parent / f"cue_{f.name.rsplit('_', 1)[1]}.npz"
        if (f / "episode.json").exists() and npz.exists():
            with np.load(npz) as z:
                data.append((EpisodeLog.load(f), {k: z[k] for k in z.files}))
    policy = Scenario.preset("table1").policy
    base = ReachCueConfig()
    variants: list[dict[str, Any]] = [{"enabled": False}, {}]
    variants += [{"gain": g} for g in (4.0, 12.0, 16.0)]
    variants += [{"cos0": c} for c in (0.7, 0.9)]
    variants += [{"speed_min": v, "speed_full": f} for v, f in ((0.2, 0.5), (0.3, 0.8))]
    variants += [{"window": w} for w in (0.1, 0.3)]
    variants += [{"decay": d} for d in (0.0, 0.7)]
    if extra:
        variants = [json.loads(x) for x in extra]
    for v in variants:
        v = dict(v)
        pol = policy.with_changes(v.pop("policy", {}))
        cfg = base.with_changes(v)
        turns, false, rec, n = [], 0, 0, 0
        for log, frames in data:
            tr, fa, rc = replay_cue(log, frames, cfg, pol)
            turns += tr
            false += fa
            rec += rc
            n += sum(1 for c in surface_changes(log) if np.isfinite(c.grasp))
        res = np.array(turns)
        print(
            f"{v} {pol.display_threshold}: changes={len(res)} turn {res[:, 0].mean():.3f} s, "
            f"wrong in reach "
            f"{int(res[:, 1].sum())}, false turns {false}, first-of-surface recognised {rec}/{n}",
            flush=True,
        )


def _run(args: tuple[Scenario, int, str]) -> str:
    scenario, seed, folder = args
    path = Path(folder)
    if not (path / "episode.json").exists():
        run_episode(scenario=scenario, seed=seed).save(path)
    return folder


def _table1_rows(path: Path, workers: list[int]) -> dict[str, dict[int, dict[str, float]]]:
    """system -> worker -> record of the random-layout ("population") episodes of a Table I
    episodes.csv."""
    out: dict[str, dict[int, dict[str, float]]] = {}
    with path.open(encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if row["population"] != "population" or int(row["worker"]) not in workers:
                continue
            rec = {
                k: float(row[k] == "True") if k == "completed" else float(row[k])
                for k in _RECORD_KEYS
            }
            out.setdefault(row["system"], {})[int(row["worker"])] = rec
    return out


def _ablation_rows(path: Path, workers: list[int]) -> dict[str, dict[int, dict[str, float]]]:
    """row -> worker -> record of an ablation study's episodes.csv (`proact study ablation`
    of the same population and build for the rows this build does not change)."""
    out: dict[str, dict[int, dict[str, float]]] = {}
    with path.open(encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if int(row["worker"]) not in workers:
                continue
            rec = {
                k: float(row[k] == "True") if k == "completed" else float(row[k])
                for k in _RECORD_KEYS
            }
            out.setdefault(row["row"], {})[int(row["worker"])] = rec
    return out


def _mean(x: list[float]) -> float:
    a = np.asarray(x, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def analyse(
    records: dict[str, dict[int, dict[str, float]]],
    changes: dict[str, list[SurfaceChange]],
) -> dict[str, Any]:
    """The summary (module docstring) of per-row, per-worker records and surface changes."""
    rows = list(records)
    workers = sorted(
        w
        for w in set.intersection(*(set(records[r]) for r in rows))
        if all(records[r][w]["completed"] and np.isfinite(records[r][w]["task_time"]) for r in rows)
    )
    rng = np.random.default_rng(12345)
    out: dict[str, Any] = {"paired_workers": workers, "rows": {}}
    for r in rows:
        recs = [records[r][w] for w in workers]
        eps = list(records[r].values())
        reaches = sum(e["reaches"] for e in eps)
        row: dict[str, Any] = {
            "episodes": len(eps),
            "completed": int(sum(e["completed"] for e in eps)),
            "task": _mean([e["task_time"] for e in recs]),
            "wait": _mean([e["worker_wait_time"] for e in recs]),
            # the baseline runs no intention stage of its own: no recall, no lead
            "recall": (
                sum(e["reaches_recognised"] for e in eps) / reaches
                if reaches and r != "baseline"
                else None
            ),
            "lead": _mean([e["lead_time_mean"] for e in eps]) if r != "baseline" else None,
            "false_alerts": _mean([e["alerts_false"] for e in eps]),
            "contacts": int(sum(e["contacts_avoided"] for e in eps)),
        }
        if "baseline" in records and r != "baseline":
            pair = np.array(
                [[records["baseline"][w]["task_time"], records[r][w]["task_time"]] for w in workers]
            )
            row["reduction_vs_baseline"] = paired_bootstrap(paired_reduction, pair, rng)
        ch = [c for c in changes.get(r, []) if not c.first]
        if ch:
            turns = [c for c in ch if not c.already]
            row["changes"] = {
                "n": len(ch),
                "already": _mean([float(c.already) for c in ch]),
                "turn": _mean([c.turn for c in turns]),
                "ready": _mean([c.ready for c in ch]),
                "grasp": _mean([c.grasp for c in ch]),
                "wait": _mean([c.wait for c in ch]),
                "wait_when_turning": _mean([c.wait for c in turns]),
                "wrong": int(sum(c.wrong for c in ch)),
            }
        out["rows"][r] = row
    trio = ["no_network", "proactive", "oracle"]
    if all(r in records for r in trio):
        for key, name in (("task_time", "share_task"), ("worker_wait_time", "share_wait")):
            arr = np.array([[records[r][w][key] for r in trio] for w in workers])
            out[name] = {
                **paired_bootstrap(network_share, arr.reshape(len(workers), 3), rng),
                "means": [float(arr[:, j].mean()) for j in range(3)] if workers else [],
            }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=8)
    ap.add_argument("--population", default="tuning")
    ap.add_argument("--rows", default="no_network,proactive,oracle")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--table1", type=Path, help="Table I episodes.csv for rows not in --out")
    ap.add_argument("--ablation", type=Path, help="ablation episodes.csv for rows not in --out")
    ap.add_argument("--analyse", action="store_true", help="only read the logs in --out")
    ap.add_argument("--replay", action="store_true", help="replay turn bars on proactive logs")
    ap.add_argument("--record", action="store_true", help="record the intention stage's inputs")
    ap.add_argument("--cue-replay", action="store_true", help="replay reach-cue settings")
    ap.add_argument("--variant", action="append", default=[], help="cue settings (JSON)")
    a = ap.parse_args()
    rows = tuple(a.rows.split(","))
    design = AblationDesign(workers=a.workers, population=a.population, rows=rows)
    todo = [
        (j.scenario, j.seed, str(a.out / f"{j.tags.row}_{j.tags.worker:03d}"))
        for j in jobs(design, Scenario.preset("table1"))
    ]
    if a.replay:
        _replay([Path(f) for _, _, f in todo if Path(f).name.startswith("proactive_")])
        return
    proactive = [j for j in todo if Path(j[2]).name.startswith("proactive_")]
    if a.record:
        with ProcessPoolExecutor(a.jobs) as ex:
            for folder in ex.map(_record, proactive):
                print("recorded", folder, flush=True)
        return
    if a.cue_replay:
        _cue_replay([Path(f) for _, _, f in proactive], a.variant)
        return
    if not a.analyse:
        with ProcessPoolExecutor(a.jobs) as ex:
            for folder in ex.map(_run, todo):
                print("done", folder, flush=True)
    records: dict[str, dict[int, dict[str, float]]] = {}
    changes: dict[str, list[SurfaceChange]] = {}
    for _, _, folder in todo:
        path = Path(folder)
        if not (path / "episode.json").exists():
            continue
        row, worker = path.name.rsplit("_", 1)
        log = EpisodeLog.load(path)
        s = summarize(log)
        records.setdefault(row, {})[int(worker)] = {k: float(s[k]) for k in _RECORD_KEYS}
        changes.setdefault(row, []).extend(surface_changes(log))
    if a.table1 is not None:
        for system, recs in _table1_rows(a.table1, list(range(a.workers))).items():
            if system in rows:  # fills the workers the logs do not hold
                for w, rec in recs.items():
                    records.setdefault(system, {}).setdefault(w, rec)
    if a.ablation is not None:
        for name, recs in _ablation_rows(a.ablation, list(range(a.workers))).items():
            if name in rows:
                for w, rec in recs.items():
                    records.setdefault(name, {}).setdefault(w, rec)
    print(json.dumps(analyse(records, changes), indent=1, default=float))


if __name__ == "__main__":
    main()
