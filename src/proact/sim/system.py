"""One control tick of the co-assembly system, behind small robot and sensor interfaces.

    sensor frame -> perception -> human estimate ─┬─> intention ─┐
                                                   └─> progress ─┴─> decider (policy) -> goal
    goal -> planner (asynchronous) -> reference -> PD -> safety filter -> robot

`System.tick` runs that chain once. It talks to the world only through `RobotInterface`
(read the joint state, send a joint acceleration) and `SensorInterface` (read a frame of
keypoints and task events), so the same wiring can drive a real arm with a real camera;
`SimRobot` and `SimSensor` are the simulated implementations.

Slow parts run at a fraction of the control rate (`proact.sim.scenario.RatesConfig`):
perception every `perception_every` ticks, the intention model every `intention_every`
ticks; between updates the last result is held.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, get_args

import numpy as np
from numpy.typing import NDArray

from proact.container import N_BLOCKS, surface_of_block
from proact.control import (
    FilterStatus,
    NoFilter,
    PDTracker,
    RobotState,
    SafetyFilter,
    TrackingConfig,
)
from proact.geometry import Capsules, capsule_distance
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.intention.model import OnlineIntentionPredictor
from proact.perception.filter import FilterConfig, KeypointFilter
from proact.perception.sources import RawFrame, SimulatedSensor
from proact.planning.goals import GoalConfig, StanceTracker, WorkerAnchor
from proact.robot import Robot
from proact.sim.baseline import Decider
from proact.sim.world import World
from proact.task import ProgressTracker, container_task

__all__ = [
    "FILTER_STATUSES",
    "ExactPerception",
    "FilteredPerception",
    "ModelIntention",
    "RobotInterface",
    "SensorFrame",
    "SensorInterface",
    "SimRobot",
    "SimSensor",
    "System",
    "TickInfo",
    "TrueIntention",
]

FloatArray = NDArray[np.float64]
N_CLASSES = N_BLOCKS + 1  # 0 other, 1..12 reach block i


# ---------------------------------------------------------------------- interfaces
class RobotInterface(Protocol):
    """The arm as the system sees it (simulated here; a driver on the real Gen3)."""

    def read(self) -> RobotState: ...

    def command(self, u: FloatArray) -> None:
        """Joint acceleration (dof,) [rad/s^2] to hold for the next control period."""
        ...


@dataclass(frozen=True)
class SensorFrame:
    """What the sensors delivered by time `t` [s] since the last read.

    `frames`: keypoint frames (9, 3) [m] with their capture stamps (NaN rows: not seen), in
    arrival order; `objects` (12, 3) [m]: block positions on the table as detected (NaN: not
    there); `inserted`: insertions detected; `commands`: surfaces the worker commanded (the
    baseline's button).
    """

    t: float  # [s]
    frames: tuple[RawFrame, ...] = ()
    objects: FloatArray = field(default_factory=lambda: np.full((N_BLOCKS, 3), np.nan))
    inserted: tuple[int, ...] = ()
    commands: tuple[int, ...] = ()


class SensorInterface(Protocol):
    """The cameras (and the worker's command button) as the system sees them."""

    def read(self, t: float) -> SensorFrame: ...


class PlannerLike(Protocol):
    """What the tick needs from a planner (`proact.planning.Replanner` has this shape)."""

    def update(
        self, t: float, q: FloatArray, dq: FloatArray, goal: FloatArray | None, human: HumanEstimate
    ) -> None: ...

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]: ...


class GoalsLike(Protocol):
    """What the tick needs from the goal solver (`proact.planning.GoalSolver`)."""

    def display_surface(
        self,
        surface: int,
        q_current: FloatArray,
        human: HumanEstimate | None,
        anchor: WorkerAnchor | None = None,
        min_backoff: float = 0.0,
    ) -> Any: ...


class SimRobot:
    """The simulated arm: the world's double integrator at the physics step."""

    def __init__(self, world: World, control_dt: float, substeps: int) -> None:
        self.world = world
        self.control_dt = control_dt
        self.substeps = substeps

    def read(self) -> RobotState:
        arm = self.world.arm
        return RobotState(arm.q.copy(), arm.dq.copy(), self.world.t)

    def command(self, u: FloatArray) -> None:
        self.world.step_robot(u, self.control_dt, self.substeps)


class SimSensor:
    """Simulated sensing: the episode pushes the truth in each tick, `read` returns what is seen.

    Keypoints go through `proact.perception.SimulatedSensor` (noise, latency, drops, misses,
    glitches) unless `sensor` is None (exact: each tick's truth is one frame, no delay).
    Block positions and insertions are passed on exactly (object detection and insertion
    detection faults are not simulated here yet).
    """

    def __init__(self, sensor: SimulatedSensor | None) -> None:
        self.sensor = sensor
        self._frames: list[RawFrame] = []
        self._objects: FloatArray = np.full((N_BLOCKS, 3), np.nan)
        self._inserted: list[int] = []
        self._commands: list[int] = []

    def observe(
        self,
        t: float,
        keypoints: FloatArray,
        objects: FloatArray,
        inserted: Sequence[int],
        commands: Sequence[int],
    ) -> None:
        if self.sensor is None:
            self._frames.append(RawFrame(t, keypoints))
        else:
            self._frames.extend(self.sensor.observe(t, keypoints))
        self._objects = objects
        self._inserted.extend(inserted)
        self._commands.extend(commands)

    def read(self, t: float) -> SensorFrame:
        frame = SensorFrame(
            t, tuple(self._frames), self._objects, tuple(self._inserted), tuple(self._commands)
        )
        self._frames.clear()
        self._inserted.clear()
        self._commands.clear()
        return frame


# ---------------------------------------------------------------------- stand-ins
class PerceptionLike(Protocol):
    """Keypoint frames -> the human estimate, and the keypoints it believes (for intention)."""

    def step(self, t: float, frames: tuple[RawFrame, ...]) -> HumanEstimate: ...

    def keypoints_now(self, t: float) -> FloatArray: ...


class FilteredPerception:
    """`proact.perception.KeypointFilter`: gating, Kalman smoothing, bounds, staleness."""

    def __init__(self, config: FilterConfig, body: BodyModel | None = None) -> None:
        self.filter = KeypointFilter(config, body)

    def step(self, t: float, frames: tuple[RawFrame, ...]) -> HumanEstimate:
        return self.filter.step(t, frames)

    def keypoints_now(self, t: float) -> FloatArray:
        return np.asarray(self.filter.keypoints(t).position)


@dataclass
class ExactPerception:
    """Ground truth: the newest frame's capsules, velocities by finite differences, no bounds."""

    body: BodyModel = field(default_factory=BodyModel)
    _last: Capsules | None = None
    _last_t: float = 0.0
    _keypoints: FloatArray = field(default_factory=lambda: np.full((9, 3), np.nan))
    _estimate: HumanEstimate = field(default_factory=HumanEstimate.none)

    def step(self, t: float, frames: tuple[RawFrame, ...]) -> HumanEstimate:
        if not frames:
            return self._estimate
        frame = frames[-1]
        caps = self.body.capsules(frame.keypoints)
        va = np.zeros((len(caps), 3))
        vb = np.zeros((len(caps), 3))
        if self._last is not None and self._last.names == caps.names and frame.stamp > self._last_t:
            h = frame.stamp - self._last_t
            va = (caps.a - self._last.a) / h
            vb = (caps.b - self._last.b) / h
        self._last, self._last_t = caps, frame.stamp
        self._keypoints = frame.keypoints
        self._estimate = HumanEstimate.exact(caps, va, vb, stamp=frame.stamp)
        return self._estimate

    def keypoints_now(self, t: float) -> FloatArray:
        return self._keypoints


class IntentionLike(Protocol):
    """Class probabilities (13,) from the perceived keypoints and blocks."""

    def update(
        self, *, t: float, keypoints: FloatArray, objects: FloatArray, true_intention: int
    ) -> FloatArray: ...


@dataclass
class ModelIntention:
    """A trained `proact.intention` classifier, streamed (`OnlineIntentionPredictor`)."""

    predictor: OnlineIntentionPredictor

    def update(
        self, *, t: float, keypoints: FloatArray, objects: FloatArray, true_intention: int
    ) -> FloatArray:
        del true_intention
        return np.asarray(self.predictor.update(t, keypoints, objects))


@dataclass
class TrueIntention:
    """The true intention as a one-hot distribution (for systems that do not predict)."""

    def update(
        self, *, t: float, keypoints: FloatArray, objects: FloatArray, true_intention: int
    ) -> FloatArray:
        del t, keypoints, objects
        p = np.zeros(N_CLASSES)
        p[true_intention] = 1.0
        return p


FILTER_STATUSES: tuple[str, ...] = get_args(FilterStatus)  # log code = index in this tuple


# ---------------------------------------------------------------------- the tick
@dataclass(frozen=True)
class TickInfo:
    """What the system did in one tick (logged)."""

    u_nominal: FloatArray  # (dof,) [rad/s^2]
    u: FloatArray  # (dof,) [rad/s^2] after the safety filter
    filter_status: int  # index in FILTER_STATUSES
    filter_modified: bool  # u differs from u_nominal
    phi: float  # [m^2] largest safety index over avoided pairs (NaN when not computed)
    probs: FloatArray  # (13,) intention probabilities (last update)
    goal_surface: int  # 0: none yet
    alert: bool
    replanned: bool


@dataclass
class System:
    """The robot side of the co-assembly: perception to command, one tick at a time."""

    robot_model: Robot
    decider: Decider
    spec: SafetySpec
    control_dt: float  # [s]
    perception_every: int
    intention_every: int
    task_blocks: frozenset[int]
    goals: GoalsLike
    planner: PlannerLike
    tracker: PDTracker | None = None
    perception: PerceptionLike = field(default_factory=ExactPerception)
    intention: IntentionLike = field(default_factory=lambda: TrueIntention())
    safety: SafetyFilter | None = None
    progress: ProgressTracker = field(default_factory=lambda: ProgressTracker(container_task()))
    plan_with_bounds: bool = False
    goal_retry: float = 0.5  # [s] between attempts at a goal that could not be solved
    _tick: int = 0
    _estimate: HumanEstimate = field(default_factory=HumanEstimate.none)
    _probs: FloatArray = field(default_factory=lambda: np.eye(N_CLASSES)[0])
    _goal_surface: int = 0
    _command: int | None = None
    _objects: FloatArray = field(default_factory=lambda: np.full((N_BLOCKS, 3), np.nan))
    _held: int | None = None  # block seen leaving the table and not inserted yet
    # Where the worker stands (median over seconds): a reach's lean must not move the display.
    _stance: StanceTracker | None = None
    # Leaning-worker adaptation (GoalConfig.conflict_*): filter activity at the current goal,
    # the presentation backoff [m] reached so far and the time the goal was last set.
    _modified: deque[bool] = field(default_factory=deque)
    _backoff: float = 0.0
    _goal_t: float = -np.inf
    _goal_cfg: GoalConfig = field(default_factory=GoalConfig)
    _goal_retry_t: float = np.inf  # [s] when to solve the current goal again (it failed)

    def __post_init__(self) -> None:
        self._goal_cfg = getattr(self.goals, "config", GoalConfig())
        n = max(1, round(self._goal_cfg.conflict_window / self.control_dt))
        self._modified = deque(maxlen=n)
        if self._stance is None:
            self._stance = StanceTracker(self._goal_cfg)
        if self.safety is None:
            self.safety = NoFilter(self.robot_model, self.spec)
        if self.tracker is None:
            self.tracker = PDTracker(self.robot_model, TrackingConfig(rate=1.0 / self.control_dt))

    @property
    def estimate(self) -> HumanEstimate:
        return self._estimate

    @property
    def backoff(self) -> float:
        """[m] how far presentations are moved back for this worker (leaning adaptation)."""
        return self._backoff

    def _conflict(self, t: float) -> bool:
        """The robot and the worker fight over the current display goal (see GoalConfig)."""
        cfg, log = self._goal_cfg, self._modified
        if not self._goal_surface or self._backoff >= cfg.max_backoff - 1e-9:
            return False
        if log.maxlen is None or len(log) < log.maxlen or t - self._goal_t < cfg.conflict_window:
            return False
        if sum(log) < cfg.conflict_fraction * log.maxlen:
            return False
        flags = np.fromiter(log, dtype=bool, count=len(log))
        return all(q.any() for q in np.array_split(flags, 4))  # sustained over the window

    def _planning_estimate(self) -> HumanEstimate:
        e = self._estimate
        if self.plan_with_bounds or not e.valid:
            return e
        n = len(e.capsules)
        return HumanEstimate(
            e.capsules, e.vel_a, e.vel_b, np.zeros(n), np.zeros(n), e.valid, e.stamp, e.age
        )

    def tick(
        self, robot: RobotInterface, sensor: SensorInterface, *, true_intention: int = 0
    ) -> TickInfo:
        """Run one control tick: read, decide, plan, track, filter, command."""
        assert self.tracker is not None and self.safety is not None
        state = robot.read()
        t = state.t
        if self._tick % self.perception_every == 0:
            frame = sensor.read(t)
            self._estimate = self.perception.step(t, frame.frames)
            assert self._stance is not None
            self._stance.update(t, self._estimate)
            seen_before = np.isfinite(self._objects).all(axis=1)
            seen_now = np.isfinite(frame.objects).all(axis=1)
            gone = np.flatnonzero(seen_before & ~seen_now)
            if len(gone):  # a block left the table: the worker picked it up
                self._held = int(gone[-1]) + 1
            self._objects = frame.objects
            for b in frame.inserted:
                self.progress.update(b)
                if b == self._held:
                    self._held = None
            if frame.commands:
                self._command = frame.commands[-1]
        new_frame = self._tick % self.intention_every == 0
        if self.decider.wants_truth_every_tick:
            self._probs = np.eye(N_CLASSES)[true_intention]
            new_frame = True
        elif new_frame:
            self._probs = self.intention.update(
                t=t,
                keypoints=self.perception.keypoints_now(t),
                objects=self._objects,
                true_intention=true_intention,
            )
        self._tick += 1
        decision = self.decider.decide(
            probs=self._probs,
            task_state=self.progress.state,
            command=self._command,
            new_frame=new_frame,
            held=self._held,
        )
        replanned = False
        goal_q: FloatArray | None = None
        surface: int | None = None
        if decision.goal_surface is not None and decision.goal_surface != self._goal_surface:
            surface = decision.goal_surface
        elif t >= self._goal_retry_t:
            surface = self._goal_surface  # the last goal could not be solved: try again
        elif self._conflict(t):
            surface = self._goal_surface
            self._backoff = min(
                self._backoff + self._goal_cfg.backoff_step, self._goal_cfg.max_backoff
            )
        if surface is not None:
            assert self._stance is not None
            goal = self.goals.display_surface(
                surface, state.q, self._estimate, self._stance.anchor(), self._backoff
            )
            if getattr(goal, "success", True):
                goal_q = np.asarray(goal.q)
                self._goal_retry_t = np.inf
            else:
                # No presenting configuration with clearance now (e.g. a hand reaching into
                # the way): keep the current goal and try again shortly; a best-effort IK
                # configuration would not present the surface and nothing would move it on.
                self._goal_retry_t = t + self.goal_retry
            self._goal_surface = surface
            self._goal_t = t
            self._modified.clear()
            replanned = True
        self.planner.update(t, state.q, state.dq, goal_q, self._planning_estimate())
        ref = self.planner.reference(t + self.control_dt)
        u_nom = self.tracker.control(state, ref[0], ref[1], ref[2], dt=self.control_dt)
        u, info = self.safety.filter(state, self._estimate, u_nom, self.control_dt)
        robot.command(u)
        self._modified.append(
            bool(info.modified) and info.status in ("active", "infeasible", "degenerate")
        )
        return TickInfo(
            u_nom,
            np.asarray(u),
            FILTER_STATUSES.index(info.status),
            bool(info.modified),
            float(info.phi_max) if np.isfinite(info.phi_max) else float("nan"),
            self._probs,
            self._goal_surface,
            decision.alert,
            replanned,
        )


def part_distances(robot_capsules: Capsules, human: Capsules, parts: Sequence[str]) -> FloatArray:
    """(len(parts),) [m] minimum robot-to-part distance per named part; NaN if absent."""
    out = np.full(len(parts), np.nan)
    if len(human) == 0:
        return out
    d = capsule_distance(robot_capsules, human).dist.min(axis=0)
    names = human.names or ()
    index = {n: i for i, n in enumerate(names)}
    for k, p in enumerate(parts):
        if p in index:
            out[k] = d[index[p]]
    return out


def surfaces_of(blocks: frozenset[int]) -> frozenset[int]:
    return frozenset(surface_of_block(b) for b in blocks)
