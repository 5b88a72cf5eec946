"""`run_episode(*, scenario, seed) -> EpisodeLog`: one co-assembly episode, fully logged.

Per control tick (period `scenario.rates.control_dt`):

1. the worker sees the scene (`World.view`) and steps; its events act on the world
   (grasp, insert: accepted only when physically possible, see `World.insert`);
2. the sensor receives the worker's true keypoints and the accepted insertions / commands;
3. the system ticks (perception -> ... -> safety filter) and commands the robot, which the
   world integrates at the physics step;
4. the log records the state at the start of the tick and what the system did in it.

The episode ends when every task block is inserted (`completed`) or at `scenario.time_limit`
(`completed = False`, the result is 'incomplete'). The same scenario and seed give the same
log, bit for bit.

`EpisodeLog` holds plain arrays (one row per tick) and records; `save(folder)` writes
`episode.npz` and `episode.json`, `EpisodeLog.load(folder)` reads them back.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.container import N_BLOCKS, ContainerModel
from proact.control import build_filter
from proact.errors import ProactError, ScenarioError
from proact.human.body import KEYPOINTS, PARTS, BodyModel
from proact.human.population import sample_population
from proact.human.recorded import read_recording
from proact.human.safety_spec import SafetySpec
from proact.human.scene import Worker
from proact.human.worker import ScriptedWorker, SimulatedWorker, WorkerParams
from proact.intention.model import IntentionClassifier, OnlineIntentionPredictor
from proact.intention.train_default import load_default
from proact.perception.sources import SimulatedSensor
from proact.planning import CFSPlanner, GoalSolver, Replanner
from proact.sim.baseline import (
    BaselineDecider,
    Decider,
    OracleDecider,
    ProactiveDecider,
    ScriptedDecider,
)
from proact.sim.distances import body_segments_batch, part_distances_batch
from proact.sim.interpolate import InterpolationPlanner
from proact.sim.rollout import rollout
from proact.sim.scenario import SCENE_WORKER_DEFAULTS, Scenario, WorkerConfig
from proact.sim.system import (
    FILTER_STATUSES,
    ExactPerception,
    FilteredPerception,
    IntentionLike,
    ModelIntention,
    PerceptionLike,
    PlannerLike,
    SimRobot,
    SimSensor,
    System,
    TrueIntention,
)
from proact.sim.world import WORKER_VIEWPOINT, World, robot_with_container
from proact.task import ProgressTracker, TaskGraph, container_task

__all__ = ["ARRAY_FIELDS", "EpisodeLog", "LogError", "run_episode"]

FloatArray = NDArray[np.float64]

ARRAY_FIELDS: tuple[str, ...] = (
    "t",  # (N,) [s] time at the start of each tick
    "q",  # (N, dof) [rad]
    "dq",  # (N, dof) [rad/s]
    "u_nominal",  # (N, dof) [rad/s^2] PD output
    "u",  # (N, dof) [rad/s^2] after the safety filter
    "keypoints",  # (N, 9, 3) [m] the worker's true keypoints
    "robot_capsules",  # (N, n_caps, 2, 3) [m] robot capsule axis end points (a, b)
    "part_distance",  # (N, 8) [m] min robot distance to each part in PARTS (NaN: absent)
    "phi",  # (N,) [m^2] safety index reported by the filter (NaN: none)
    "filter_status",  # (N,) int, index in meta['filter_statuses']
    "filter_modified",  # (N,) bool
    "probs",  # (N, 13) intention probabilities held by the system
    "true_intention",  # (N,) int, 0 other, i reaching block i
    "goal_surface",  # (N,) int, surface the robot is heading to / showing (0: none)
    "facing_surface",  # (N,) int, surface facing the worker (0: none)
    "settled",  # (N,) bool, the container is still
    "alert",  # (N,) bool
    "phase",  # (N,) int, index in meta['phases']
    "n_inserted",  # (N,) int
)


class LogError(ProactError, ValueError):
    """An episode log folder is missing files or is malformed."""


@dataclass
class EpisodeLog:
    """Everything needed to replay and plot one episode (see `ARRAY_FIELDS`)."""

    arrays: dict[str, NDArray[Any]]
    events: list[dict[str, Any]]
    meta: dict[str, Any]
    wall_time: float = field(default=float("nan"), compare=False)  # [s] not part of the result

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
        doc = {"meta": self.meta, "events": self.events, "wall_time": self.wall_time}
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
        except (OSError, ValueError) as exc:
            raise LogError(f"{folder}: cannot read the episode log ({exc})") from None
        missing = [k for k in ARRAY_FIELDS if k not in arrays]
        if missing or "meta" not in doc or "events" not in doc:
            raise LogError(f"{folder}: episode log lacks {missing or ['meta/events']}")
        return cls(
            arrays, list(doc["events"]), dict(doc["meta"]), float(doc.get("wall_time", "nan"))
        )


# ---------------------------------------------------------------------- building blocks
def _spec(scenario: Scenario, handedness: str) -> SafetySpec:
    """The paper's specification for the worker's hand, with the scenario's d_min."""
    spec = SafetySpec.default(handedness)
    d = scenario.safety.d_min
    rules = {p: r.model_copy(update={"d_min": d}) if r.avoid else r for p, r in spec.rules.items()}
    return spec.model_copy(update={"rules": rules})


