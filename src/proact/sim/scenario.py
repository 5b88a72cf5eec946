"""The typed scenario of one co-assembly episode, loaded from YAML.

A `Scenario` says everything an episode needs apart from the seed: which system drives the
robot (`baseline`, `proactive`, `oracle`, or `scripted`: a fixed sequence of surfaces, for
replaying recorded motion against a robot doing its task), which safety controller filters
it, which worker stands at the table, how the blocks lie, which blocks make up the task, the
rates of the loop and the time limit. Studies vary these fields and the seed:
``vary(scenario, {"worker": {"index": 3}})`` merges nested changes in and validates the result
again (a misspelt key or a bad value is a `ScenarioError` naming the scenario and the key).

Rates (chosen so that a 12-block episode runs well over 50x faster than real time on one
core; each slower rate is an integer multiple of the control period):

    physics       500 Hz  (physics_dt = 0.002 s): the robot's joint-space double integrator
    control      33.3 Hz  (control_dt = 0.03 s): worker, policy, planner reference, PD, filter
    perception   33.3 Hz  (every control tick): sensor frame -> human estimate
    intention    11.1 Hz  (every 3 control ticks): intention classifier update

The paper's tracking controller runs at about 30 Hz and its camera at 30 Hz; the control
rate matches them. (At 50 Hz the safety filter alone would take most of the time budget.)

`load_scenario(path)` turns any fault in a file into one `ScenarioError` that names the file
and the key; `vary` is the one way to change a scenario (built on `Config.with_changes`).
Shipped presets live in `proact/sim/scenarios/*.yaml` (`preset_path(name)`).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    Field,
    SerializerFunctionWrapHandler,
    field_validator,
    model_serializer,
    model_validator,
)

from proact.config import Config, config_from_mapping, read_yaml
from proact.control import (
    ControllerName,
    RobustSSAConfig,
    SSAConfig,
    SSMConfig,
    StopInZoneConfig,
)
from proact.control.failsafe import FailSafeConfig
from proact.errors import ConfigError, ScenarioError
from proact.human.adversary import AttackConfig
from proact.human.body import PARTS
from proact.human.recorded import RecordedPlacement
from proact.human.worker import WorkerParams
from proact.intention.cue import ReachCueConfig
from proact.memory import WorkerMemory
from proact.perception.filter import FilterConfig
from proact.perception.objects import ObjectPerceptionConfig
from proact.perception.sources import SensorConfig
from proact.planning import CFSConfig, GoalConfig, ReplanConfig
from proact.policy import PolicyConfig

__all__ = [
    "ControllerName",
    "LayoutConfig",
    "PerceptionConfig",
    "PlanningConfig",
    "RatesConfig",
    "SafetyConfig",
    "Scenario",
    "SystemName",
    "WorkerConfig",
    "check_scenario_files",
    "load_scenario",
    "preset_names",
    "preset_path",
    "vary",
]

SystemName = Literal["baseline", "proactive", "oracle", "scripted"]


class RatesConfig(Config):
    """Loop rates (see the module docstring)."""

    physics_dt: float = Field(0.002, gt=0, le=0.01)  # [s]
    control_dt: float = Field(0.03, gt=0, le=0.1)  # [s]
    perception_every: int = Field(1, ge=1)  # control ticks per perception frame
    intention_every: int = Field(3, ge=1)  # control ticks per intention update
    # safety-filter steps per control tick (1: the filter runs at the control rate); each
    # sub-step filters the arm's state with the estimate predicted to it, the PD command held
    # (`proact.sim.system.System.filter_substeps`); must divide the physics steps per tick
    # (15 by default: 1, 3, 5, 15 -> 33, 100, 167, 500 Hz)
    filter_substeps: int = Field(1, ge=1)

    @model_validator(mode="after")
    def _integer_substeps(self) -> RatesConfig:
        n = self.control_dt / self.physics_dt
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(
                f"control_dt ({self.control_dt}) must be a whole multiple of "
                f"physics_dt ({self.physics_dt})"
            )
        if round(n) % self.filter_substeps:
            raise ValueError(
                f"filter_substeps ({self.filter_substeps}) must divide the {round(n)} physics "
                f"steps per control tick (control_dt / physics_dt)"
            )
        return self

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(self.control_dt / self.physics_dt)


class SafetyConfig(Config):
    """Which safety controller filters the robot's commands, its margin and its settings.

    Each controller's own config (from `proact.control`) sits under its name; only the one
    named by `controller` is used.
    """

    controller: ControllerName = "ssa"
    d_min: float = Field(0.35, gt=0, le=2.0)  # [m] margin to every avoided body part
    # [s] the safety index's lambda of single avoided parts (`PartRule.lam`), keyed by part
    # name as for a right-handed worker (mirrored for a left-handed one); parts not listed use
    # the controller's `lam`. Unknown parts and allowed parts (the working hand) are errors.
    part_lam: dict[str, float] = Field(default_factory=dict)
    # [s^2] the index's speed-squared term per avoided part (`PartRule.kappa`), named the same way
    part_kappa: dict[str, float] = Field(default_factory=dict)
    # [m] a larger d_min for single avoided parts (named the same way; at least `d_min`): the
    # filter's margin on the estimate for a part whose estimate is noisier (Z_d, ISO/TS 15066;
    # proact.control.separation, "Estimate margins"). Measured (red-team, seed 0, no sensor
    # fault, full-length episodes): {head: 0.37} keeps the true head distance >= d_min - 2 cm
    # against the long lean (0.323 -> 0.331 m) and the 1.0 m/s lunge (0.327 -> 0.348 m);
    # {head: 0.36} does not (lean 0.321 m). Off by default: on tuning workers 0-7 (Table I
    # preset, 200 s) mean task time proactive 74.6 -> 74.0 s (-0.8 %), baseline 83.2 -> 85.6 s
    # (+2.8 %), but three episodes > +10 % (proactive worker 4 +14.8 %, baseline workers 1 and
    # 4 +13.5 / +14.9 %); the closest ordinary approach rose from 0.322 to 0.356 m.
    part_d_min: dict[str, float] = Field(default_factory=dict)
    # [s] a d_min that grows with the part's estimated speed toward the arm v_n (named the
    # same way): d_min + part_margin_time x max(v_n - margin_deadband, 0)
    # (proact.control.separation.speed_margin, "A margin that grows"; `PartRule.margin_time`;
    # zeros or an empty mapping: none). Shipped on the free forearm and hand, 0.45 s above
    # 0.6 m/s (`margin_time` for a 2 m/s hand is 0.47 s): the touching worker of `proact study
    # safety` (seed 0) threw the free hand at ~1.45 m/s at the still arm and came to 0.204 m
    # under SSA; with it 0.318 m. Free: tuning workers 0-7 (Table I preset, baseline and
    # proactive) finish in exactly the same time (the free hand never comes at the arm faster
    # than 0.6 m/s in that work). The same margin on the body (0.25 s above 0.3 m/s) cost
    # +7.3 % / +4.6 % mean (one episode +25.7 %) and did not lift the red-team attacks (their
    # closest approach is where the part is nearly still), so it is not shipped.
    part_margin_time: dict[str, float] = Field(
        default_factory=lambda: {"l_forearm": 0.45, "l_hand": 0.45}
    )
    margin_deadband: float = Field(0.6, ge=0.0, le=2.0)  # [m/s] of the speed margin
    # Measured (red-team attacks at the envelope, seed 0, no sensor fault): SSA keeps
    # d_min - 2 cm against a 1.0 m/s head-first lunge and 2.0 m/s swipes of either hand only
    # with part_lam {head: 0.5, l_hand: 0.4, l_forearm: 0.4, l_upper_arm: 0.4,
    # r_upper_arm: 0.15} and ssa {recovery_time: 0.01, eta: 0.5} (a faster, earlier retreat);
    # that costs +22 to +35 % task time on three tuning workers (Table I preset, proactive), so
    # it is an option, not the default (README, "Safety under uncertainty").
    # lambda = 0.05 s (proact.control's default: 0.2 s): with 0.2 s the safety index turns
    # positive while the worker's arm approaches the held container (D < ~0.43 m at 0.3 m/s)
    # and the container moves away during every insertion, so no insertion ever completes.
    ssa: SSAConfig = SSAConfig(lam=0.05)
    # Robust SSA as plain SSA on the centres (nominal layer) plus "do not close in" on every
    # part's covering region within the protective distance (proact.control.ssa, "Unseen
    # speed": d_r = C + Z_r = 0.22 m from proact.control.separation, the worst approach capped
    # at the estimate's 2 m/s keypoint envelope). The paper's reading (RobustSSAConfig's
    # defaults, unseen_speed "retreat") completed no Table I episode. nominal_centres: plain
    # SSA's layer reads the planning centres as SSA does, the bound layer the safety balls;
    # with both on the balls the centre layer pushed the container away from occluded-part
    # balls during insertions (+35/+35/+72 % task time on tuning workers 0/1/2). Now 74.9 /
    # 77.6 / 82.5 s against SSA's 79.1 / 80.0 / 82.9 s (Table I preset, proactive).
    # RobustSSAConfig's defaults hold_no_fight (the hold rows alone are no fight for the
    # presenter's backoff, which moved the container away during insertions: tuning worker 2
    # +14.0 % -> 0.0 %) and hold_rest_speed 0.02 (rest instead of a sideways creep at the hold
    # rows: tuning worker 0 +13.2 % -> +6.1 % with both), proact.control.ssa "Rest, not creep"
    # and "Hold, not fight"; no effect without hold rows. Also hold_rest_slide and
    # hold_margin 0.02 ("rest, not slide" and the zone's hysteresis: tuning worker 5 +12.5 % ->
    # -1.1 %, none of tuning workers 0-18 above +10 %).
    robust_ssa: RobustSSAConfig = RobustSSAConfig(
        lam=0.05,
        nominal_layer=True,
        robust_d_min=0.22,
        v_h_max=2.0,
        exact_spin=True,
        unseen_speed="hold",
        hold_decrease=False,
        nominal_centres=True,
    )
    stop_in_zone: StopInZoneConfig = StopInZoneConfig()
    iso_ssm: SSMConfig = SSMConfig()
    # the retreat when the worker is lost (proact.control.failsafe; off for controller "none")
    failsafe: FailSafeConfig = FailSafeConfig()

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The dump without `part_d_min` while it is empty: an episode's meta holds its
        scenario's dump (fingerprinted in tests/data/identity), so a scenario without the
        option dumps as it did before the key existed (as `Scenario.memory`)."""
        out: dict[str, Any] = handler(self)
        if out.get("part_d_min", 0) == {}:
            del out["part_d_min"]
        if out.get("part_margin_time", 0) == {}:  # the speed margin is off: as before it existed
            del out["part_margin_time"]
            out.pop("margin_deadband", None)
        return out

    @field_validator("part_margin_time")
    @classmethod
    def _known_parts_margin(cls, value: dict[str, float]) -> dict[str, float]:
        _check_part_names(value, working_hand="no index")
        bad = sorted(k for k, v in value.items() if not 0.0 <= v <= 1.0)
        if bad:
            raise ValueError(f"the margin time of {bad} must be in [0, 1] s")
        return value

    @field_validator("part_d_min")
    @classmethod
    def _known_parts_d_min(cls, value: dict[str, float]) -> dict[str, float]:
        _check_part_names(value, working_hand="no d_min")
        bad = sorted(k for k, v in value.items() if not 0.0 < v <= 2.0)
        if bad:
            raise ValueError(f"the d_min of {bad} must be in (0, 2] m")
        return value

    @model_validator(mode="after")
    def _part_d_min_not_below(self) -> SafetyConfig:
        low = sorted(k for k, v in self.part_d_min.items() if v < self.d_min)
        if low:
            raise ValueError(f"part_d_min of {low} is below d_min ({self.d_min} m)")
        return self

    @field_validator("part_lam", "part_kappa")
    @classmethod
    def _known_parts(cls, value: dict[str, float]) -> dict[str, float]:
        _check_part_names(value)
        bad = sorted(k for k, v in value.items() if not 0.0 <= v <= 2.0)
        if bad:
            raise ValueError(f"the values of {bad} must be in [0, 2]")
        return value


