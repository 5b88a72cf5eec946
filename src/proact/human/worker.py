"""Simulated workers: generative models of upper-body keypoints doing the co-assembly task.

A `SimulatedWorker(params, mode)` implements the `proact.human.scene.Worker` protocol: each
tick it reads a `SceneView` and returns a `WorkerStep` with its (9, 3) keypoints (order
`proact.human.body.KEYPOINTS`, world frame), its true intention and the events it caused.

The task, per block: reach for the block, grasp, carry it to the container, insert when the
block's surface faces the worker and the container is settled, go on. One surface at a time
(the worker finishes a surface before starting the next). When the container is not ready
the worker waits: holding the block in front of the body (proactive mode) or with the hands
at rest (baseline mode, before picking).

Modes (the paper's two conditions):

- ``"proactive"``: the worker just reaches for the block it wants; the robot must follow.
- ``"baseline"``: at the start of each surface the worker commands the robot (event
  ``command`` with the surface, after a reaction/operation delay drawn around
  `WorkerParams.command_delay`), then waits until the container shows that surface and is
  settled, then picks the block (the paper's operator controlled the robot manually).

Movement model: every hand movement is a minimum-jerk `Segment` whose duration follows Fitts'
law scaled by the worker's speed, with log-normal trial-to-trial variability, a random
via-point offset (path curvature) and end-point scatter; the trunk leans as far as needed to
reach (and, for a ``"proactive"`` posture, toward the container while inserting); hip sway and
the free arm's drift on the table are Ornstein-Uhlenbeck processes; elbows follow from a
two-link IK with the shoulder on the trunk. Every random draw comes from the generator given
to `reset`, so the same seed and the same scene give the same trajectory bit for bit.

The task is a stage machine over the `Stage` literal: a table (`_STAGES`) gives each stage
its handler, a short method that checks whether the stage is over and starts the next.

Geometry (defaults; world frame and scene: `proact.layout`; body: `BodyDims`; where the hands
go and how the trunk leans: `WorkerGeometry`). Stature 1.75 m at a 0.95 m standing bench:
mid-hip at x = 1.50 m (the population stands 0-0.1 m farther, never closer), shoulders 0.47 m
above the table top and 0.18 m either side, arms 0.33 + 0.26 m; hands rest at the table edge,
x = 1.34 m; blocks lie at x ~ 1.14 m (`proact.layout.sample_block_layout`). The idealised
container is shown with its centre at (0.65, 0, 0.35) m, front face at x = 0.75 m. Inserting,
the wrist is 0.25 m in front of the hole (plus 0.15 (1.75 - stature) for shorter conservative
workers) with the elbow held out to the side. Measured against the container capsule and a
crude arm (tests/human/test_worker_task.py, statures 1.55 / 1.75 / 1.95 m), the avoided parts
of an upright ("conservative") worker stay outside d_min = 0.35 m while inserting: upper arm
>= 0.36 m (the binding part: the margin is ~1-2 cm), head >= 0.45 m, torso >= 0.49 m, free arm
>= 0.40 m. The ``"proactive"`` posture leans the trunk ~0.55 rad while carrying and inserting:
head 0.15-0.18 m and torso 0.25-0.31 m from the container, i.e. ~0.3 m closer and inside d_min
(what triggers the safety controller in the paper). Leaning down to the table for a block, tall
workers (1.95 m) bring the head to ~0.29 m of the container; the others stay outside.

Elsewhere: `proact.human.scripted.ScriptedWorker` plays back any keypoint array;
`proact.sim.ideal.standalone_rollout` runs a worker against an idealised robot without the
simulator (training data, timing calibration) and `proact.sim.metrics.task_times` times it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from proact.config import Config
from proact.container import (
    N_BLOCKS,
    N_SURFACES,
    ContainerModel,
    surface_of_block,
)
from proact.errors import ConfigError
from proact.human.body import KEYPOINTS
from proact.human.motion import BodyDims, Segment, elbow_position, movement_time, trunk_keypoints
from proact.human.scene import OTHER, EventKind, SceneView, WorkerEvent, WorkerStep
from proact.layout import STAND_X, STAND_Y

__all__ = ["Mode", "SimulatedWorker", "Stage", "WorkerGeometry", "WorkerParams"]

FloatArray = NDArray[np.float64]
Mode = Literal["proactive", "baseline"]


class WorkerParams(Config):
    """One worker's individual parameters (all SI units; frozen, validated)."""

    handedness: Literal["right", "left"] = "right"
    stature: float = Field(1.75, ge=1.45, le=2.05)  # [m] scales every body dimension
    table_height: float = Field(0.95, ge=0.6, le=1.1)  # [m] floor to table top
    posture: Literal["conservative", "proactive"] = "conservative"
    lean_rest: float = Field(0.06, ge=0.0, le=0.5)  # [rad] trunk flexion at rest
    # [rad] trunk flexion while inserting, posture "proactive" (leaning in)
    lean_insert_proactive: float = Field(0.55, ge=0.0, le=0.9)
    stand_x: float = Field(STAND_X, ge=0.9, le=1.8)  # [m] mid-hip x
    stand_y: float = Field(STAND_Y, ge=-0.5, le=0.5)  # [m] mid-hip y

    # Timing. Durations of movements: Fitts' law a + b log2(D/W + 1), divided by `speed`,
    # times a log-normal factor with sigma `duration_cv`.
    speed: float = Field(1.0, gt=0.3, le=3.0)
    fitts_a: float = Field(0.45, ge=0.0, le=2.0)  # [s]
    fitts_b: float = Field(0.17, ge=0.0, le=1.0)  # [s/bit]
    duration_cv: float = Field(0.12, ge=0.0, le=0.6)
    # Dwell means [s] (each drawn log-normal with sigma `dwell_cv`).
    grasp_time: float = Field(0.5, ge=0.05, le=5.0)
    insert_time: float = Field(0.75, ge=0.05, le=5.0)  # aligning and pushing the block in
    think_time: float = Field(0.3, ge=0.0, le=5.0)  # between blocks
    command_delay: float = Field(1.05, ge=0.1, le=5.0)  # baseline: deciding and operating
    dwell_cv: float = Field(0.25, ge=0.0, le=1.0)

    # Path shape.
    curvature: float = Field(0.04, ge=0.0, le=0.2)  # [m] sd of the via-point offset
    endpoint_sd: float = Field(0.008, ge=0.0, le=0.05)  # [m] sd of the end-point scatter
    insert_standoff: float = Field(0.25, ge=0.08, le=0.4)  # [m] wrist in front of the hole
    approach_distance: float = Field(0.10, ge=0.02, le=0.3)  # [m] extra, before pushing in

    # Preferences.
    surface_order: tuple[int, int, int, int] | None = None  # habit; None: random per episode
    block_order: Literal["habit", "random", "nearest"] = "random"
    block_habit: tuple[int, int, int] = (0, 1, 2)  # hole indices in the habitual order
    p_return_rest: float = Field(0.25, ge=0.0, le=1.0)  # hand back to rest between blocks

    # Body motion noise.
    sway_sd: float = Field(0.012, ge=0.0, le=0.1)  # [m] hip sway
    sway_tau: float = Field(1.5, gt=0.05, le=20.0)  # [s]
    free_arm_sd: float = Field(0.012, ge=0.0, le=0.1)  # [m] free wrist drift
    free_arm_moves: float = Field(0.15, ge=0.0, le=2.0)  # [1/s] rate of free-arm adjustments

    # Disturbances: probability per block (0 = off).
    p_change_mind: float = Field(0.0, ge=0.0, le=1.0)
    p_early_start: float = Field(0.0, ge=0.0, le=1.0)
    p_touch: float = Field(0.0, ge=0.0, le=1.0)
    p_wrong_block: float = Field(0.0, ge=0.0, le=1.0)
    p_hesitate: float = Field(0.0, ge=0.0, le=1.0)

    @field_validator("surface_order")
    @classmethod
    def _perm4(cls, v: tuple[int, int, int, int] | None) -> tuple[int, int, int, int] | None:
        if v is not None and sorted(v) != [1, 2, 3, 4]:
            raise ValueError("must be a permutation of the surfaces 1, 2, 3, 4")
        return v

    @field_validator("block_habit")
    @classmethod
    def _perm3(cls, v: tuple[int, int, int]) -> tuple[int, int, int]:
        if sorted(v) != [0, 1, 2]:
            raise ValueError("must be a permutation of the hole indices 0, 1, 2")
        return v

    @property
    def side(self) -> float:
        """+1 for a right-handed worker, -1 for a left-handed one (mirror in y)."""
        return 1.0 if self.handedness == "right" else -1.0

    @property
    def dims(self) -> BodyDims:
        return BodyDims.from_stature(self.stature, self.table_height)