@lru_cache(maxsize=8)
def _classifier(path: Path | None) -> IntentionClassifier:
    """The intention classifier at `path`, or the shipped default (read once per process)."""
    try:
        return load_default() if path is None else IntentionClassifier.load(path)
    except ProactError as exc:
        raise ScenarioError(f"intention_model: {exc}") from None


def _decider(scenario: Scenario, graph: TaskGraph) -> Decider:
    if scenario.system == "baseline":
        return BaselineDecider()
    if scenario.system == "oracle":
        return OracleDecider(graph, scenario.policy)
    if scenario.system == "scripted":
        return ScriptedDecider(
            list(scenario.robot_script), scenario.robot_script_period, scenario.rates.control_dt
        )
    return ProactiveDecider(graph, scenario.policy)


def worker_params(cfg: WorkerConfig) -> WorkerParams:
    """The simulated worker's parameters for `cfg` (model `default` or `population`).

    The model's values (defaults, or the population member's), then `SCENE_WORKER_DEFAULTS`,
    then the keys the scenario gives under `params`.
    """
    if cfg.model == "population":
        rng = np.random.default_rng(cfg.population_seed)
        pop = sample_population(cfg.population_size, rng, disturbances=cfg.disturbances)
        base = pop[cfg.index]
    else:
        base = WorkerParams()
    return WorkerParams.model_validate(base.model_dump() | SCENE_WORKER_DEFAULTS | cfg.params)


def _handedness(scenario: Scenario) -> str:
    wc = scenario.worker
    if wc.model in ("scripted", "recorded"):
        return "right"
    return worker_params(wc).handedness


def build_worker(scenario: Scenario) -> tuple[Worker, str]:
    """The scenario's worker and its handedness."""
    wc = scenario.worker
    if wc.model in ("scripted", "recorded"):
        assert wc.file is not None
        dt = 1.0 / wc.placement.fps
        try:
            if wc.model == "recorded":
                keypoints = read_recording(wc.file).to_world(wc.placement)
                return ScriptedWorker(keypoints, dt), "right"
            return ScriptedWorker.from_file(str(wc.file), dt), "right"
        except (OSError, ValueError) as exc:
            raise ScenarioError(f"worker file {wc.file}: {exc}") from None
    params = worker_params(wc)
    if scenario.system == "baseline":
        return SimulatedWorker(params, "baseline"), params.handedness
    return SimulatedWorker(params, "proactive"), params.handedness


def build_system(
    scenario: Scenario, world: World, goals: GoalSolver, handedness: str
) -> tuple[System, list[str]]:
    """The robot side for the scenario's system and safety controller; also the stand-ins used."""
    standins: list[str] = []
    graph = container_task()
    spec = _spec(scenario, handedness)
    pc = scenario.planning
    planner: PlannerLike
    if pc.planner == "cfs":
        planner = Replanner(CFSPlanner(world.robot, pc.cfs), spec, pc.replan)
    else:
        planner = InterpolationPlanner(world.robot)
    perception: PerceptionLike
    if scenario.perception.kind == "simulated":
        perception = FilteredPerception(scenario.perception.filter)
    else:
        perception = ExactPerception()
    intention: IntentionLike
    if scenario.system == "proactive":
        intention = ModelIntention(OnlineIntentionPredictor(_classifier(scenario.intention_model)))
    else:  # the baseline ignores it, the oracle reads the truth itself
        intention = TrueIntention()
    system = System(
        robot_model=world.robot,
        decider=_decider(scenario, graph),
        spec=spec,
        control_dt=scenario.rates.control_dt,
        perception_every=scenario.rates.perception_every,
        intention_every=scenario.rates.intention_every,
        task_blocks=frozenset(scenario.blocks),
        goals=goals,
        planner=planner,
        perception=perception,
        intention=intention,
        plan_with_bounds=pc.plan_with_bounds,
        safety=build_filter(scenario.safety, world.robot, spec),
        progress=ProgressTracker(graph),
    )
    return system, standins