def _check_part_names(value: dict[str, float], working_hand: str | None = None) -> None:
    """Raise ValueError for a key of `value` that is no body part (`PARTS`) or, with
    `working_hand` (what such a part lacks, for the message), for the working hand's parts
    (contact allowed: they have no index)."""
    unknown = sorted(k for k in value if k not in PARTS)
    if unknown:
        raise ValueError(f"unknown body part(s) {unknown}; parts are {list(PARTS)}")
    if working_hand is not None:
        allowed = sorted(k for k in value if k in ("r_hand", "r_forearm"))
        if allowed:
            raise ValueError(
                f"{allowed} are the working hand's parts (contact allowed, {working_hand})"
            )


class PlanningConfig(Config):
    """How the robot reaches its goals.

    `planner`: `cfs` (`proact.planning.Replanner` around the CFS planner, asynchronous with a
    modelled latency in simulation) or `interpolate` (a joint-space quintic to the goal that
    ignores the human; the safety controller alone keeps the distance).
    """

    planner: Literal["cfs", "interpolate"] = "cfs"
    # human_move_threshold 0.15 m (proact.planning's default: 0.05 m): sensor noise and
    # glitches otherwise trigger a replan every 0.1 s and the container never settles.
    # The planner plans around the estimate's mean (bounds set to zero) unless this is True;
    # the safety filter always sees the bounds. (With the perception filter's bounds, and
    # their growth over the planner's prediction time, the presentation goal is inside the
    # inflated forbidden zone and no plan is ever adopted.)
    plan_with_bounds: bool = False
    # home turned 45 degrees: no surface faces the worker at the start, so every system has
    # to move the robot for the first surface
    goals: GoalConfig = GoalConfig(home_yaw=float(np.pi / 4))
    cfs: CFSConfig = CFSConfig()
    replan: ReplanConfig = ReplanConfig(human_move_threshold=0.15)

    @model_validator(mode="after")
    def _deterministic(self) -> PlanningConfig:
        if self.replan.mode != "deterministic":
            raise ValueError("simulated episodes need replan.mode 'deterministic' (bit-for-bit)")
        return self


