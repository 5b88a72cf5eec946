"""Building one episode from its scenario: the world, the worker, the system and its stages.

`build_episode(scenario, rng)` returns the `Episode`'s parts, ready for tick 0 (the worker
reset); `proact.sim.episode.run_episode` builds one and runs the loop on it. The random
streams are split here once: the worker's, the simulated keypoint sensor's and the object
camera's (``rng.spawn(3)``; the first two are the streams ``rng.spawn(2)`` gave before the
object camera existed).

The builders, each usable alone:

- `worker_params(cfg)`, `build_worker(scenario)`: the simulated (or scripted, recorded) worker;
- `safety_spec(scenario, handedness)`: the paper's specification with the scenario's d_min;
- `build_system(scenario, world, goals, spec, truth)`: the robot side, stage by stage
  (perception, intention, decider, presenter, fail-safe, planner, tracker, safety filter);
  only the oracle's intention stage is handed the worker's `truth` channel;
- `build_sensor(scenario, rng, handedness)`: the simulated sensors (keypoints; blocks and
  insertions through `ObjectCamera` when `perception.objects.kind` is "perceived").
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from proact.container import ContainerModel, robot_with_container
from proact.control import PDTracker, TrackingConfig, build_filter
from proact.control.failsafe import FailSafe
from proact.errors import ProactError, ScenarioError
from proact.human.adversary import AdversaryWorker
from proact.human.population import sample_population
from proact.human.recorded import read_recording
from proact.human.safety_spec import SafetySpec, mirror_part
from proact.human.scene import Worker
from proact.human.scripted import ScriptedWorker
from proact.human.worker import Mode, SimulatedWorker, WorkerParams
from proact.intention.cue import ReachCue
from proact.intention.model import IntentionClassifier, OnlineIntentionPredictor
from proact.intention.train_default import load_default
from proact.perception.held import HeldBlockTracker
from proact.perception.objects import ObjectCamera, ObjectMap
from proact.perception.sources import SimulatedSensor
from proact.planning import CFSPlanner, GoalSolver, Presenter, Replanner
from proact.sim.deciders import (
    BaselineDecider,
    Decider,
    OracleDecider,
    ProactiveDecider,
    ScriptedDecider,
)
from proact.sim.interpolate import InterpolationPlanner
from proact.sim.scenario import SCENE_WORKER_DEFAULTS, Scenario, WorkerConfig
from proact.sim.system import (
    ExactPerception,
    FilteredPerception,
    FusedIntention,
    Intention,
    ModelIntention,
    OracleIntention,
    Perception,
    Planner,
    SimRobot,
    SimSensor,
    System,
    WorkerTruth,
)
from proact.sim.world import World
from proact.task import ProgressTracker, TaskGraph, container_task

__all__ = [
    "Episode",
    "build_decider",
    "build_episode",
    "build_failsafe",
    "build_intention",
    "build_perception",
    "build_planner",
    "build_sensor",
    "build_system",
    "build_worker",
    "safety_spec",
    "worker_params",
]


@dataclass
class Episode:
    """The parts of one episode, as built by `build_episode`.

    `truth` is the simulated worker's true intention, written by the loop each tick; only an
    oracle system reads it. `spec` is the safety specification every stage was built with.
    """

    scenario: Scenario
    world: World
    worker: Worker
    system: System
    robot: SimRobot
    sensor: SimSensor
    truth: WorkerTruth
    spec: SafetySpec


def safety_spec(scenario: Scenario, handedness: str) -> SafetySpec:
    """The paper's specification for the worker's hand, with the scenario's d_min on every
    avoided part (or its `part_d_min`) and its `part_lam`, `part_kappa` and `part_margin_time`
    (with `margin_deadband`) (named as for a
    right-handed worker, mirrored for a left-handed one)."""
    spec = SafetySpec.default(handedness)
    d = scenario.safety.d_min
    rules: dict[str, dict[str, float]] = {p: {"d_min": d} for p, r in spec.rules.items() if r.avoid}
    per_part = (
        ("lam", scenario.safety.part_lam),
        ("kappa", scenario.safety.part_kappa),
        ("d_min", scenario.safety.part_d_min),
        ("margin_time", scenario.safety.part_margin_time),
    )
    for key, values in per_part:
        for part, v in values.items():
            p = part if handedness == "right" else mirror_part(part)
            rules.setdefault(p, {})[key] = v
            if key == "margin_time":
                rules[p]["margin_deadband"] = scenario.safety.margin_deadband
    return spec.with_changes({"rules": rules}, source="safety.part_lam")


@lru_cache(maxsize=8)
def _classifier(path: Path | None) -> IntentionClassifier:
    """The intention classifier at `path`, or the shipped default (read once per process)."""
    try:
        return load_default() if path is None else IntentionClassifier.load(path)
    except ProactError as exc:
        raise ScenarioError(f"intention_model: {exc}") from None


def build_decider(scenario: Scenario, graph: TaskGraph) -> Decider:
    """The decider of the scenario's system (`proact.sim.deciders`)."""
    if scenario.system == "baseline":
        return BaselineDecider()
    if scenario.system == "oracle":
        return OracleDecider(graph, scenario.policy, scenario.memory)
    if scenario.system == "scripted":
        return ScriptedDecider(
            list(scenario.robot_script), scenario.robot_script_period, scenario.rates.control_dt
        )
    return ProactiveDecider(graph, scenario.policy, scenario.memory)