def _canon(p: FloatArray, side: float) -> FloatArray:
    """World <-> canonical frame (y times the side sign); its own inverse. Works on (..., 3)."""
    if side > 0:
        return p
    q = np.array(p, dtype=np.float64, copy=True)
    q[..., 1] *= -1.0
    return q


_ROW = {n: i for i, n in enumerate(KEYPOINTS)}


Stage = Literal[
    "idle",  # timed: at rest before the first block
    "think",  # timed: between blocks
    "command",  # timed (baseline): deciding and operating the robot, then commands `surface`
    "wait_robot",  # baseline: empty hands until the container shows `surface`, settled
    "reach",  # hand to `block` (a change of mind switches the target mid-way)
    "reach_to_pause",  # hand to the hesitation point on the way to `block`
    "hesitate",  # timed: paused mid-reach
    "grasp",  # timed: closing the hand on `block`
    "lift",  # a wrong block: lifting it
    "put_back",  # a wrong block: putting it back where it was
    "to_hold",  # holding the block near the body until the container is ready
    "carry",  # to the approach point in front of the hole (waits there until ready)
    "push",  # approach point -> hole
    "insert",  # timed: pushing the block in (holds until the container is ready)
    "retract",  # hand back to the approach point after inserting
    "return",  # no blocks left: hand to rest
    "rest",  # done (unless blocks come back)
    "touch_out",  # free hand toward the robot
    "touch_hold",  # timed: free hand on the robot
    "touch_back",  # free hand back to rest
]
# Stages that last until `_StageState.until`; the others end on a condition.
_TIMED: frozenset[Stage] = frozenset(
    ("idle", "think", "command", "grasp", "insert", "hesitate", "touch_hold")
)


@dataclass
class _StageState:
    """What the worker is doing now: a stage that ends at `until` [s] or on a condition."""

    name: Stage
    until: float = math.inf  # [s]
    block: int | None = None  # the block it concerns
    surface: int | None = None  # the surface it concerns ("command", "wait_robot")