class PerceptionConfig(Config):
    """How the robot sees the worker.

    `simulated`: the keypoints pass `proact.perception.SimulatedSensor` (`sensor`: noise,
    latency, drops, misses, glitches) and `KeypointFilter` (`filter`). `exact`: the robot sees
    the true keypoints at once (ground-truth capsules, no bounds). `objects`: how blocks on the
    table and insertions are seen (`proact.perception.objects`: `perceived` through a
    YOLO-like detector with its faults, or `exact`), independently of `kind`.
    """

    kind: Literal["exact", "simulated"] = "simulated"
    sensor: SensorConfig = SensorConfig()
    filter: FilterConfig = FilterConfig()
    objects: ObjectPerceptionConfig = ObjectPerceptionConfig()


# Worker settings of this scene that differ from proact.human.worker's defaults, applied to
# every simulated worker (default and population) unless the scenario sets the key itself.
# insert_standoff 0.32 m (default 0.25 m): at the presentation pose the Gen3 reaches (container
# centre ~0.63 m from the base), the upright worker's upper arm otherwise comes within 0.31 m
# of the container while inserting (inside d_min = 0.35 m); with 0.32 m it stays >= 0.38 m.
SCENE_WORKER_DEFAULTS: dict[str, float] = {"insert_standoff": 0.32}


