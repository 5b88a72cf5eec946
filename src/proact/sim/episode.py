"""`run_episode(*, scenario, seed) -> EpisodeLog`: one co-assembly episode, fully logged.

`run_episode` = `proact.sim.build.build_episode(scenario, rng)` + `run(episode)`, the loop.
Per control tick k (time k * `scenario.rates.control_dt`, set by `proact.sim.rollout`):

1. the world's clock is set, the worker sees the scene (`World.view`) and steps; its events
   act on the world through `World.apply` (grasp, insert: accepted only when physically
   possible, see `World.insert`);
2. the sensor receives the worker's true keypoints and the accepted insertions / commands;
   the worker's true intention goes to the truth channel (read by an oracle system only);
3. the system ticks (read -> perceive -> ... -> filter -> command) and commands the robot,
   which the world integrates at the physics step;
4. the recorder logs the state at the start of the tick and what the system did in it
   (`proact.sim.recorder.LOG_FIELDS`).

The episode ends when every task block is inserted (`completed`) or at `scenario.time_limit`
(`completed = False`, the result is 'incomplete'). The same scenario and seed give the same
log, bit for bit.

`EpisodeLog` holds plain arrays (one row per tick) and records; `save(folder)` writes
`episode.npz` and `episode.json`, `EpisodeLog.load(folder)` reads them back.
"""

from __future__ import annotations

import json
import time
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.container import N_BLOCKS
from proact.control.failsafe import FailSafeMode
from proact.errors import ProactError
from proact.human.body import KEYPOINTS, PARTS, BodyModel
from proact.layout import WORKER_VIEWPOINT
from proact.planning.replan import Replanner
from proact.sim.build import Episode, build_episode
from proact.sim.recorder import ARRAY_FIELDS, EpisodeRecorder, estimate_parts, insertion_counts
from proact.sim.rollout import rollout
from proact.sim.scenario import Scenario
from proact.sim.system import FILTER_STATUSES, N_CLASSES, System

__all__ = [
    "ARRAY_FIELDS",
    "EpisodeLog",
    "LogError",
    "degraded_counts",
    "object_counts",
    "planner_counts",
    "run",
    "run_episode",
]

FloatArray = NDArray[np.float64]


class LogError(ProactError, ValueError):
    """An episode log folder is missing files or is malformed."""


# Log fields added after the first log format, with their per-tick shapes: a log saved before
# them loads with NaN there (the report shows "no estimate") instead of being refused.
_ADDED_LATER: dict[str, tuple[int, ...]] = {"estimate_axes": (8, 2, 3), "estimate_bound": (8,)}


@dataclass
class EpisodeLog:
    """Everything needed to replay and plot one episode (see `ARRAY_FIELDS`)."""

    arrays: dict[str, NDArray[Any]]
    events: list[dict[str, Any]]
    meta: dict[str, Any]
    wall_time: float = field(default=float("nan"), compare=False)  # [s] not part of the result
    # wall-clock measurements (e.g. "planner_solve_times" [s]): not part of the result either
    timing: dict[str, list[float]] = field(default_factory=dict, compare=False)
    # what the robot observed of the worker (`proact.memory.TrialObservation.to_dict`; empty
    # for a log saved before it existed): what its memory of the worker learns from; kept out
    # of the meta, so that the fingerprints of tests/data/identity stay as they were
    observation: dict[str, Any] = field(default_factory=dict, compare=False)

    def __getitem__(self, key: str) -> NDArray[Any]:
        return self.arrays[key]

    @property
    def completed(self) -> bool:
        return bool(self.meta["completed"])

    @property
    def duration(self) -> float:
        """[s] simulated time covered by the log."""
        return float(self.meta["t_end"])

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(folder / "episode.npz", **self.arrays)  # type: ignore[arg-type]
        doc = {
            "meta": self.meta,
            "events": self.events,
            "wall_time": self.wall_time,
            "timing": self.timing,
            "observation": self.observation,
        }
        (folder / "episode.json").write_text(json.dumps(doc, indent=1), encoding="utf-8")
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> EpisodeLog:
        folder = Path(folder)
        npz, js = folder / "episode.npz", folder / "episode.json"
        for f in (npz, js):
            if not f.is_file():
                raise LogError(f"{folder}: not an episode log ({f.name} missing)")
        try:
            doc = json.loads(js.read_text(encoding="utf-8"))
            with np.load(npz) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            # a truncated or overwritten episode.npz (BadZipFile, EOFError), bad JSON, ...
            raise LogError(
                f"{folder}: cannot read the episode log ({type(exc).__name__}: {exc})"
            ) from None
        n = len(arrays["t"]) if "t" in arrays else 0
        for name, shape in _ADDED_LATER.items():  # logs saved before these fields existed
            if name not in arrays:
                arrays[name] = np.full((n, *shape), np.nan)
        missing = [k for k in ARRAY_FIELDS if k not in arrays]
        if missing or "meta" not in doc or "events" not in doc:
            raise LogError(f"{folder}: episode log lacks {missing or ['meta/events']}")
        return cls(
            arrays,
            list(doc["events"]),
            dict(doc["meta"]),
            float(doc.get("wall_time", "nan")),
            dict(doc.get("timing", {})),
            dict(doc.get("observation", {})),
        )