@dataclass(frozen=True)
class WorkerGeometry:
    """Where the worker puts its hands and how it leans, relative to its own body.

    Canonical frame (`_canon`: the working hand on +y), the table top at z = 0. Lengths [m],
    angles [rad]; lengths marked "scaled" are for a worker of `nominal_stature` and scale
    with stature (the body itself: `proact.human.motion.BodyDims`; where it stands:
    `WorkerParams.stand_x`, `stand_y`, defaults from `proact.layout`).
    """

    nominal_stature: float = 1.75  # [m] the stature that the scaled lengths are for
    target_width: float = 0.05  # [m] Fitts target width of a block / the hole approach region
    # Hands at rest on the table edge: in front of the mid-hip, either side, above the table
    # (a worker who cannot reach it upright lets the hands hang: `_lean_for`, rest).
    rest_forward: float = 0.16  # [m]
    rest_half_width: float = 0.17  # [m] scaled
    rest_height: float = 0.03  # [m]
    # Holding a block near the body while the container is not ready.
    hold_forward: float = 0.34  # [m] in front of the mid-hip
    hold_y: float = 0.10  # [m] toward the working side
    hold_height: float = 0.20  # [m] scaled
    grasp_offset: tuple[float, float, float] = (0.05, 0.0, 0.06)  # [m] wrist - block centre
    lift_height: float = 0.08  # [m] a wrong block is lifted this much
    put_back_depth: float = 0.01  # [m] and put back this much below where it was grasped
    # Not shown yet: hover in front of the container centre at its half width [m].
    hover_distance: float = 0.5 * ContainerModel().width
    # [m/m] a conservative worker shorter than nominal adds this standoff per metre shorter
    standoff_per_stature: float = 0.15
    # Leaning for a target: the hip shifts toward it (gain times the lateral offset from the
    # working shoulder, limited), the trunk turns toward it (gain times its bearing, the
    # forward distance at least `twist_min_forward`, limited) and flexes in `lean_step`s
    # until the shoulder is within `reach_fraction` of the arm's reach, at most `lean_max`.
    hip_shift_gain: float = 0.7
    hip_shift_min: float = -0.28  # [m]
    hip_shift_max: float = 0.12  # [m]
    twist_gain: float = 0.5
    twist_min_forward: float = 0.05  # [m]
    twist_max: float = 0.6  # [rad]
    lean_step: float = 0.025  # [rad]
    lean_max: float = 0.8  # [rad]
    reach_fraction: float = 0.95
    # Head pitch: looking down (at rest, or at targets below `low_target_height`), reaching
    # higher, inserting.
    head_pitch_down: float = 0.35  # [rad]
    head_pitch_reach: float = 0.2  # [rad]
    head_pitch_insert: float = 0.0  # [rad]
    low_target_height: float = 0.15  # [m]
    free_shift_sd: float = 0.03  # [m] the free hand's occasional repositioning on the table
    # Touch: without robot capsules, the free hand goes this far from its rest [m]; at a
    # capsule, the wrist stops `touch_wrist_gap` outside its surface (the fingertips on it).
    touch_offset: tuple[float, float, float] = (-0.3, 0.0, 0.2)
    touch_wrist_gap: float = 0.12  # [m]
    min_wrist_height: float = 0.02  # [m] the free wrist never goes below the table top


@dataclass
class _Plan:
    """Per-block decisions drawn when the block is chosen."""

    block: int
    wrong: int | None = None
    change_to: int | None = None
    change_frac: float = 0.5
    hesitate: float = 0.0  # [s] pause length, 0 = none
    hesitate_frac: float = 0.5
    early: bool = False
    touch: bool = False