class WorkerConfig(Config):
    """The worker at the table.

    `model`:
    - `default`: `proact.human.worker.SimulatedWorker` with `params`;
    - `population`: member `index` of `sample_population(population_size,
      default_rng(population_seed), disturbances=...)`, with the keys given under `params`
      overriding that member's values (e.g. ``params: {posture: proactive}``);
    - `scripted`: keypoints (T, 9, 3) from `file` (.npy, or text with 27 columns), sampled at
      `placement.fps`; no events;
    - `recorded`: real recorded arm motion (Human_Assembly_Data text format) from `file`, placed
      in the world by `placement`; no events;
    - `adversary`: `proact.human.adversary.AdversaryWorker`: the default simulated worker (with
      `params`) who makes the red-team `attack` (required for this model, refused for others),
      e.g. ``attack: {kind: swipe_left, start: 8.0, speed: 1.8}``.
    In `baseline` scenarios the simulated worker runs in its "baseline" mode (commands first).
    """

    model: Literal["default", "population", "scripted", "recorded", "adversary"] = "default"
    # Keys given under `params` override the model's values; `SCENE_WORKER_DEFAULTS` applies
    # under them (see proact.sim.episode.worker_params). A plain mapping of the overridden
    # keys only (checked against `WorkerParams`), so that dumping and re-validating a scenario
    # (studies do, `vary`) keeps a population member's own values.
    params: dict[str, Any] = Field(default_factory=dict)
    index: int = Field(0, ge=0)
    population_seed: int = 0
    population_size: int = Field(50, ge=1)
    disturbances: bool = False
    file: Path | None = None
    placement: RecordedPlacement = RecordedPlacement()
    attack: AttackConfig | None = None  # model `adversary` only

    @field_validator("params")
    @classmethod
    def _params(cls, v: dict[str, Any]) -> dict[str, Any]:
        unknown = sorted(set(v) - set(WorkerParams.model_fields))
        if unknown:
            raise ValueError(f"unknown worker parameter(s) {unknown}")
        checked = WorkerParams.model_validate(WorkerParams().model_dump() | v)
        return {k: getattr(checked, k) for k in v}

    @model_validator(mode="after")
    def _check(self) -> WorkerConfig:
        if (self.model == "adversary") != (self.attack is not None):
            raise ValueError("worker model 'adversary' needs 'attack'; other models take none")
        if self.model in ("scripted", "recorded") and self.file is None:
            raise ValueError(f"worker model {self.model!r} needs 'file'")
        if self.model == "population" and self.index >= self.population_size:
            raise ValueError(
                f"index {self.index} is outside the population of {self.population_size}"
            )
        return self