# ---------------------------------------------------------------------- the episode
def run_episode(
    *,
    scenario: Scenario,
    seed: int,
    progress: Callable[[float, int, int], None] | None = None,
) -> EpisodeLog:
    """Simulate one episode; `progress(t, n_inserted, n_task_blocks)` is called once a second."""
    wall0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    worker_rng, perception_rng = rng.spawn(2)
    rates = scenario.rates
    dt = rates.control_dt
    handedness = _handedness(scenario)
    goals = GoalSolver(
        robot_with_container(),
        ContainerModel(),
        scenario.planning.goals,
        _spec(scenario, handedness),
    )
    world = World.create(
        layout=scenario.layout,
        q0=goals.home().q,
        task_blocks=frozenset(scenario.blocks),
        settle_time=scenario.settle_time,
    )
    worker, _ = build_worker(scenario)
    system, standins = build_system(scenario, world, goals, handedness)
    robot = SimRobot(world, dt, rates.substeps)
    sensor = SimSensor(
        SimulatedSensor(scenario.perception.sensor, perception_rng)
        if scenario.perception.kind == "simulated"
        else None
    )
    spec = system.spec
    body = BodyModel()

    phases: list[str] = []
    phase_index: dict[str, int] = {}
    rows: dict[str, list[Any]] = {k: [] for k in ARRAY_FIELDS if k != "part_distance"}
    events: list[dict[str, Any]] = []
    step = worker.reset(worker_rng)
    scripted = scenario.worker.model in ("scripted", "recorded")
    end_reason = "time limit"
    n_steps = int(np.ceil(scenario.time_limit / dt - 1e-9))
    next_report = 0.0
    for tick in rollout(world, worker, dt, range(n_steps)):
        t, view, step, applied = tick.t, tick.view, tick.step, tick.applied
        events.extend(applied.records)
        sensor.observe(t, step.keypoints, view.block_positions, applied.inserted, applied.commands)
        robot_caps = world.robot_capsules
        q, dq = world.arm.q.copy(), world.arm.dq.copy()
        facing = world.facing_surface()
        settled = world.settled
        info = system.tick(robot, sensor, true_intention=step.intention)
        if info.alert and not (rows["alert"] and rows["alert"][-1]):
            events.append(
                {"t": t, "kind": "alert", "block": step.intention or None, "surface": None}
            )
        if step.phase not in phase_index:
            phase_index[step.phase] = len(phases)
            phases.append(step.phase)
        rows["t"].append(t)
        rows["q"].append(q)
        rows["dq"].append(dq)
        rows["u_nominal"].append(info.u_nominal)
        rows["u"].append(info.u)
        rows["keypoints"].append(step.keypoints)
        rows["robot_capsules"].append(np.stack([robot_caps.a, robot_caps.b], axis=1))
        rows["phi"].append(info.phi)
        rows["filter_status"].append(info.filter_status)
        rows["filter_modified"].append(info.filter_modified)
        rows["probs"].append(info.probs)
        rows["true_intention"].append(step.intention)
        rows["goal_surface"].append(info.goal_surface)
        rows["facing_surface"].append(facing or 0)
        rows["settled"].append(settled)
        rows["alert"].append(info.alert)
        rows["phase"].append(phase_index[step.phase])
        rows["n_inserted"].append(len(world.inserted))
        if progress is not None and t >= next_report:
            progress(t, len(world.inserted), len(scenario.blocks))
            next_report += 1.0
        if world.complete:
            end_reason = "task complete"
            break
        if step.done and scripted:
            end_reason = "worker done"
            break
    t_end = (len(rows["t"])) * dt
    arrays: dict[str, NDArray[Any]] = {
        "t": np.asarray(rows["t"], dtype=np.float64),
        "q": np.asarray(rows["q"]),
        "dq": np.asarray(rows["dq"]),
        "u_nominal": np.asarray(rows["u_nominal"]),
        "u": np.asarray(rows["u"]),
        "keypoints": np.asarray(rows["keypoints"]),
        "robot_capsules": np.asarray(rows["robot_capsules"]),
        "phi": np.asarray(rows["phi"], dtype=np.float64),
        "filter_status": np.asarray(rows["filter_status"], dtype=np.int8),
        "filter_modified": np.asarray(rows["filter_modified"], dtype=bool),
        "probs": np.asarray(rows["probs"], dtype=np.float64),
        "true_intention": np.asarray(rows["true_intention"], dtype=np.int16),
        "goal_surface": np.asarray(rows["goal_surface"], dtype=np.int8),
        "facing_surface": np.asarray(rows["facing_surface"], dtype=np.int8),
        "settled": np.asarray(rows["settled"], dtype=bool),
        "alert": np.asarray(rows["alert"], dtype=bool),
        "phase": np.asarray(rows["phase"], dtype=np.int16),
        "n_inserted": np.asarray(rows["n_inserted"], dtype=np.int16),
    }
    seg_a, seg_b, seg_r = body_segments_batch(body, arrays["keypoints"])
    robot_r = np.array([s.radius for s in world.robot.capsule_specs])
    arrays["part_distance"] = part_distances_batch(
        arrays["robot_capsules"], robot_r, seg_a, seg_b, seg_r
    )
    meta: dict[str, Any] = {
        "scenario": scenario.model_dump(mode="json"),
        "seed": int(seed),
        "system": scenario.system,
        "controller": scenario.safety.controller,
        "completed": bool(world.complete),
        "t_end": float(t_end),
        "control_dt": dt,
        "physics_dt": rates.physics_dt,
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
        "standins": sorted(standins),
        "end_reason": end_reason,
        "presentation_backoff": float(system.backoff),  # [m] leaning-worker adaptation
    }
    return EpisodeLog(arrays, events, meta, time.perf_counter() - wall0)