def build_perception(scenario: Scenario) -> Perception:
    """The keypoint filter for simulated sensing, the exact estimate otherwise."""
    if scenario.perception.kind == "simulated":
        return FilteredPerception(scenario.perception.filter)
    return ExactPerception()


def build_intention(
    scenario: Scenario, truth: WorkerTruth, progress: ProgressTracker | None = None
) -> Intention | None:
    """The proactive system's trained classifier (fused with the reach cue when
    `scenario.reach_cue.enabled` and the believed task state `progress` is given); the
    oracle's view of `truth`; else None (the baseline and the scripted robot predict
    nothing)."""
    if scenario.system == "proactive":
        net = ModelIntention(OnlineIntentionPredictor(_classifier(scenario.intention_model)))
        # the cue (and its release inference) only where the policy is fed the prediction:
        # the ablation's constant "other" must not use the network through the cue either
        fed = scenario.policy.intention == "predicted"
        if scenario.reach_cue.enabled and progress is not None and fed:
            return FusedIntention(net, ReachCue(scenario.reach_cue), progress.graph, progress)
        return net
    if scenario.system == "oracle":
        return OracleIntention(truth)
    return None


def build_planner(scenario: Scenario, world: World, spec: SafetySpec) -> Planner:
    """CFS with replanning (`planner: cfs`) or the joint-space quintic (`interpolate`)."""
    pc = scenario.planning
    if pc.planner == "cfs":
        return Replanner(CFSPlanner(world.robot, pc.cfs), spec, pc.replan)
    return InterpolationPlanner(world.robot)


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
    mode: Mode = "baseline" if scenario.system == "baseline" else "proactive"
    if wc.model == "adversary":
        assert wc.attack is not None
        return AdversaryWorker(wc.attack, params, mode), params.handedness
    if scenario.system == "baseline":
        return SimulatedWorker(params, "baseline"), params.handedness
    return SimulatedWorker(params, "proactive"), params.handedness


def build_system(
    scenario: Scenario, world: World, goals: GoalSolver, spec: SafetySpec, truth: WorkerTruth
) -> System:
    """The robot side for the scenario's system and safety controller, protecting by `spec`;
    `truth` is handed to the oracle's intention stage only."""
    graph = container_task()
    rates = scenario.rates
    oracle = scenario.system == "oracle"
    objects = scenario.perception.objects
    perceived = objects.kind == "perceived"
    progress = ProgressTracker(graph)
    return System(
        perception=build_perception(scenario),
        intention=build_intention(scenario, truth, progress),
        decider=build_decider(scenario, graph),
        presenter=Presenter(goals, rates.control_dt),
        planner=build_planner(scenario, world, spec),
        tracker=PDTracker(world.robot, TrackingConfig(rate=1.0 / rates.control_dt)),
        safety=build_filter(scenario.safety, world.robot, spec),
        progress=progress,
        control_dt=rates.control_dt,
        perception_every=rates.perception_every,
        # the oracle's truth arrives every control tick, not at the intention model's rate
        intention_every=1 if oracle else rates.intention_every,
        plan_with_bounds=scenario.planning.plan_with_bounds,
        failsafe=build_failsafe(scenario, world, goals),
        filter_substeps=rates.filter_substeps,
        held=HeldBlockTracker(clear_on_return=perceived, infer_insertions=perceived),
        objects=ObjectMap(objects.map) if perceived else None,
    )


def build_sensor(
    scenario: Scenario,
    keypoint_rng: np.random.Generator,
    object_rng: np.random.Generator,
    handedness: str,
) -> SimSensor:
    """The simulated sensors: keypoints through `SimulatedSensor` (kind "simulated", else
    exact) drawing from `keypoint_rng`, blocks and insertions through an `ObjectCamera`
    (objects "perceived", else exact) drawing from `object_rng`; the camera sees the held
    block at the `handedness` palm."""
    perception = scenario.perception
    camera = (
        ObjectCamera(perception.objects.camera, object_rng, scenario.blocks, handedness)
        if perception.objects.kind == "perceived"
        else None
    )
    return SimSensor(
        SimulatedSensor(perception.sensor, keypoint_rng)
        if perception.kind == "simulated"
        else None,
        camera,
    )


def build_failsafe(scenario: Scenario, world: World, goals: GoalSolver) -> FailSafe | None:
    """The fail-safe stage retreating from the goal solver's home pose (None without a safety
    filter: controller "none" has no safety behaviour at all)."""
    cfg = scenario.safety.failsafe
    if scenario.safety.controller == "none" or not cfg.enabled:
        return None
    return FailSafe(world.robot, goals.home().q, cfg)


def build_episode(scenario: Scenario, rng: np.random.Generator) -> Episode:
    """Every part of one episode of `scenario`, the random streams drawn from `rng`."""
    worker_rng, perception_rng, object_rng = rng.spawn(3)
    rates = scenario.rates
    handedness = _handedness(scenario)
    spec = safety_spec(scenario, handedness)
    goals = GoalSolver(robot_with_container(), ContainerModel(), scenario.planning.goals, spec)
    world = World.create(
        layout=scenario.layout,
        q0=goals.home().q,
        task_blocks=frozenset(scenario.blocks),
        settle_time=scenario.settle_time,
    )
    worker, _ = build_worker(scenario)
    truth = WorkerTruth()
    system = build_system(scenario, world, goals, spec, truth)
    robot = SimRobot(world, rates.control_dt, rates.substeps)
    sensor = build_sensor(scenario, perception_rng, object_rng, handedness)
    worker.reset(worker_rng)
    return Episode(scenario, world, worker, system, robot, sensor, truth, spec)
