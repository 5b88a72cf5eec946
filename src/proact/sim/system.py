"""One control tick of the co-assembly system, as a sequence of stages.

    read -> perceive -> intend -> decide -> present -> fail-safe -> plan -> track -> filter
         -> command

`System.tick` calls one stage object after the other; each has a small protocol:

- read: `RobotInterface.read() -> RobotState` (joints, time) and, on perception ticks,
  `SensorInterface.read(t) -> SensorFrame` (keypoint frames, blocks on the table, task events);
- perceive: `Perception.take(t, frames)` (`FilteredPerception`, `ExactPerception`) takes the
  frames, and every tick `Perception.estimate(t + control_dt) -> HumanEstimate` gives the
  estimate at the time the command applies (latency and the control period compensated, the
  bounds grown to then); with perceived objects `proact.perception.ObjectMap.update(frames,
  keypoints)` turns the detector's frames into the blocks on the table (else the sensor's
  exact table is used); `proact.perception.HeldBlockTracker.update(objects, inserted)`, and
  the task progress (`proact.task.ProgressTracker`) from the insertions reported (and, with
  perceived objects, those the held-block tracker infers; a reported block seen back on the
  table afterwards, or found in a hand by the object map's in-hand test
  (`ObjectMap.watch` / `in_hand`), is retracted from the tracker; a second report of a block
  believed in already starts its in-hand test again);
- intend: `Intention.update(t, keypoints, objects) -> probs (13,)` (`ModelIntention`, a trained
  classifier; `FusedIntention`, it fused with the early reach-direction cue; `OracleIntention`,
  the truth, for the oracle only; None: the system predicts nothing); with perceived objects
  a `FusedIntention` reach that frees the hand of the last block of the surface in progress
  recovers that block's missed insertion report (`FusedIntention.released`);
- decide: `proact.sim.deciders.Decider.decide(DecisionInputs) -> Decision`;
- present: `proact.planning.Presenter.update(...) -> Presentation` (the joint goal, if new);
- fail-safe: `proact.control.failsafe.FailSafe.update(t, human, state) -> retreat goal | None`:
  while the worker is lost it drives the reference to a retreat pose away from the last known
  region and holds there; after a confirmed re-acquisition the planner takes over again from
  where the arm is, toward the task goal (`Planner.restart`, then the goal);
- plan: `Planner.update(t, q, dq, goal, human)`, `Planner.reference(t)` (or the fail-safe's
  `reference(t)` while it is active);
- track: `Tracker.control(state, q_ref, dq_ref, ddq_ref, dt) -> u_nominal`;
- filter: `proact.control.SafetyFilter.filter(state, human, u_nominal, dt) -> (u, info)`, on
  the estimate's safety balls with every stale part's grown region
  (`SafetyFilter.safety_view`);
- command: `RobotInterface.command(u)`.

The system talks to the world only through `RobotInterface` and `SensorInterface`, so the
same wiring can drive a real arm with a real camera; `SimRobot` and `SimSensor` are the
simulated implementations. Ground truth reaches no stage but `OracleIntention`, which reads
it from a `WorkerTruth` channel that only the oracle's builder hands out.

Slow stages run at a fraction of the control rate (`proact.sim.scenario.RatesConfig`):
perception every `perception_every` ticks, intention every `intention_every` ticks; between
updates the last result is held. Systems are built by `proact.sim.build`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, cast, get_args, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from proact.container import N_BLOCKS
from proact.control import FilterStatus, RobotState, SafetyFilter
from proact.control.failsafe import FailSafe, FailSafeMode
from proact.geometry import Capsules, capsule_distance
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.intention.cue import ReachCue, fuse
from proact.intention.model import OnlineIntentionPredictor
from proact.memory import InsertSource, TrialObservation
from proact.perception.filter import FilterConfig
from proact.perception.held import HeldBlockTracker
from proact.perception.multi import PeopleTracker, TrackerConfig
from proact.perception.objects import ObjectCamera, ObjectFrame, ObjectMap
from proact.perception.sources import RawFrame, SimulatedSensor
from proact.planning.presenter import Presenter
from proact.sim.deciders import Decider, DecisionInputs
from proact.sim.world import World
from proact.task import ProgressTracker
from proact.task.graph import TaskGraph, TaskState

__all__ = [
    "FILTER_STATUSES",
    "N_CLASSES",
    "ExactPerception",
    "FilteredPerception",
    "FusedIntention",
    "Intention",
    "ModelIntention",
    "OracleIntention",
    "Perception",
    "Planner",
    "RobotInterface",
    "SensorFrame",
    "SensorInterface",
    "SimRobot",
    "SimSensor",
    "System",
    "TickInfo",
    "Tracker",
    "WorkerTruth",
    "part_distances",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
N_CLASSES = N_BLOCKS + 1  # 0 other, 1..12 reach block i
FILTER_STATUSES: tuple[str, ...] = get_args(FilterStatus)  # log code = index in this tuple


# ---------------------------------------------------------------------- robot and sensors
class RobotInterface(Protocol):
    """The arm as the system sees it (simulated here; a driver on the real Gen3)."""

    def read(self) -> RobotState: ...

    def command(self, u: FloatArray) -> None:
        """Joint acceleration (dof,) [rad/s^2] to hold for the next control period."""
        ...


@runtime_checkable
class SubSteppedRobot(RobotInterface, Protocol):
    """An arm that also takes commands for part of a control period (`System.filter_substeps`
    > 1 needs one; `SimRobot` is)."""

    def command_for(self, u: FloatArray, fraction: int) -> None:
        """Joint acceleration (dof,) [rad/s^2] to hold for 1 / `fraction` of the next control
        period."""
        ...


@dataclass(frozen=True)
class SensorFrame:
    """What the sensors delivered by time `t` [s] since the last read.

    `frames`: keypoint frames (9, 3) [m] with their capture stamps (NaN rows: not seen), in
    arrival order; `objects` (12, 3) [m]: block positions on the table, exact (NaN: not
    there; all NaN when `detections` are given); `detections`: object detector frames in time
    order (None: this sensor gives the exact `objects` instead); `inserted`: insertions
    detected; `commands`: surfaces the worker commanded (the baseline's button).
    """

    t: float  # [s]
    frames: tuple[RawFrame, ...] = ()
    objects: FloatArray = field(default_factory=lambda: np.full((N_BLOCKS, 3), np.nan))
    inserted: tuple[int, ...] = ()
    commands: tuple[int, ...] = ()
    detections: tuple[ObjectFrame, ...] | None = None


class SensorInterface(Protocol):
    """The cameras (and the worker's command button) as the system sees them."""

    def read(self, t: float) -> SensorFrame: ...


class SimRobot:
    """The simulated arm: the world's double integrator at the physics step.

    `read` gives the world's clock as the state's time; `command` integrates one control
    period (the world's clock is advanced by the episode loop, `proact.sim.rollout`).
    """

    def __init__(self, world: World, control_dt: float, substeps: int) -> None:
        self.world = world
        self.control_dt = control_dt
        self.substeps = substeps

    def read(self) -> RobotState:
        arm = self.world.arm
        return RobotState(arm.q.copy(), arm.dq.copy(), self.world.t)

    def command(self, u: FloatArray) -> None:
        self.world.step_robot(u, self.control_dt, self.substeps)

    def command_for(self, u: FloatArray, fraction: int) -> None:
        if self.substeps % fraction:
            raise ValueError(
                f"SimRobot: {fraction} filter sub-steps do not divide {self.substeps} physics steps"
            )
        self.world.step_robot(u, self.control_dt / fraction, self.substeps // fraction)


class SimSensor:
    """Simulated sensing: the episode pushes the truth in each tick, `read` returns what is seen.

    Keypoints go through `proact.perception.SimulatedSensor` (noise, latency, drops, misses,
    glitches) unless `sensor` is None (exact: each tick's truth is one frame, no delay).
    Blocks and insertions go through `camera` (`proact.perception.ObjectCamera`: detector
    frames at its rate and latency, hand occlusion, missed and false detections and
    insertions); without a camera they are passed on exactly.
    """

    def __init__(self, sensor: SimulatedSensor | None, camera: ObjectCamera | None = None) -> None:
        self.sensor = sensor
        self.camera = camera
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
        self._commands.extend(commands)
        if self.camera is not None:
            self.camera.observe(t, objects, keypoints, inserted)
            return
        self._objects = objects
        self._inserted.extend(inserted)

    def read(self, t: float) -> SensorFrame:
        if self.camera is not None:
            detections, reports = self.camera.read(t)
            frame = SensorFrame(
                t,
                tuple(self._frames),
                inserted=tuple(r.block for r in reports),
                commands=tuple(self._commands),
                detections=detections,
            )
        else:
            frame = SensorFrame(
                t, tuple(self._frames), self._objects, tuple(self._inserted), tuple(self._commands)
            )
        self._frames.clear()
        self._inserted.clear()
        self._commands.clear()
        return frame


# ---------------------------------------------------------------------- perception stages
class Perception(Protocol):
    """Keypoint frames -> the human estimate, and the keypoints it believes (for intention).

    `step` takes the frames that arrived by `t` [s] and returns the estimate at `t`; with no
    frames it keeps the last estimate (aged by the implementation if it ages estimates); NaN
    keypoints (not seen) never raise. `estimate(t)` is the estimate at a time `t` at or after
    the last step's (the time the command applies).
    """

    def step(self, t: float, frames: tuple[RawFrame, ...]) -> HumanEstimate: ...

    def take(self, t: float, frames: tuple[RawFrame, ...], *, ahead: float | None = None) -> None:
        """`step` without returning (or building) the estimate at `t`: what the tick calls,
        which uses `estimate` at the time its command applies (`ahead` [s], a hint: the
        implementation may prepare that estimate now). Later calls give what they give
        after `step`."""
        ...

    def estimate(self, t: float) -> HumanEstimate: ...

    def keypoints_now(self, t: float) -> FloatArray:
        """(9, 3) [m] the keypoints believed at `t` [s] (NaN: unknown)."""
        ...


class FilteredPerception:
    """`proact.perception.PeopleTracker`: one `KeypointFilter` per person (gating, Kalman
    smoothing, bounds, staleness); a second skeleton is a second person (an obstacle too,
    parts ``head#1``, ...), never a silent switch of the worker's track."""

    def __init__(self, config: FilterConfig, body: BodyModel | None = None) -> None:
        self.filter = PeopleTracker(TrackerConfig(filter=config), body)

    def step(self, t: float, frames: tuple[RawFrame, ...]) -> HumanEstimate:
        return self.filter.step(t, frames)

    def take(self, t: float, frames: tuple[RawFrame, ...], *, ahead: float | None = None) -> None:
        self.filter.take(t, frames, ahead=ahead)

    def estimate(self, t: float) -> HumanEstimate:
        return self.filter.estimate(t)

    def keypoints_now(self, t: float) -> FloatArray:
        return np.asarray(self.filter.keypoints(t).position)


@dataclass
class ExactPerception:
    """Ground truth: the newest frame's capsules, velocities by finite differences, no bounds.

    Without frames the last estimate is kept as it was; `estimate(t)` is that estimate (the
    truth arrives without delay: nothing to predict).
    """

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

    def take(self, t: float, frames: tuple[RawFrame, ...], *, ahead: float | None = None) -> None:
        del ahead  # nothing to prepare: the estimate is the newest frame's at any time
        self.step(t, frames)  # the truth's estimate is its newest frame's, built here

    def estimate(self, t: float) -> HumanEstimate:
        del t
        return self._estimate

    def keypoints_now(self, t: float) -> FloatArray:
        return self._keypoints


# ---------------------------------------------------------------------- intention stages
class Intention(Protocol):
    """Class probabilities (13,) (0 other, i reaching block i) at time `t` [s] from the
    perceived keypoints (9, 3) [m] and the blocks on the table (12, 3) [m] (NaN: not seen)."""

    def update(self, t: float, keypoints: FloatArray, objects: FloatArray) -> FloatArray: ...


@dataclass
class ModelIntention:
    """A trained `proact.intention` classifier, streamed (`OnlineIntentionPredictor`)."""

    predictor: OnlineIntentionPredictor

    def update(self, t: float, keypoints: FloatArray, objects: FloatArray) -> FloatArray:
        return np.asarray(self.predictor.update(t, keypoints, objects))


@dataclass
class WorkerTruth:
    """The simulated worker's true intention this tick (0 other, i reaching block i).

    Written by the episode loop before each tick; read by `OracleIntention` only (the oracle's
    builder is the only one that hands this channel to a system).
    """

    intention: int = 0


@dataclass
class OracleIntention:
    """The true intention as a one-hot distribution, read from the worker's `truth` channel.

    Meant to run every control tick (the oracle system's `intention_every` is 1); keypoints
    and blocks are ignored.
    """

    truth: WorkerTruth

    def update(self, t: float, keypoints: FloatArray, objects: FloatArray) -> FloatArray:
        del t, keypoints, objects
        return np.eye(N_CLASSES)[self.truth.intention]


@dataclass
class FusedIntention:
    """The network (`ModelIntention`) fused with the early reach-direction cue
    (`proact.intention.cue`): only perceived inputs, the keypoints and blocks the network sees
    and the task state the `progress` tracker believes (its allowed blocks are the cue's
    candidates: surfaces not done, one surface at a time)."""

    network: ModelIntention
    cue: ReachCue
    graph: TaskGraph
    progress: ProgressTracker
    _candidates: dict[int, BoolArray] = field(default_factory=dict)  # state index -> (12,)
    _release_streak: int = 0

    def candidates(self, state: TaskState) -> BoolArray:
        """(12,) the blocks whose operation the task graph allows in `state`."""
        got = self._candidates.get(state.index)
        if got is None:
            ops = [self.graph.operation_of_intention(b) for b in range(1, N_BLOCKS + 1)]
            got = np.array(
                [op is not None and self.graph.violation(state, op) is None for op in ops]
            )
            self._candidates[state.index] = got
        return got

    def update(self, t: float, keypoints: FloatArray, objects: FloatArray) -> FloatArray:
        p = self.network.update(t, keypoints, objects)
        ll = self.cue.update(t, keypoints, objects, self.candidates(self.progress.state))
        return fuse(p, ll)

    def released(self, held: int | None, objects: FloatArray, probs: FloatArray) -> int | None:
        """The held block, if this frame's reach shows the hand is free of it
        (`ReachCueConfig.release`): `held` is the last block of the surface believed in
        progress, not on the table (`objects` (12, 3) [m], NaN: not seen), the hand moves
        (the cue's gate >= `release_gate`) and `probs` (13,) put >= `release_threshold` on
        blocks of other surfaces on the table, on `release_k` consecutive frames. Else None.
        Call once per intention frame, after `update`."""
        cfg = self.cue.config
        block = self._release_block(held, objects)
        if not cfg.release or block is None or self.cue.gate < cfg.release_gate:
            self._release_streak = 0
            return None
        on_table: BoolArray = np.asarray(np.isfinite(objects).all(axis=1))
        mine = set(self._group_blocks(block))
        other = [b for b in range(1, N_BLOCKS + 1) if on_table[b - 1] and b not in mine]
        mass = float(np.sum(probs[other])) if other else 0.0
        self._release_streak = self._release_streak + 1 if mass >= cfg.release_threshold else 0
        if self._release_streak >= cfg.release_k:
            self._release_streak = 0
            return block
        return None

    def _group_blocks(self, block: int) -> list[int]:
        """The blocks (intention classes) of the operations of `block`'s group."""
        g = self.graph
        op = g.operation_of_intention(block)
        grp = next((k for k in g.groups if op in k.operations), None)
        if grp is None:
            return [block]
        return [b for b in range(1, N_BLOCKS + 1) if g.operation_of_intention(b) in grp.operations]

    def _release_block(self, held: int | None, objects: FloatArray) -> int | None:
        """`held` if it is the one operation left of the group in progress and off the table."""
        if held is None or not 1 <= held <= N_BLOCKS or np.isfinite(objects[held - 1]).all():
            return None
        g, state = self.graph, self.progress.state
        gid = g.group_in_progress(state)
        if gid is None:
            return None
        left = [op for op in g.group(gid).operations if op not in state.done]
        return held if left == [g.operation_of_intention(held)] else None


# ---------------------------------------------------------------------- plan, track
class Planner(Protocol):
    """Goal -> a reference trajectory (`proact.planning.Replanner`, `InterpolationPlanner`)."""

    def update(
        self, t: float, q: FloatArray, dq: FloatArray, goal: FloatArray | None, human: HumanEstimate
    ) -> None: ...

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q_ref, dq_ref, ddq_ref) (dof,) each at time `t` [s]."""
        ...

    def restart(self, t: float, q: FloatArray, dq: FloatArray) -> None:
        """Drop the current reference and hold q from `t` [s] (another stage drove the arm)."""
        ...


class Tracker(Protocol):
    """Reference -> nominal joint acceleration (`proact.control.PDTracker`)."""

    def control(
        self,
        state: RobotState,
        q_ref: FloatArray,
        dq_ref: FloatArray | None = None,
        ddq_ref: FloatArray | None = None,
        dt: float | None = None,
    ) -> FloatArray: ...


def without_bounds(e: HumanEstimate) -> HumanEstimate:
    """`e` with its position and velocity bounds set to zero (the planner's nominal view)."""
    if not e.valid:
        return e
    n = len(e.capsules)
    assert e.lost is not None
    # A checked estimate without its bounds is a checked estimate: no re-validation (per tick).
    return HumanEstimate._trusted(
        e.capsules,
        e.vel_a,
        e.vel_b,
        np.zeros(n),
        np.zeros(n),
        e.valid,
        e.stamp,
        e.age,
        e.capsules.a,
        e.capsules.b,
        e.lost,
        person=e.person,
    )


# ---------------------------------------------------------------------- the tick
@dataclass(frozen=True)
class TickInfo:
    """What the system did in one tick (logged)."""

    u_nominal: FloatArray  # (dof,) [rad/s^2]
    u: FloatArray  # (dof,) [rad/s^2] after the safety filter
    filter_status: int  # index in FILTER_STATUSES
    filter_modified: bool  # u differs from u_nominal
    phi: float  # [m^2] largest safety index over avoided pairs (NaN when not computed)
    probs: FloatArray | None  # (13,) intention probabilities (last update); None: no intention
    goal_surface: int  # 0: none yet
    alert: bool
    replanned: bool
    estimate_lost: bool = False  # no usable data for lost_after (or nothing seen yet)
    failsafe: int = 0  # `FailSafeMode` value of the tick
    n_hazard: int = 0  # safety-filter rows reported as hazards
    n_people: int = 0  # people in the estimate
    n_tracked: int = 0  # operations done in the tracked task state


@dataclass
class System:
    """The robot side of the co-assembly: the stages of one tick (module docstring)."""

    perception: Perception
    intention: Intention | None  # None: the system predicts nothing (baseline, scripted)
    decider: Decider
    presenter: Presenter
    planner: Planner
    tracker: Tracker
    safety: SafetyFilter
    progress: ProgressTracker
    control_dt: float  # [s]
    perception_every: int = 1
    intention_every: int = 1
    held: HeldBlockTracker = field(default_factory=HeldBlockTracker)
    plan_with_bounds: bool = False  # else the planner sees the estimate without its bounds
    failsafe: FailSafe | None = None  # None: no fail-safe stage (the filter alone)
    # perceived objects: detector frames -> blocks on the table (None: the sensor's exact table)
    objects: ObjectMap | None = None
    # every insertion observation given to the progress tracker, in order: (block, source
    # "reported" / "inferred", accepted by the tracker); retracted blocks, in order
    insert_log: list[tuple[int, str, bool]] = field(default_factory=list)
    retracted: list[int] = field(default_factory=list)
    # (t [s], block, "table" / "hand"): when and why each retraction was made (counted in
    # meta["objects"])
    retractions: list[tuple[float, int, str]] = field(default_factory=list)
    # what the robot saw of the worker, for its memory across trials (`observation`): accepted
    # insertions (t [s], block, source) and blocks seen leaving the table (t [s], block)
    accepted_log: list[tuple[float, int, InsertSource]] = field(default_factory=list)
    pickup_log: list[tuple[float, int]] = field(default_factory=list)
    _reported: dict[int, float] = field(default_factory=dict)  # block -> report time [s]
    # safety-filter steps per control tick (`RatesConfig.filter_substeps`): with k > 1 the
    # filter runs k times a tick on the arm's state at each sub-step and the estimate predicted
    # to each sub-step's end, holding the tick's PD command (plan and PD unchanged)
    filter_substeps: int = 1
    _tick: int = 0
    _estimate: HumanEstimate = field(default_factory=HumanEstimate.none)
    _probs: FloatArray = field(default_factory=lambda: np.eye(N_CLASSES)[0])
    _command: int | None = None
    _objects: FloatArray = field(default_factory=lambda: np.full((N_BLOCKS, 3), np.nan))
    _task_goal: FloatArray | None = None  # the last task goal (presentation) sent or held
    _resend: bool = False  # hand the task goal to the planner again (the fail-safe ended)

    @property
    def estimate(self) -> HumanEstimate:
        return self._estimate

    @property
    def backoff(self) -> float:
        """[m] how far presentations are moved back for this worker (`Presenter.backoff`)."""
        return self.presenter.backoff

    def tick(self, robot: RobotInterface, sensor: SensorInterface) -> TickInfo:
        """Run one control tick: read, perceive, intend, decide, present, fail-safe, plan, track,
        filter, command."""
        # read
        state = robot.read()
        t = state.t
        # perceive, intend (at their rates)
        perceived = self._perceive(t, sensor)
        self._estimate = self.perception.estimate(t + self.control_dt)
        new_frame = self._intend(t)
        self._tick += 1
        # decide
        inputs = DecisionInputs(
            self._probs, self.progress.state, self._command, new_frame, self.held.held
        )
        decision = self.decider.decide(inputs)
        # present
        shown = self.presenter.update(t, decision.goal_surface, state.q, self._estimate, perceived)
        # fail-safe
        mode = self._fail_safe(t, state)
        # plan
        if mode is None:
            human_plan = self._estimate if self.plan_with_bounds else without_bounds(self._estimate)
            self.planner.update(t, state.q, state.dq, self._goal(shown.goal), human_plan)
            q_ref, dq_ref, ddq_ref = self.planner.reference(t + self.control_dt)
        else:
            self._task_goal = self._task_goal if shown.goal is None else shown.goal
            assert self.failsafe is not None
            q_ref, dq_ref, ddq_ref = self.failsafe.reference(t + self.control_dt)
        # track
        u_nom = self.tracker.control(state, q_ref, dq_ref, ddq_ref, dt=self.control_dt)
        # filter, command
        if self.filter_substeps == 1:
            u, info = self.safety.filter(state, self._estimate, u_nom, self.control_dt)
            self.presenter.record_filter(info.status, info.fights)
            robot.command(u)
            status, modified, phi, n_hazard = (
                info.status,
                info.modified,
                info.phi_max,
                info.n_hazard,
            )
        else:
            u, status, modified, phi, n_hazard = self._filter_substeps(robot, state, u_nom)
        return TickInfo(
            u_nom,
            np.asarray(u),
            FILTER_STATUSES.index(status),
            bool(modified),
            float(phi) if np.isfinite(phi) else float("nan"),
            self._probs if self.intention is not None else None,
            shown.surface,
            decision.alert,
            shown.solved,
            bool(self._estimate.lost),
            int(self.failsafe.mode) if self.failsafe is not None else 0,
            int(n_hazard),
            self._estimate.n_people,
            len(self.progress.state.done),
        )

    def _filter_substeps(
        self, robot: RobotInterface, state: RobotState, u_nom: FloatArray
    ) -> tuple[FloatArray, FilterStatus, bool, float, int]:
        """The filter at `filter_substeps` k sub-steps of dt = control_dt / k [s]: sub-step i
        reads the arm, asks perception for the estimate at t + (i + 1) dt (the same data,
        predicted, bounds grown; the last is the tick's estimate) and commands its u for dt.
        Returns the first sub-step's u (logged as the tick's), the most severe status (order of
        `FILTER_STATUSES`), whether any sub-step modified the command, the largest index and
        the most hazards."""
        k = self.filter_substeps
        if not isinstance(robot, SubSteppedRobot):
            raise TypeError(
                f"System.filter_substeps = {k} needs a robot with command_for "
                f"({type(robot).__name__} has none)"
            )
        dt = self.control_dt / k
        t = state.t
        u_first: FloatArray | None = None
        worst, modified, fight, phi, n_hazard = 0, False, False, -np.inf, 0
        for i in range(k):
            s = state if i == 0 else robot.read()
            s = RobotState(s.q, s.dq, t + i * dt)
            est = self._estimate if i == k - 1 else self.perception.estimate(t + (i + 1) * dt)
            u, info = self.safety.filter(s, est, u_nom, dt)
            robot.command_for(u, k)
            if u_first is None:
                u_first = np.asarray(u)
            worst = max(worst, FILTER_STATUSES.index(info.status))
            modified = modified or bool(info.modified)
            fight = fight or info.fights
            phi = max(phi, float(info.phi_max))
            n_hazard = max(n_hazard, int(info.n_hazard))
        status = cast(FilterStatus, FILTER_STATUSES[worst])
        self.presenter.record_filter(status, fight)
        assert u_first is not None
        return u_first, status, modified, phi, n_hazard

    def _fail_safe(self, t: float, state: RobotState) -> FailSafeMode | None:
        """The fail-safe's mode while it drives the arm, else None. On its hand-back the
        planner restarts from the arm's state (its old reference is stale)."""
        if self.failsafe is None:
            return None
        was_active = self.failsafe.active
        self.failsafe.update(t, self._estimate, state)
        if self.failsafe.active:
            return self.failsafe.mode
        if was_active:
            self.planner.restart(t, state.q, state.dq)
            self._resend = True
        return None

    def _goal(self, shown: FloatArray | None) -> FloatArray | None:
        """The goal for the planner: the presentation's new one, or, once on resuming after
        the fail-safe, the last task goal (sent before or held back during the retreat)."""
        if shown is not None:
            self._task_goal, self._resend = shown, False
            return shown
        if self._resend:
            self._resend = False
            return self._task_goal
        return None

    def _perceive(self, t: float, sensor: SensorInterface) -> bool:
        """On perception ticks: read the sensors, update the estimate, the held block, the task
        progress and the last command. Returns whether this was a perception tick."""
        if self._tick % self.perception_every != 0:
            return False
        frame = sensor.read(t)
        # the tick then asks for the estimate at t + control_dt (the same float): prepared here
        self.perception.take(t, frame.frames, ahead=t + self.control_dt)
        objects = frame.objects
        if self.objects is not None and frame.detections is not None:
            objects = self.objects.update(frame.detections, self.perception.keypoints_now(t))
        held_before = self.held.held
        held = self.held.update(objects, frame.inserted)
        if held is not None and held != held_before:
            self.pickup_log.append((t, held))
        self._objects = objects
        for b in frame.inserted:
            self._observe_insert(t, b, "reported")
        for b in self.held.inferred:
            self._observe_insert(t, b, "inferred")
        if self.objects is not None:
            om = self.objects
            for b, tr in list(self._reported.items()):
                on_table, in_hand = om.seen_since(b, tr), om.in_hand(b)
                if not (on_table or in_hand):
                    continue
                # reported inserted, yet seen on the table since, or in a hand again and
                # again: the report was false, and so was every earlier one of it
                del self._reported[b]
                om.unwatch(b)
                if self.progress.retract(b):
                    self.retracted.append(b)
                    self.retractions.append((t, b, "table" if on_table else "hand"))
                    while self.progress.retract(b):
                        pass
                if in_hand and not on_table:
                    self.held.hold(b)
        if frame.commands:
            self._command = frame.commands[-1]
        return True

    def _observe_insert(self, t: float, block: int, source: InsertSource) -> None:
        """One insertion observation for the progress tracker, logged in `insert_log`."""
        res = self.progress.update(block)
        self.insert_log.append((block, source, res.accepted))
        if res.accepted or block in self._reported:
            # accepted, or a second report of a block believed in: the first was false (the
            # block was still out) and this one is the news; its in-hand test starts now
            self._reported[block] = t
            if self.objects is not None:
                self.objects.watch(block, t)
        if res.accepted:
            self.accepted_log.append((t, block, source))

    def observation(self) -> TrialObservation:
        """What the system observed of the worker so far (`proact.memory.TrialObservation`):
        the insertions the progress tracker accepted, the retracted blocks, the pickups."""
        return TrialObservation(
            tuple((float(t), int(b), src) for t, b, src in self.accepted_log),
            tuple(int(b) for b in self.retracted),
            tuple((float(t), int(b)) for t, b in self.pickup_log),
        )

    def _intend(self, t: float) -> bool:
        """On intention ticks: new class probabilities. Returns whether they are new."""
        if self._tick % self.intention_every != 0:
            return False
        if self.intention is not None:
            keypoints = self.perception.keypoints_now(t)
            self._probs = self.intention.update(t, keypoints, self._objects)
            if isinstance(self.intention, FusedIntention) and self.objects is not None:
                # with perceived objects, a reach that frees the hand recovers a missed
                # insertion report (its in-hand test, started here, takes a wrong one back)
                b = self.intention.released(self.held.held, self._objects, self._probs)
                if b is not None:
                    self.held.update(self._objects, (b,))
                    self._observe_insert(t, b, "inferred")
        return True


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