class LayoutConfig(Config):
    """Where the 4 block clusters lie on the table.

    One of: `clusters` (4 (x, y) centres [m], cluster j holds the blocks of surface j),
    `file` (a YAML file with a `clusters` key), `seed` (a random layout from
    `proact.layout.sample_block_layout`: clusters permuted over the table slots,
    jittered and turned). None of them: the default layout (cluster j in slot j).
    """

    seed: int | None = None
    file: Path | None = None
    clusters: list[tuple[float, float]] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> LayoutConfig:
        given = [k for k in ("seed", "file", "clusters") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give at most one of seed, file, clusters (got {given})")
        if self.clusters is not None and len(self.clusters) != 4:
            raise ValueError(f"clusters needs 4 (x, y) centres, got {len(self.clusters)}")
        return self


_DEFAULT_CUE = ReachCueConfig()


class Scenario(Config):
    """Everything an episode needs apart from its seed."""

    name: str = "scenario"
    system: SystemName = "proactive"
    safety: SafetyConfig = SafetyConfig()
    worker: WorkerConfig = WorkerConfig()
    layout: LayoutConfig = LayoutConfig()
    perception: PerceptionConfig = PerceptionConfig()
    planning: PlanningConfig = PlanningConfig()
    # The collaboration policy of the proactive and oracle systems (the oracle keeps its
    # threshold 0.5 and k = 1). Anticipation on: when one surface is left, the robot turns to
    # it as soon as the previous surface is done instead of waiting for the reach (the task
    # graph already says where the worker goes). Pre-positioning on: when several are left,
    # it turns to the display of least expected turn to the next one (uniform over the open
    # surfaces without habit data; e.g. surface 3 done: to the opposite surface 1, a quarter
    # turn from 2 and 4). First measured on evaluation workers 0-9 (76.5 -> 72.2 s); re-checked
    # on the tuning population (worker seed 1000): 79.1 -> 75.6 -> 70.3 s, faster for 3 of 3.
    # The decision on the goal's summed probability (`PolicyConfig.aggregate`) is the policy's
    # default. A turn between surfaces on one frame at 0.6 (alerts keep 0.7, k = 2): chosen on
    # tuning workers (benchmarks/intention_lag.py --replay; README "What each part buys").
    policy: PolicyConfig = PolicyConfig(
        anticipate=True, preposition=True, display_threshold=0.6, display_k=1
    )
    rates: RatesConfig = RatesConfig()
    blocks: list[int] = Field(default_factory=lambda: list(range(1, 13)))
    time_limit: float = Field(300.0, gt=0)  # [s] simulated; the episode stops 'incomplete'
    intention_model: Path | None = None  # proactive system's classifier; None: the shipped one
    # The proactive system's early reach-direction cue fused with the classifier
    # (`proact.intention.cue`; README "What each part buys").
    reach_cue: ReachCueConfig = ReachCueConfig()
    settle_time: float = Field(0.2, ge=0)  # [s] still this long -> the container has settled
    robot_script: list[tuple[float, int]] = Field(
        default_factory=lambda: [(0.0, 1), (8.0, 2), (16.0, 3), (24.0, 4)]
    )  # system 'scripted': (time [s], surface) to show from that time on
    robot_script_period: float = Field(32.0, gt=0)  # [s] the script repeats after this
    # What the robot remembers of this worker from earlier trials (`proact.memory`; the
    # proactive and oracle systems use it; None: nothing, as every episode before it existed).
    memory: WorkerMemory | None = None

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The dump without `memory` while it is None: an episode's meta holds its scenario's
        dump (fingerprinted bit for bit in tests/data/identity), so a scenario without a memory
        dumps as it did before the key existed."""
        out: dict[str, Any] = handler(self)
        if out.get("memory", 0) is None:
            del out["memory"]
        if self.reach_cue == _DEFAULT_CUE and "reach_cue" in out:  # likewise (the reach cue)
            del out["reach_cue"]
        return out

    @model_validator(mode="after")
    def _period(self) -> Scenario:
        if self.robot_script[-1][0] >= self.robot_script_period:
            raise ValueError("robot_script_period must exceed the last robot_script time")
        return self

    @field_validator("robot_script")
    @classmethod
    def _script(cls, v: list[tuple[float, int]]) -> list[tuple[float, int]]:
        if not v or any(not 1 <= s <= 4 for _, s in v):
            raise ValueError("robot_script needs (time, surface 1..4) pairs")
        if any(b[0] <= a[0] for a, b in itertools.pairwise(v)) or v[0][0] < 0:
            raise ValueError("robot_script times must start >= 0 and increase")
        return v

    @field_validator("blocks")
    @classmethod
    def _blocks(cls, v: list[int]) -> list[int]:
        if not v:
            raise ValueError("blocks must not be empty")
        if any(not 1 <= b <= 12 for b in v) or len(set(v)) != len(v):
            raise ValueError("blocks must be distinct numbers in 1..12")
        return sorted(v)

    @classmethod
    def preset(cls, name: str) -> Scenario:
        """A shipped preset by name (`demo`, `test_short`, ...)."""
        return load_scenario(preset_path(name))


def preset_path(name: str) -> Path:
    """Path of the shipped scenario `name` (`proact/sim/scenarios/<name>.yaml`)."""
    path = Path(str(resources.files("proact.sim") / "scenarios" / f"{name}.yaml"))
    if not path.is_file():
        raise ScenarioError(f"no scenario preset {name!r}; presets: {', '.join(preset_names())}")
    return path


def preset_names() -> list[str]:
    """Names of the shipped scenario presets."""
    folder = Path(str(resources.files("proact.sim") / "scenarios"))
    return sorted(p.stem for p in folder.glob("*.yaml"))


def load_scenario(path: str | Path, *, check_files: bool = True) -> Scenario:
    """Load a scenario YAML; any fault raises one `ScenarioError` naming the file and key.

    An empty file is an error (it would silently run every default). The file keys
    `intention_model`, `layout.file` and `worker.file`, when relative, are resolved against
    the scenario file's folder (all three alike). With `check_files` (default) each file they
    name is read now (`check_scenario_files`), so that a missing or bad file is reported
    against the scenario's key before any episode starts.
    """
    try:
        data = read_yaml(path)
        if data is None:
            raise ScenarioError(
                f"{path}: the file is empty; write at least one key (e.g. 'name: my_scenario')"
            )
        scenario = config_from_mapping(data, Scenario, source=str(path))
    except ScenarioError:
        raise
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None
    folder = Path(path).parent
    changes: dict[str, Any] = {}
    if scenario.intention_model is not None and not scenario.intention_model.is_absolute():
        changes["intention_model"] = folder / scenario.intention_model
    if scenario.layout.file is not None and not scenario.layout.file.is_absolute():
        changes["layout"] = {"file": folder / scenario.layout.file}
    if scenario.worker.file is not None and not scenario.worker.file.is_absolute():
        changes["worker"] = {"file": folder / scenario.worker.file}
    if changes:
        scenario = vary(scenario, changes)
    if check_files:
        check_scenario_files(scenario, source=str(path))
    return scenario


def check_scenario_files(scenario: Scenario, *, source: str | None = None) -> None:
    """Read every file the scenario names and raise `ScenarioError` naming `source` (default:
    the scenario's name), the key and the file's own fault: `intention_model` (its sidecar,
    weights and checksum), `layout.file` (its `clusters`), `worker.file` (the recording, or
    the scripted keypoints)."""
    from proact.errors import ProactError

    where = source or f"scenario {scenario.name!r}"
    if scenario.intention_model is not None:
        from proact.intention.model import IntentionClassifier

        try:
            IntentionClassifier.load(scenario.intention_model)
        except ProactError as exc:
            raise ScenarioError(f"{where}: key 'intention_model': {exc}") from None
    if scenario.layout.file is not None:
        from proact.layout import cluster_centres

        try:
            cluster_centres(scenario.layout)
        except ProactError as exc:
            raise ScenarioError(f"{where}: key 'layout.file': {exc}") from None
    wc = scenario.worker
    if wc.file is not None and wc.model in ("recorded", "scripted"):
        from proact.human.recorded import read_recording
        from proact.human.scripted import ScriptedWorker

        try:
            if wc.model == "recorded":
                read_recording(wc.file).to_world(wc.placement)
            else:
                ScriptedWorker.from_file(str(wc.file), 1.0 / wc.placement.fps)
        except ProactError as exc:
            raise ScenarioError(f"{where}: key 'worker.file': {exc}") from None


def vary(scenario: Scenario, changes: Mapping[str, Any]) -> Scenario:
    """`scenario` with nested `changes` merged in (e.g. ``{"worker": {"index": 3}}``), validated.

    A mapping merges into a sub-config key by key; any other value replaces the field
    (`Config.with_changes`). An unknown key or a bad value raises `ScenarioError` naming the
    scenario and the key.
    """
    try:
        return scenario.with_changes(changes, source=f"variant of scenario {scenario.name!r}")
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None