# ---------------------------------------------------------------------- the episode
def run_episode(
    *,
    scenario: Scenario,
    seed: int,
    progress: Callable[[float, int, int], None] | None = None,
) -> EpisodeLog:
    """Simulate one episode; `progress(t, n_inserted, n_task_blocks)` is called once a second."""
    wall0 = time.perf_counter()
    episode = build_episode(scenario, np.random.default_rng(seed))
    log = run(episode, seed=seed, progress=progress)
    log.wall_time = time.perf_counter() - wall0
    return log


def run(
    episode: Episode,
    *,
    seed: int,
    progress: Callable[[float, int, int], None] | None = None,
) -> EpisodeLog:
    """Run the loop on a built `episode` (module docstring); `seed` is recorded in the meta."""
    wall0 = time.perf_counter()
    scenario, world, system = episode.scenario, episode.world, episode.system
    dt = scenario.rates.control_dt
    untracked = _LoggedTruth(scenario.rates.intention_every)
    recorder = EpisodeRecorder()
    phases: list[str] = []
    events: list[dict[str, Any]] = []
    alert = False
    scripted = scenario.worker.model in ("scripted", "recorded")
    end_reason = "time limit"
    n_steps = int(np.ceil(scenario.time_limit / dt - 1e-9))
    next_report = 0.0
    for tick in rollout(world, episode.worker, dt, range(n_steps)):
        t, view, step, applied = tick.t, tick.view, tick.step, tick.applied
        events.extend(applied.records)
        episode.sensor.observe(
            t, step.keypoints, view.block_positions, applied.inserted, applied.commands
        )
        episode.truth.intention = step.intention
        robot_caps = world.robot_capsules
        q, dq = world.arm.q.copy(), world.arm.dq.copy()
        facing = world.facing_surface()
        settled = world.settled
        info = system.tick(episode.robot, episode.sensor)
        if info.alert and not alert:
            events.append(
                {"t": t, "kind": "alert", "block": step.intention or None, "surface": None}
            )
        alert = info.alert
        if step.phase not in phases:
            phases.append(step.phase)
        est_axes, est_bound = estimate_parts(system.estimate)
        recorder.record(
            {
                "t": t,
                "q": q,
                "dq": dq,
                "u_nominal": info.u_nominal,
                "u": info.u,
                "keypoints": step.keypoints,
                "robot_capsules": np.stack([robot_caps.a, robot_caps.b], axis=1),
                "phi": info.phi,
                "filter_status": info.filter_status,
                "filter_modified": info.filter_modified,
                "probs": untracked.update(tick.k, step.intention, info.probs),
                "true_intention": step.intention,
                "goal_surface": info.goal_surface,
                "facing_surface": facing or 0,
                "settled": settled,
                "alert": info.alert,
                "phase": phases.index(step.phase),
                "n_inserted": len(world.inserted),
                "estimate_lost": info.estimate_lost,
                "failsafe": info.failsafe,
                "filter_hazards": info.n_hazard,
                "n_people": info.n_people,
                "estimate_axes": est_axes,
                "estimate_bound": est_bound,
                "n_tracked": info.n_tracked,
            }
        )
        if progress is not None and t >= next_report:
            progress(t, len(world.inserted), len(scenario.blocks))
            next_report += 1.0
        if world.complete:
            end_reason = "task complete"
            break
        if step.done and scripted:
            end_reason = "worker done"
            break
    body = BodyModel()
    robot_r = np.array([s.radius for s in world.robot.capsule_specs])
    arrays = recorder.arrays(body, robot_r)
    spec = episode.spec
    meta: dict[str, Any] = {
        "scenario": scenario.model_dump(mode="json"),
        "seed": int(seed),
        "system": scenario.system,
        "controller": scenario.safety.controller,
        "completed": bool(world.complete),
        "t_end": float(len(recorder) * dt),
        "control_dt": dt,
        "physics_dt": scenario.rates.physics_dt,
        "task_blocks": list(scenario.blocks),
        "n_blocks": N_BLOCKS,
        "blocks_home": world.blocks_home.tolist(),
        "parts": list(PARTS),
        "keypoint_names": list(KEYPOINTS),
        "avoided_parts": list(spec.avoided_parts),
        "allowed_parts": list(spec.allowed_parts),
        "d_min": {p: spec.d_min(p) for p in PARTS},
        "phases": phases,
        "filter_statuses": list(FILTER_STATUSES),
        "robot_capsule_names": list(world.robot.capsule_names),
        "robot_capsule_radii": [float(s.radius) for s in world.robot.capsule_specs],
        "body_radii": [body.radius(p) for p in PARTS],
        "worker_viewpoint": WORKER_VIEWPOINT.tolist(),
        "end_reason": end_reason,
        "presentation_backoff": float(system.backoff),  # [m] leaning-worker adaptation
        "failsafe_modes": [m.name.lower() for m in FailSafeMode],
        "degraded": degraded_counts(arrays, system),
        "objects": object_counts(episode),
        "planner": planner_counts(system),
    }
    timing = {}
    if isinstance(system.planner, Replanner):
        timing["planner_solve_times"] = [float(x) for x in system.planner.stats.solve_times]
    observation = system.observation().to_dict()
    return EpisodeLog(arrays, events, meta, time.perf_counter() - wall0, timing, observation)