class SimulatedWorker:
    """A simulated worker (module docstring); `mode` is ``"proactive"`` or ``"baseline"``.

    Its task is a stage machine: each tick, the current `Stage`'s handler (`_STAGES`) checks
    whether the stage is over and, if so, starts the next one; several may end in one tick.
    """

    def __init__(
        self,
        params: WorkerParams | None = None,
        mode: Mode = "proactive",
        *,
        geometry: WorkerGeometry | None = None,
    ) -> None:
        if mode not in ("proactive", "baseline"):
            raise ConfigError(
                f"SimulatedWorker: mode must be 'proactive' or 'baseline', got {mode!r}"
            )
        self.params = params if params is not None else WorkerParams()
        self.mode: Mode = mode
        self.geometry = geometry if geometry is not None else WorkerGeometry()
        g = self.geometry
        self._grasp_offset = np.array(g.grasp_offset)
        self._lift = np.array([0.0, 0.0, g.lift_height])
        self._put_back = np.array([0.0, 0.0, -g.put_back_depth])
        self._touch_offset = np.array(g.touch_offset)
        self._dims = self.params.dims
        self._side = self.params.side
        self._rng = np.random.default_rng(0)
        self._reset_state()

    # ------------------------------------------------------------------ set-up
    def _reset_state(self) -> None:
        p, d, g = self.params, self._dims, self.geometry
        self._t = 0.0
        self._hip0 = np.array([p.stand_x, p.stand_y * self._side, d.hip_height])
        rest_y = g.rest_half_width * p.stature / g.nominal_stature
        self._rest_work = np.array([p.stand_x - g.rest_forward, rest_y, g.rest_height])
        self._rest_free = np.array([p.stand_x - g.rest_forward, -rest_y, g.rest_height])
        self._ou = np.zeros(6)  # OU states: hip dx, dy [m], flexion [rad]; free wrist xyz [m]
        self._sway = self._ou[:3]
        self._free_jit = self._ou[3:]
        self._noise_dt = -1.0
        self._noise_a = np.zeros(6)
        self._noise_b = np.zeros(6)
        self._dom = Segment.hold(0.0, self._rest_work)
        self._free = Segment.hold(0.0, self._rest_free)
        self._post = Segment.hold(0.0, self._rest_posture())
        self._stage = _StageState("idle", 0.0)
        self._plan: _Plan | None = None
        self._held: int | None = None
        self._surface: int | None = None  # surface being worked on
        self._commanded: int | None = None
        self._surface_order: tuple[int, ...] = (1, 2, 3, 4)
        self._events: list[WorkerEvent] = []
        self._intention = OTHER
        self._phase = "idle"
        self._done = False
        self._free_touch = False
        self._carry_goal = np.zeros(3)
        self._held_from = np.zeros(3)  # grasp target of the held block (canonical)
        self._push_hole = np.zeros(3)  # insertion wrist target now
        self._push_origin = np.zeros(3)  # insertion wrist target when the push began
        self._lean_scale = 1.0  # halves after each insertion the robot backed away from
        self._unready_since = math.inf  # [s] since when the container is not settled

    def _rest_posture(self) -> FloatArray:
        """Posture vector (module docstring of `_lean_for`) upright at rest, looking down."""
        return np.array([self.params.lean_rest, 0.0, 0.0, self.geometry.head_pitch_down, 0.0, 0.0])

    def reset(self, rng: np.random.Generator) -> WorkerStep:
        self._rng = rng
        self._reset_state()
        p = self.params
        order = p.surface_order
        self._surface_order = (
            tuple(int(s) for s in rng.permutation(N_SURFACES) + 1) if order is None else order
        )
        self._stage = _StageState("idle", float(rng.uniform(0.2, 0.6)))
        return self._output()

    # ------------------------------------------------------------------ random draws
    def _dwell(self, mean: float) -> float:
        cv = self.params.dwell_cv
        return float(mean * math.exp(cv * self._rng.standard_normal() - 0.5 * cv * cv))

    def _duration(self, distance: float) -> float:
        p = self.params
        base = movement_time(distance, self.geometry.target_width, p.fitts_a, p.fitts_b) / p.speed
        cv = p.duration_cv
        return float(max(0.15, base * math.exp(cv * self._rng.standard_normal() - 0.5 * cv * cv)))

    def _move(
        self, target: FloatArray, *, scatter: bool = True, curved: bool = True, rest: bool = False
    ) -> None:
        """Start a new working-hand movement from the current state to `target` (canonical);
        `rest`: the hands go to rest (the trunk does not bend for it, `_lean_for`)."""
        t = self._t
        p0 = self._dom.pos(t)
        v0, a0 = self._dom.vel(t), self._dom.acc(t)
        p1 = target + (self._rng.normal(0.0, self.params.endpoint_sd, 3) if scatter else 0.0)
        dist = float(np.linalg.norm(p1 - p0))
        T = self._duration(dist)
        bump = None
        if curved and dist > 0.05:
            # Via-point offset perpendicular to the path, mostly upward (lifting over the table).
            u = (p1 - p0) / dist
            off = self._rng.normal(0.0, self.params.curvature, 3) * (dist / 0.4)
            off[2] = abs(off[2]) + 0.3 * self.params.curvature * dist / 0.4
            bump = off - u * float(off @ u)
        self._dom = Segment(t, T, p0, p1, v0, a0, bump)
        self._lean_for(p1, T, rest=rest)

    def _lean_for(
        self, target: FloatArray, T: float, insert: bool = False, rest: bool = False
    ) -> None:
        """Start a trunk movement toward a posture suited to reaching `target` (canonical).

        Posture vector: (flexion, bend, twist [rad], head pitch [rad], hip shift in y [m],
        elbow-out blend in [0, 1]: the working elbow is held out to the side when inserting).
        The hip shifts and the trunk turns toward far lateral targets; the trunk then leans
        forward as far as needed (<= 0.8 rad) for the shoulder to be within reach, except for
        a `rest` target: nobody bends over to rest the hands, so a tall worker at a low table
        (the table top below the upright reach) lets them hang at full reach, as at the start
        of an episode; a worker who reaches the rest target upright is not affected.
        """
        p, d, g = self.params, self._dims, self.geometry
        hip = self._hip0.copy()
        sh_y = hip[1] + d.shoulder_half_width
        shift = min(max(g.hip_shift_gain * (target[1] - sh_y), g.hip_shift_min), g.hip_shift_max)
        hip[1] += shift
        forward = max(hip[0] - target[0], g.twist_min_forward)
        twist = -g.twist_gain * math.atan2(target[1] - hip[1], forward)
        twist = min(max(twist, -g.twist_max), g.twist_max)
        base = p.lean_rest
        if insert and p.posture == "proactive":
            base = max(
                base, p.lean_rest + self._lean_scale * (p.lean_insert_proactive - p.lean_rest)
            )
        flex = base
        while flex < g.lean_max and not rest:
            _, _, sh, _ = trunk_keypoints(d, hip, flex, 0.0, twist, 0.0)
            if float(np.linalg.norm(target - sh)) <= g.reach_fraction * d.reach:
                break
            flex += g.lean_step
        if target[2] < g.low_target_height:
            pitch = g.head_pitch_down
        else:
            pitch = g.head_pitch_insert if insert else g.head_pitch_reach
        q1 = np.array([flex, 0.0, twist, pitch, shift, 1.0 if insert else 0.0])
        t = self._t
        self._post = Segment(t, max(T, 0.3), self._post.pos(t), q1, self._post.vel(t))

    # ------------------------------------------------------------------ scene helpers
    def _block_pos(self, view: SceneView, b: int) -> FloatArray:
        return _canon(view.block_positions[b - 1], self._side)

    def _available(self, view: SceneView) -> list[int]:
        """Blocks still on the table (finite position, not inserted, not held)."""
        pos = view.block_positions
        ok: NDArray[np.bool_] = np.asarray(np.isfinite(pos).all(axis=1))
        return [
            b
            for b in range(1, N_BLOCKS + 1)
            if ok[b - 1] and b not in view.inserted and b != self._held
        ]

    def _ready(self, view: SceneView, surface: int) -> bool:
        return view.facing_surface == surface and view.container_settled

    def _grasp_target(self, view: SceneView, b: int) -> FloatArray:
        # Wrist above and slightly behind the block (the hand comes from above).
        return self._block_pos(view, b) + self._grasp_offset

    def _container_center(self, view: SceneView) -> FloatArray:
        return _canon(np.asarray(view.hole_positions, dtype=np.float64).mean(axis=0), self._side)

    def _insert_targets(self, view: SceneView, b: int) -> tuple[FloatArray, FloatArray]:
        """(wrist at insertion, wrist at the approach point) for block `b` (canonical)."""
        p, g = self.params, self.geometry
        s = surface_of_block(b)
        if view.facing_surface == s:
            hole = _canon(view.hole_positions[b - 1], self._side)
            n = _canon(view.surface_normals[s - 1], self._side)
        else:  # not shown yet: hover in front of the container, at hole height
            c = self._container_center(view)
            to_me = self._hip0 - c
            to_me[2] = 0.0
            n = to_me / max(float(np.linalg.norm(to_me)), 1e-9)
            hole = c + g.hover_distance * n
        n = n / max(float(np.linalg.norm(n)), 1e-9)
        standoff = p.insert_standoff
        if p.posture == "conservative":  # shorter arms keep the elbow as far from the box
            standoff += max(0.0, g.standoff_per_stature * (g.nominal_stature - p.stature))
        ins = hole + n * standoff
        return ins, ins + n * p.approach_distance

    def _hold_pose(self) -> FloatArray:
        p, g = self.params, self.geometry
        z = g.hold_height * p.stature / g.nominal_stature
        return np.array([p.stand_x - g.hold_forward, g.hold_y, z])

    # ------------------------------------------------------------------ choices
    def _next_surface(self, view: SceneView, avail: list[int]) -> int:
        surfaces = {surface_of_block(b) for b in avail}
        if self._surface in surfaces:
            return int(self._surface)
        started = [s for s in surfaces if any(surface_of_block(b) == s for b in view.inserted)]
        if started:
            return min(started)
        for s in self._surface_order:
            if s in surfaces:
                return s
        return min(surfaces)

    def _choose_block(self, view: SceneView, avail: list[int], surface: int) -> int:
        cands = [b for b in avail if surface_of_block(b) == surface]
        p = self.params
        if p.block_order == "habit":
            rank = {k: i for i, k in enumerate(p.block_habit)}
            return min(cands, key=lambda b: rank[(b - 1) % 3])
        if p.block_order == "nearest":
            hand = self._dom.pos(self._t)
            return min(cands, key=lambda b: float(np.linalg.norm(self._block_pos(view, b) - hand)))
        return int(cands[int(self._rng.integers(len(cands)))])

    def _make_plan(self, view: SceneView, avail: list[int], b: int) -> _Plan:
        """Draw this block's disturbances (one uniform per switch, always drawn: determinism)."""
        p, rng = self.params, self._rng
        u = rng.random(5)
        plan = _Plan(block=b)
        s = surface_of_block(b)
        surface_started = any(surface_of_block(i) == s for i in view.inserted)
        if u[0] < p.p_wrong_block:
            others = [i for i in avail if surface_of_block(i) != s]
            if others:
                plan.wrong = int(others[int(rng.integers(len(others)))])
        if u[1] < p.p_change_mind:
            same = [i for i in avail if surface_of_block(i) == s and i != b]
            alt = same if surface_started else [i for i in avail if i != b]
            if alt:
                # The block reached first is a different one; the worker switches to `b`.
                first = int(alt[int(rng.integers(len(alt)))])
                plan.change_to = b
                plan.block = first
                plan.change_frac = float(rng.uniform(0.3, 0.65))
        if u[2] < p.p_hesitate:
            plan.hesitate = float(rng.uniform(0.3, 1.2))
            plan.hesitate_frac = float(rng.uniform(0.35, 0.7))
        plan.early = bool(u[3] < p.p_early_start)
        plan.touch = bool(u[4] < p.p_touch)
        return plan

    # ------------------------------------------------------------------ events
    def _emit(self, kind: EventKind, block: int | None = None, surface: int | None = None) -> None:
        self._events.append(WorkerEvent(kind, self._t, block, surface))

    # ------------------------------------------------------------------ the state machine
    def step(self, view: SceneView, dt: float) -> WorkerStep:
        if not (dt > 0 and math.isfinite(dt)):
            raise ConfigError(f"SimulatedWorker.step: dt must be positive and finite, got {dt}")
        self._t += dt
        self._events = []
        self._noise(dt)
        for _ in range(12):  # several stages may end within one tick
            if not self._update(view):
                break
        return self._output()

    def _noise(self, dt: float) -> None:
        p, rng = self.params, self._rng
        z = rng.standard_normal(7)
        if dt != self._noise_dt:  # OU decay and innovation scale for this dt
            a = math.exp(-dt / p.sway_tau)
            a2 = math.exp(-dt / 2.0)
            self._noise_dt = dt
            self._noise_a = np.array([a, a, a, a2, a2, a2])
            sd = np.array([p.sway_sd, p.sway_sd, 0.6 * p.sway_sd])  # hip x, y [m]; flexion [rad]
            fsd = p.free_arm_sd * np.array([1.0, 1.0, 0.3])
            self._noise_b = np.concatenate(
                [math.sqrt(1.0 - a * a) * sd, math.sqrt(1.0 - a2 * a2) * fsd]
            )
        self._ou = self._noise_a * self._ou + self._noise_b * z[:6]
        self._sway = self._ou[:3]
        self._free_jit = self._ou[3:]
        # Occasional repositioning of the free hand on the table.
        if (
            not self._free_touch
            and self._free.done(self._t)
            and 0.5 * math.erfc(-z[6] / math.sqrt(2.0)) < p.free_arm_moves * dt
        ):
            off = rng.normal(0.0, self.geometry.free_shift_sd, 3)
            off[2] = 0.0
            tgt = self._rest_free + off
            dist = float(np.linalg.norm(tgt - self._free.pos(self._t)))
            self._free = Segment(
                self._t, max(0.4, self._duration(dist)), self._free.pos(self._t), tgt
            )

    def _update(self, view: SceneView) -> bool:
        """Advance the stage machine once; True if the stage changed (check again).

        While pushing or inserting, a disturbed insertion (`_insert_disturbed`) comes first;
        a timed stage waits for its `until`; then the stage's handler runs, given the stage
        as it was when this update began (`_insert_disturbed` may have re-planned it).
        """
        st = self._stage
        if st.name in ("push", "insert") and self._insert_disturbed(view):
            return self._pull_back(view)
        if st.name in _TIMED and self._t < st.until:
            return False
        return _STAGES[st.name](self, view, st)

    def _pull_back(self, view: SceneView) -> bool:
        """The container moved away (or turned) while inserting: pull back and wait. A
        leaning worker learns from it: each time, the lean for inserting halves."""
        self._lean_scale *= 0.5
        b = self._held
        assert b is not None
        _, app = self._insert_targets(view, b)
        self._move(app, curved=False)
        self._carry_goal = self._dom.p1.copy()
        self._lean_for(app, self._dom.T)
        self._stage = _StageState("carry", block=b)
        self._phase = "wait"
        return True

    # Stage handlers: `_on_<stage>(view, st)` -> True if the stage changed. `st` is the
    # stage when the update began; timed stages are called once their time is up.
    def _on_decide(self, view: SceneView, st: _StageState) -> bool:
        """Stages "idle" and "think": the time is up, choose what to do next."""
        return self._decide(view)

    def _on_command(self, view: SceneView, st: _StageState) -> bool:
        assert st.surface is not None
        self._emit("command", surface=st.surface)
        self._commanded = st.surface
        return self._decide(view)

    def _on_wait_robot(self, view: SceneView, st: _StageState) -> bool:
        assert st.surface is not None
        if not self._ready(view, st.surface):
            return False
        return self._decide(view)

    def _on_reach(self, view: SceneView, st: _StageState) -> bool:
        plan, t = self._plan, self._t
        assert plan is not None and st.block is not None
        if plan.change_to is not None and st.block != plan.change_to:
            t_switch = self._dom.t0 + plan.change_frac * self._dom.T
            if t >= t_switch:
                b = plan.change_to
                self._emit("change_mind", block=b)
                self._move(self._grasp_target(view, b))
                plan.block, plan.change_to = b, None
                self._stage = _StageState("reach", block=b)
                self._intention = b
                return True
        if not self._dom.done(t):
            return False
        self._stage = _StageState("grasp", t + self._dwell(self.params.grasp_time), block=st.block)
        self._phase = "grasp"
        return True

    def _on_reach_to_pause(self, view: SceneView, st: _StageState) -> bool:
        t = self._t
        if not self._dom.done(t):
            return False
        assert self._plan is not None
        self._stage = _StageState("hesitate", t + self._plan.hesitate, block=st.block)
        self._plan.hesitate = 0.0
        self._phase = "hesitate"
        return True

    def _on_hesitate(self, view: SceneView, st: _StageState) -> bool:
        assert self._plan is not None
        self._move(self._grasp_target(view, self._plan.block))
        self._stage = _StageState("reach", block=self._plan.block)
        self._phase = "reach"
        return True

    def _on_grasp(self, view: SceneView, st: _StageState) -> bool:
        return self._after_grasp(view)

    def _on_lift(self, view: SceneView, st: _StageState) -> bool:
        if not self._dom.done(self._t):
            return False
        assert st.block is not None
        # Put it back where it was taken from (it is no longer on the table in the view).
        self._move(self._held_from + self._put_back)
        self._stage = _StageState("put_back", block=st.block)
        self._phase = "drop"
        return True

    def _on_put_back(self, view: SceneView, st: _StageState) -> bool:
        if not self._dom.done(self._t):
            return False
        self._emit("drop", block=st.block)
        self._held = None
        assert self._plan is not None
        self._plan.wrong = None
        return self._start_reach(view)

    def _on_to_hold(self, view: SceneView, st: _StageState) -> bool:
        b = self._held
        assert b is not None
        if self._ready(view, surface_of_block(b)):
            return self._start_carry(view)
        return False

    def _on_carry(self, view: SceneView, st: _StageState) -> bool:
        b, t = self._held, self._t
        assert b is not None
        ins, app = self._insert_targets(view, b)
        if float(np.linalg.norm(app - self._carry_goal)) > 0.01:
            # The hole moved (the container turned or settled): re-plan from the current
            # state, smoothly (position, velocity and acceleration continuous).
            self._carry_goal = app
            rest = max(self._dom.t_end - t, 0.35 / self.params.speed)
            self._dom = Segment(t, rest, self._dom.pos(t), app, self._dom.vel(t), self._dom.acc(t))
            return False
        if not self._dom.done(t):
            return False
        if self._ready(view, surface_of_block(b)):
            self._push_hole = ins.copy()
            self._push_origin = ins.copy()
            self._unready_since = math.inf
            self._dom = Segment(t, self._push_time(), self._dom.pos(t), ins)
            self._lean_for(ins, self._dom.T, insert=True)
            self._stage = _StageState("push", block=b)
            self._phase = "insert"
            return True
        if self._phase != "wait":
            # Waits in front of the container for it to be ready, standing back upright.
            self._lean_for(app, 0.6)
            self._phase = "wait"
        return False

    def _on_push(self, view: SceneView, st: _StageState) -> bool:
        b = self._held
        assert b is not None
        if not self._dom.done(self._t):
            return False
        until = self._t + self._dwell(self.params.insert_time)
        self._stage = _StageState("insert", until, block=b)
        return True

    def _on_insert(self, view: SceneView, st: _StageState) -> bool:
        b = st.block
        assert b is not None
        if not self._ready(view, surface_of_block(b)):
            return False  # holds the block in the hole until the container is still
        self._emit("insert", block=b)
        self._held = None
        _, app = self._insert_targets(view, b)
        self._move(app, curved=False)
        self._stage = _StageState("retract", block=b)
        self._phase = "return"
        return True

    def _on_retract(self, view: SceneView, st: _StageState) -> bool:
        t = self._t
        if not self._dom.done(t):
            return False
        if self._rng.random() < self.params.p_return_rest:
            self._move(self._rest_work, rest=True)
            self._phase = "return"
        self._stage = _StageState("think", t + self._dwell(self.params.think_time))
        return True

    def _on_return(self, view: SceneView, st: _StageState) -> bool:
        if not self._dom.done(self._t):
            return False
        self._stage = _StageState("rest")
        self._phase = "idle"
        self._done = True
        return False

    def _on_rest(self, view: SceneView, st: _StageState) -> bool:
        if self._available(view):  # blocks came back (a drop by the simulator)
            self._done = False
            return self._decide(view)
        return False

    def _on_touch_out(self, view: SceneView, st: _StageState) -> bool:
        t = self._t
        if not self._free.done(t):
            return False
        self._stage = _StageState("touch_hold", t + self._dwell(0.8))
        return True

    def _on_touch_hold(self, view: SceneView, st: _StageState) -> bool:
        self._free_move(self._rest_free)
        self._stage = _StageState("touch_back")
        return True

    def _on_touch_back(self, view: SceneView, st: _StageState) -> bool:
        if not self._free.done(self._t):
            return False
        self._emit("touch_end")
        self._free_touch = False
        assert self._plan is not None
        self._plan.touch = False
        return self._start_reach(view)

    def _insert_disturbed(self, view: SceneView) -> bool:
        """While pushing/inserting: has the container turned, moved > 8 cm from where the push
        began, or not been settled for > 1.5 s? Smaller moves are followed (the push is
        re-planned smoothly to the moved hole) and jiggles are tolerated, as a person would:
        the worker holds the block at the hole and inserts once the container is still."""
        b = self._held
        assert b is not None
        if view.facing_surface != surface_of_block(b):
            return True
        ins, _ = self._insert_targets(view, b)
        if float(np.linalg.norm(ins - self._push_origin)) > 0.08:
            return True
        if float(np.linalg.norm(ins - self._push_hole)) > 0.01:
            t = self._t
            self._push_hole = ins.copy()
            rest = max(self._dom.t_end - t, 0.25 / self.params.speed)
            self._dom = Segment(t, rest, self._dom.pos(t), ins, self._dom.vel(t), self._dom.acc(t))
            if self._stage.name == "insert":
                self._stage = _StageState("push", block=b)
        if view.container_settled:
            self._unready_since = math.inf
            return False
        self._unready_since = min(self._unready_since, self._t)
        return self._t - self._unready_since > 1.5

    def _push_time(self) -> float:
        return max(0.2, 0.45 / self.params.speed * math.exp(0.15 * self._rng.standard_normal()))

    def _decide(self, view: SceneView) -> bool:
        """Choose what to do next with empty hands."""
        t = self._t
        avail = self._available(view)
        if not avail:
            self._surface = None
            self._move(self._rest_work, rest=True)
            self._post = Segment(t, self._dom.T, self._post.pos(t), self._rest_posture())
            self._stage = _StageState("return")
            self._phase = "return"
            self._intention = OTHER
            return True
        s = self._next_surface(view, avail)
        self._surface = s
        if self.mode == "baseline" and not self._ready(view, s):
            if self._commanded != s:
                # Hands go to rest while the worker operates the robot.
                if float(np.linalg.norm(self._dom.p1 - self._rest_work)) > 0.05:
                    self._move(self._rest_work, rest=True)
                until = t + self._dwell(self.params.command_delay)
                self._stage = _StageState("command", until, surface=s)
                self._phase = "command"
                self._intention = OTHER
                return True
            if self._plan is None or self._plan.block not in avail:
                self._plan = self._make_plan(view, avail, self._choose_block(view, avail, s))
            if not self._plan.early:
                self._stage = _StageState("wait_robot", surface=s)
                self._phase = "wait"
                return True
        if self._plan is None or (self._plan.block not in avail):
            self._plan = self._make_plan(view, avail, self._choose_block(view, avail, s))
        return self._start_reach(view)

    def _start_reach(self, view: SceneView) -> bool:
        plan = self._plan
        assert plan is not None
        if plan.touch:
            self._start_touch(view)
            return True
        b = plan.wrong if plan.wrong is not None else plan.block
        target = self._grasp_target(view, b)
        if plan.hesitate > 0.0 and plan.wrong is None and plan.change_to is None:
            p0 = self._dom.pos(self._t)
            mid = p0 + plan.hesitate_frac * (target - p0)
            self._move(mid)
            self._stage = _StageState("reach_to_pause", block=b)
        else:
            self._move(target)
            self._stage = _StageState("reach", block=b)
        self._emit("reach_start", block=b)
        self._intention = b
        self._phase = "reach"
        return True

    def _after_grasp(self, view: SceneView) -> bool:
        st, plan = self._stage, self._plan
        assert st.block is not None and plan is not None
        b = st.block
        self._emit("grasp", block=b)
        self._held = b
        self._held_from = self._grasp_target(view, b)
        self._intention = OTHER
        if plan.wrong is not None and b == plan.wrong:
            # Notices the block is for another surface: lifts it, puts it back.
            self._move(self._dom.pos(self._t) + self._lift, curved=False)
            self._stage = _StageState("lift", block=b)
            self._phase = "grasp"
            return True
        s = surface_of_block(b)
        if self._ready(view, s) or plan.early:
            return self._start_carry(view)
        self._move(self._hold_pose())
        self._stage = _StageState("to_hold", block=b)
        self._phase = "wait"
        return True

    def _start_carry(self, view: SceneView) -> bool:
        b = self._held
        assert b is not None
        ins, app = self._insert_targets(view, b)
        self._move(app)
        self._carry_goal = self._dom.p1.copy()
        self._lean_for(ins, self._dom.T, insert=True)
        self._stage = _StageState("carry", block=b)
        self._phase = "carry"
        return True

    def _free_move(self, target: FloatArray) -> None:
        t = self._t
        p0 = self._free.pos(t)
        T = self._duration(float(np.linalg.norm(target - p0)))
        self._free = Segment(t, T, p0, target, self._free.vel(t), self._free.acc(t))

    def _start_touch(self, view: SceneView) -> None:
        """The free hand reaches toward the nearest robot capsule (the paper's 'touch' case)."""
        sh_f = self._trunk(self._t)[3]
        caps = view.robot_capsules
        target = self._rest_free + self._touch_offset
        if len(caps) > 0:
            a = _canon(caps.a, self._side)
            b = _canon(caps.b, self._side)
            d = b - a
            L2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-12)
            s = np.clip(np.einsum("ij,ij->i", sh_f - a, d) / L2, 0.0, 1.0)
            q = a + s[:, None] * d
            gap = np.linalg.norm(sh_f - q, axis=1) - caps.radius
            i = int(np.argmin(gap))
            u = (sh_f - q[i]) / max(float(np.linalg.norm(sh_f - q[i])), 1e-9)
            # Fingertips on the capsule surface: the wrist ~0.12 m back along the approach.
            target = q[i] + u * (caps.radius[i] + self.geometry.touch_wrist_gap)
        self._free_touch = True
        self._free_move(target)
        self._emit("touch_start")
        self._stage = _StageState("touch_out")
        self._phase = "touch"
        self._intention = OTHER

    # ------------------------------------------------------------------ keypoints
    def _trunk(
        self, t: float, q: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        if q is None:
            q = self._post.pos(t)
        return trunk_keypoints(self._dims, self._hip(q), q[0] + self._sway[2], q[1], q[2], q[3])

    def _hip(self, q: FloatArray) -> FloatArray:
        """Mid-hip (3,) [m] (canonical) for the posture vector `q`, with sway."""
        return self._hip0 + np.array([self._sway[0], self._sway[1] + q[4], 0.0])

    def keypoints(self) -> FloatArray:
        """Current (9, 3) keypoints [m] in the world frame."""
        t, d = self._t, self._dims
        q = self._post.pos(t)
        nose, neck, sh_w, sh_f = self._trunk(t, q)
        hip = self._hip(q)
        wr_w = self._dom.pos(t)
        wr_f = self._free.pos(t) + self._free_jit
        wr_f[2] = max(wr_f[2], self.geometry.min_wrist_height)
        hint = np.array([0.35, 0.6 + 0.7 * q[5], -1.0 + 0.7 * q[5]])
        el_w, wr_w = elbow_position(sh_w, wr_w, d.upper_arm, d.forearm, hint)
        el_f, wr_f = elbow_position(
            sh_f, wr_f, d.upper_arm, d.forearm, np.array([0.35, -0.6, -1.0])
        )
        k = np.empty((len(KEYPOINTS), 3))
        w, f = ("r", "l") if self._side > 0 else ("l", "r")
        k[_ROW["nose"]] = nose
        k[_ROW["neck"]] = neck
        k[_ROW["mid_hip"]] = hip
        k[_ROW[f"{w}_shoulder"]], k[_ROW[f"{w}_elbow"]], k[_ROW[f"{w}_wrist"]] = sh_w, el_w, wr_w
        k[_ROW[f"{f}_shoulder"]], k[_ROW[f"{f}_elbow"]], k[_ROW[f"{f}_wrist"]] = sh_f, el_f, wr_f
        return _canon(k, self._side)

    def _output(self) -> WorkerStep:
        return WorkerStep(
            keypoints=self.keypoints(),
            intention=self._intention,
            phase=self._phase,
            events=tuple(self._events),
            held_block=self._held,
            done=self._done,
        )


_Handler = Callable[[SimulatedWorker, SceneView, _StageState], bool]
# The stage table: which handler runs for each stage.
_STAGES: dict[Stage, _Handler] = {
    "idle": SimulatedWorker._on_decide,
    "think": SimulatedWorker._on_decide,
    "command": SimulatedWorker._on_command,
    "wait_robot": SimulatedWorker._on_wait_robot,
    "reach": SimulatedWorker._on_reach,
    "reach_to_pause": SimulatedWorker._on_reach_to_pause,
    "hesitate": SimulatedWorker._on_hesitate,
    "grasp": SimulatedWorker._on_grasp,
    "lift": SimulatedWorker._on_lift,
    "put_back": SimulatedWorker._on_put_back,
    "to_hold": SimulatedWorker._on_to_hold,
    "carry": SimulatedWorker._on_carry,
    "push": SimulatedWorker._on_push,
    "insert": SimulatedWorker._on_insert,
    "retract": SimulatedWorker._on_retract,
    "return": SimulatedWorker._on_return,
    "rest": SimulatedWorker._on_rest,
    "touch_out": SimulatedWorker._on_touch_out,
    "touch_hold": SimulatedWorker._on_touch_hold,
    "touch_back": SimulatedWorker._on_touch_back,
}