def planner_counts(system: System) -> dict[str, Any]:
    """The planner's deterministic statistics (`proact.planning.ReplanStats` without its wall
    times): requests, adopted plans, failures, infeasible goals, solves per result status,
    CFS iterations per solve, replanning triggers; `kind` "none" for a planner without them
    (the interpolating planner)."""
    if not isinstance(system.planner, Replanner):
        return {"kind": "none"}
    st = system.planner.stats
    return {
        "kind": "cfs",
        "requests": st.requests,
        "plans": st.plans,
        "failures": st.failures,
        "infeasible_goals": st.infeasible_goals,
        "statuses": dict(sorted(st.statuses.items())),
        "iterations": list(st.iterations),
        "triggers": dict(sorted(st.triggers.items())),
    }


def degraded_counts(arrays: dict[str, NDArray[Any]], system: System) -> dict[str, int]:
    """Ticks spent in each degraded mode (from the log's arrays) and the fail-safe's takeovers:
    the worker lost after a first sighting, never seen, each fail-safe mode but normal, the
    safety filter's braking on no estimate, infeasible and degenerate ticks, ticks with hazard
    rows (and the rows), ticks with more than one person in the estimate."""
    fs = arrays["failsafe"]
    status = arrays["filter_status"]
    unseen = fs == int(FailSafeMode.UNSEEN)
    out = {
        "lost_ticks": int((arrays["estimate_lost"] & ~unseen).sum()),
        "unseen_ticks": int(unseen.sum()),
        "failsafe_takeovers": system.failsafe.retreats if system.failsafe is not None else 0,
    }
    for m in (FailSafeMode.RETREAT, FailSafeMode.HOLD, FailSafeMode.CONFIRM):
        out[f"failsafe_{m.name.lower()}_ticks"] = int((fs == int(m)).sum())
    for name in ("no_human", "infeasible", "degenerate"):
        out[f"filter_{name}_ticks"] = int((status == FILTER_STATUSES.index(name)).sum())
    out["filter_hazard_ticks"] = int((arrays["filter_hazards"] > 0).sum())
    out["filter_hazard_rows"] = int(arrays["filter_hazards"].sum())
    out["several_people_ticks"] = int((arrays["n_people"] > 1).sum())
    return out


def object_counts(episode: Episode) -> dict[str, Any]:
    """The object pipeline's record of an episode: `kind` (perceived / exact), the insertion
    detector's and the progress tracker's hits and faults (`insertion_counts`) and, with
    perceived objects, the detector frames, block-frames hidden by a hand, and the object
    map's removals / arrivals of blocks and the reports it took back (`retracted_table`: the
    block seen back on the table; `retracted_hand`: found in a hand by the in-hand test)."""
    system, camera = episode.system, episode.sensor.camera
    graph = system.progress.graph
    done = system.progress.state.done
    tracked = [b for b in range(1, N_BLOCKS + 1) if graph.resolve(b) in done]
    truth = None if camera is None else [r.true_event for r in camera.reports]
    out: dict[str, Any] = {"kind": "exact" if camera is None else "perceived"}
    pending = () if camera is None else camera.pending_true()
    out |= insertion_counts(
        episode.world.inserted, truth, system.insert_log, system.retracted, tracked, pending
    )
    if camera is not None:
        out["frames"] = camera.n_frames
        out["hidden_by_hand"] = camera.n_hidden
    if system.objects is not None:
        out["map_removals"] = system.objects.removals
        out["map_arrivals"] = system.objects.arrivals
        out["retracted_table"] = sum(1 for *_, why in system.retractions if why == "table")
        out["retracted_hand"] = sum(1 for *_, why in system.retractions if why == "hand")
    return out


class _LoggedTruth:
    """The `probs` column of a system that predicts nothing (the baseline, the scripted robot).

    Such a system has no intention stage, so the log records, as it always has for these
    systems, the true intention as a one-hot distribution sampled at the intention rate
    (every `every` ticks, held in between). Only the log sees it, never the system.
    """

    def __init__(self, every: int) -> None:
        self.every = every
        self._probs: FloatArray = np.eye(N_CLASSES)[0]

    def update(self, k: int, true_intention: int, probs: FloatArray | None) -> FloatArray:
        """The probabilities to log at tick `k`: the system's, else the sampled truth."""
        if probs is not None:
            return probs
        if k % self.every == 0:
            self._probs = np.eye(N_CLASSES)[true_intention]
        return self._probs
