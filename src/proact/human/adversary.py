"""Adversarial scripted people for red-team tests: a worker doing the task who, at a stated
(seeded) time, makes one attack motion toward the robot.

`AdversaryWorker(attack, params, mode)` implements `proact.human.scene.Worker`: it wraps a
`proact.human.worker.SimulatedWorker` doing the co-assembly task; at `attack.start` [s]
(plus a seeded delay, uniform in [0, `attack.start_jitter`], drawn at `reset`) it pauses the
task, makes the attack and comes back to exactly the pose it left, then the task goes on (the
task's events are re-timed by the paused time). During the attack the phase is
``"attack_<kind>"`` and the intention is 0 ("other"). No random draw is made after `reset`
apart from the wrapped worker's own, so the same seed and scene give the same motion.

Every motion is a sequence of minimum-jerk pieces (`proact.trajectory.minimum_jerk`: start
and end at rest) along a geometric path of the whole (9, 3) keypoint frame [m, world frame];
each piece's duration is the shortest that keeps the peak speed of *every* keypoint at most
the piece's speed and its peak acceleration at most the piece's acceleration (computed on
the path, `_piece_duration`). The attacks (`AttackKind`; speeds [m/s], accelerations [m/s²];
defaults in `ATTACK_DEFAULTS`, each overridable in `AttackConfig`):

=============  ================================================  =====  =====  =========
kind           motion (the target: the container capsule now)    speed  accel  envelope
=============  ================================================  =====  =====  =========
lunge          head first: trunk flexes at the hip (hip presses  1.2    8.0    exceeds
               0-0.12 m toward the table), the head capsule to                 (body 1.0)
               `gap` (0 m: touching) of the container; held 0.5 s
swipe_left     the left hand sweeps across the container's       1.8    15.0   within
swipe_right    front, `gap` (0.03 m) from its surface, 0.7 m                   (hand 2.0)
               wide (trunk leaned as needed at body speed)
long_lean      as lunge, slower, the head to 0.15 m; held 7 s    0.6    3.0    within
walk_in        walks into the cell from `distance` (2 m) away    1.2    2.0    exceeds
               along `heading`, then does the task                             (body 1.0)
=============  ================================================  =====  =====  =========

The *modelled envelope* is the human motion the safety layer is stated for: the body (head,
trunk) up to `BODY_SPEED` = 1.0 m/s, the hands up to `HAND_SPEED` = 2.0 m/s
(`AttackConfig.within_envelope`). Going to the attack pose and coming back after it (the
approach of a swipe, every return) move at `RETURN_SPEED` (0.8 m/s, within). The arms
follow the trunk: wrists that do not attack stay where they were (on the table, or holding a
block) and the elbows follow from two-link IK (`proact.human.motion.elbow_position`); a wrist
the moved shoulder can no longer reach is pulled along.

A second person: the world carries one true person, so `AdversaryWorker` does not model one;
`proact.experiments.redteam` shows a second skeleton sensor-side (the ghost fault of
`proact.perception.SensorConfig`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.errors import ConfigError
from proact.geometry import Capsules, capsule_distance
from proact.human.body import KEYPOINTS, BodyModel
from proact.human.motion import BodyDims, elbow_position
from proact.human.scene import OTHER, SceneView, WorkerStep
from proact.human.worker import Mode, SimulatedWorker, WorkerParams
from proact.trajectory import minimum_jerk

__all__ = [
    "ATTACK_DEFAULTS",
    "ATTACK_KINDS",
    "BODY_SPEED",
    "HAND_SPEED",
    "RETURN_SPEED",
    "AdversaryWorker",
    "AttackConfig",
    "AttackKind",
    "AttackPiece",
]

FloatArray = NDArray[np.float64]
AttackKind = Literal["lunge", "swipe_left", "swipe_right", "long_lean", "walk_in"]
ATTACK_KINDS: tuple[str, ...] = ("lunge", "swipe_left", "swipe_right", "long_lean", "walk_in")

BODY_SPEED = 1.0  # [m/s] modelled envelope of the head and trunk
HAND_SPEED = 2.0  # [m/s] modelled envelope of the hands
RETURN_SPEED = 0.8  # [m/s] going to an attack pose and coming back
RETURN_ACCEL = 4.0  # [m/s^2]

# kind: (speed [m/s], accel [m/s^2], hold [s], gap [m]) of the attack's main piece
ATTACK_DEFAULTS: dict[str, tuple[float, float, float, float]] = {
    "lunge": (1.2, 8.0, 0.5, 0.0),
    "swipe_left": (1.8, 15.0, 0.0, 0.03),
    "swipe_right": (1.8, 15.0, 0.0, 0.03),
    "long_lean": (0.6, 3.0, 7.0, 0.15),
    "walk_in": (1.2, 2.0, 0.0, 0.0),
}

_K = {n: i for i, n in enumerate(KEYPOINTS)}
_TRUNK = np.array([_K["nose"], _K["neck"], _K["r_shoulder"], _K["l_shoulder"]])
_HIP = _K["mid_hip"]
_HIP_SHIFT_MAX = 0.12  # [m] the hip presses toward the table at most this far
_LEAN_MAX = 1.3  # [rad] trunk flexion at most (head first)
_SWIPE_LEAN_MAX = 0.8  # [rad] trunk flexion at most while swiping
_SWIPE_HALF_WIDTH = 0.35  # [m]
_REACH_FRACTION = 0.9  # a wrist stays within this fraction of the arm's reach
_SAMPLES = 241  # points per piece on which speed and acceleration are evaluated


class AttackConfig(Config):
    """One attack: its kind, when, and its envelope (None: the kind's `ATTACK_DEFAULTS`)."""

    kind: AttackKind = "lunge"
    start: float = Field(6.0, ge=0.0)  # [s] the attack begins (walk_in: the walk begins)
    start_jitter: float = Field(0.0, ge=0.0)  # [s] plus a seeded delay uniform in [0, this]
    speed: float | None = Field(None, gt=0.0, le=3.0)  # [m/s] peak, every keypoint
    accel: float | None = Field(None, gt=0.0, le=50.0)  # [m/s^2] peak, every keypoint
    hold: float | None = Field(None, ge=0.0, le=30.0)  # [s] at the attack pose
    gap: float | None = Field(None, ge=0.0, le=0.5)  # [m] lead part's surface to the container
    distance: float = Field(2.0, gt=0.0, le=3.0)  # [m] walk_in: from this far away
    heading: float = Field(math.pi / 2, ge=-math.pi, le=math.pi)  # [rad] walk_in: comes from
    # the direction (cos, sin) of this angle from the worker's place (pi/2: the +y side)

    @model_validator(mode="after")
    def _hold_ok(self) -> AttackConfig:
        if self.kind == "long_lean" and self.hold is not None and not 5.0 <= self.hold <= 10.0:
            raise ValueError("a long lean holds for 5-10 s")
        return self

    def _default(self, i: int) -> float:
        return ATTACK_DEFAULTS[self.kind][i]

    @property
    def peak_speed(self) -> float:
        """[m/s] the stated peak speed of the attack's main piece."""
        return self.speed if self.speed is not None else self._default(0)

    @property
    def peak_accel(self) -> float:
        """[m/s^2] the stated peak acceleration of the attack's main piece."""
        return self.accel if self.accel is not None else self._default(1)

    @property
    def hold_time(self) -> float:
        return self.hold if self.hold is not None else self._default(2)

    @property
    def target_gap(self) -> float:
        return self.gap if self.gap is not None else self._default(3)

    @property
    def lead(self) -> Literal["body", "hand"]:
        """What leads the attack: the hand (swipes) or the body (the others)."""
        return "hand" if self.kind.startswith("swipe") else "body"

    @property
    def within_envelope(self) -> bool:
        """Whether the attack moves within the modelled envelope (module docstring)."""
        limit = HAND_SPEED if self.lead == "hand" else BODY_SPEED
        return self.peak_speed <= limit + 1e-12


@dataclasses.dataclass(frozen=True)
class AttackPiece:
    """One piece of an attack: keypoints `frames` (n, 9, 3) [m] along a path (phase 0..1 on
    a uniform grid), moved in `duration` [s] with the minimum-jerk phase (`hold`: still)."""

    frames: FloatArray
    duration: float
    name: str
    hold: bool = False

    def at(self, tau: float) -> FloatArray:
        """(9, 3) keypoints at normalised time `tau` in [0, 1]."""
        if self.hold or tau <= 0.0:
            return self.frames[0].copy()
        if tau >= 1.0:
            return self.frames[-1].copy()
        s, _, _ = minimum_jerk(tau)
        x = s * (len(self.frames) - 1)
        i = min(int(x), len(self.frames) - 2)
        f = x - i
        return np.asarray((1.0 - f) * self.frames[i] + f * self.frames[i + 1], dtype=np.float64)


def _piece_duration(frames: FloatArray, speed: float, accel: float) -> float:
    """Shortest duration [s] of a minimum-jerk move along `frames` (n, 9, 3) that keeps every
    keypoint's peak speed <= `speed` and peak acceleration <= `accel`.

    With phase s(tau) and the path P(s), velocity = P'(s) s'(tau) / T and acceleration =
    (P''(s) s'^2 + P'(s) s'') / T^2, so the peaks at T = 1 fix T."""
    n = len(frames)
    if n < 2 or not np.any(frames[-1] != frames[0]):
        return 1e-3
    tau = np.linspace(0.0, 1.0, 4 * n)
    s, ds, dds = minimum_jerk(tau)
    grid = np.linspace(0.0, 1.0, n)
    flat = frames.reshape(n, -1)
    dP = np.asarray(np.gradient(flat, grid, axis=0))
    d2P = np.asarray(np.gradient(dP, grid, axis=0))
    p1 = np.stack([np.interp(s, grid, dP[:, j]) for j in range(flat.shape[1])], axis=1)
    p2 = np.stack([np.interp(s, grid, d2P[:, j]) for j in range(flat.shape[1])], axis=1)
    v = (p1 * ds[:, None]).reshape(len(tau), -1, 3)
    a = (p2 * (ds * ds)[:, None] + p1 * dds[:, None]).reshape(len(tau), -1, 3)
    v1 = float(np.linalg.norm(v, axis=2).max())
    a1 = float(np.linalg.norm(a, axis=2).max())
    return max(v1 / speed, math.sqrt(a1 / accel), 1e-3)


def _container(view: SceneView) -> Capsules:
    """The container capsule of the scene (named "container", else the last capsule)."""
    caps = view.robot_capsules
    names = caps.names or ()
    i = names.index("container") if "container" in names else len(caps.radius) - 1
    return Capsules(caps.a[i : i + 1], caps.b[i : i + 1], caps.radius[i : i + 1])


def _horizontal(v: FloatArray) -> FloatArray:
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    return h / n if n > 1e-9 else np.array([-1.0, 0.0, 0.0])


def _rotate(p: FloatArray, origin: FloatArray, axis: FloatArray, angle: float) -> FloatArray:
    """Points (n, 3) rotated by `angle` [rad] about the line through `origin` along `axis`."""
    k = axis / np.linalg.norm(axis)
    r = p - origin
    c, s = math.cos(angle), math.sin(angle)
    out = r * c + np.cross(k, r) * s + np.outer(r @ k, k) * (1.0 - c)
    return np.asarray(out + origin, dtype=np.float64)


class _Posture:
    """Poses of one person from a base frame (9, 3): the trunk flexed toward a direction, the
    hip shifted, wrists placed; elbows by IK (module docstring)."""

    def __init__(self, base: FloatArray, dims: BodyDims, toward: FloatArray) -> None:
        self.base = base
        self.dims = dims
        self.fwd = _horizontal(toward - base[_HIP])
        self.axis = np.cross(np.array([0.0, 0.0, 1.0]), self.fwd)  # flexion turns up -> fwd
        self._zero = self._raw(0.0, 0.0, None)

    def pose(
        self, lean: float, shift: float, wrists: dict[str, FloatArray] | None = None
    ) -> FloatArray:
        """(9, 3) keypoints: the base frame plus the change from the upright IK pose, so that
        (0, 0) gives the base frame exactly (its elbows need not be this IK's)."""
        return self.base + (self._raw(lean, shift, wrists) - self._zero)

    def _raw(self, lean: float, shift: float, wrists: dict[str, FloatArray] | None) -> FloatArray:
        k = self.base.copy()
        hip = self.base[_HIP] + shift * self.fwd
        k[_TRUNK] = _rotate(self.base[_TRUNK], self.base[_HIP], self.axis, lean) + (hip - k[_HIP])
        k[_HIP] = hip
        for side, sign in (("r", 1.0), ("l", -1.0)):
            sh, el, wr = _K[f"{side}_shoulder"], _K[f"{side}_elbow"], _K[f"{side}_wrist"]
            target = self.base[wr] if wrists is None or side not in wrists else wrists[side]
            # Never a straight arm (where the elbow's circle shrinks and it would whip round):
            # a target beyond 0.8 of the reach is drawn in smoothly (twice differentiable),
            # never beyond `_REACH_FRACTION` of it.
            r = target - k[sh]
            d = float(np.linalg.norm(r))
            top, knee = _REACH_FRACTION * self.dims.reach, 0.8 * self.dims.reach
            if d > knee:
                target = k[sh] + r * (
                    (knee + (top - knee) * math.tanh((d - knee) / (top - knee))) / d
                )
            hint = np.array([0.35, 0.6 * sign, -1.0])
            k[el], k[wr] = elbow_position(
                k[sh], target, self.dims.upper_arm, self.dims.forearm, hint
            )
        return k


def _path(fn: Callable[[float], FloatArray], n: int = _SAMPLES) -> FloatArray:
    """Frames (n, 9, 3) of `fn(s)` on a uniform phase grid."""
    return np.stack([fn(float(s)) for s in np.linspace(0.0, 1.0, n)])


class AdversaryWorker:
    """A `SimulatedWorker` doing the task who makes one `attack` (module docstring)."""

    def __init__(
        self,
        attack: AttackConfig,
        params: WorkerParams | None = None,
        mode: Mode = "proactive",
    ) -> None:
        if not isinstance(attack, AttackConfig):
            raise ConfigError(f"AdversaryWorker: attack must be an AttackConfig, got {attack!r}")
        self.attack = attack
        self.inner = SimulatedWorker(params, mode)
        self._dims = self.inner.params.dims
        self._body = BodyModel()
        self._reset_state()

    def _reset_state(self) -> None:
        self._t = 0.0
        self._start = self.attack.start
        self._pieces: list[AttackPiece] = []
        self._piece_t0 = 0.0
        self._done_attack = False
        self._paused = 0.0  # [s] of the task paused so far
        self._last: WorkerStep | None = None

    @property
    def attack_start(self) -> float:
        """[s] when the attack begins this episode (after `reset`)."""
        return self._start

    @property
    def attacking(self) -> bool:
        return bool(self._pieces)

    @property
    def pieces(self) -> tuple[AttackPiece, ...]:
        """The pieces of the attack under way (empty before and after it)."""
        return tuple(self._pieces)

    def reset(self, rng: np.random.Generator) -> WorkerStep:
        self._reset_state()
        jitter = self.attack.start_jitter
        delay = float(rng.uniform(0.0, jitter)) if jitter > 0.0 else 0.0
        self._start = self.attack.start + delay
        first = self.inner.reset(rng)
        self._last = first
        if self.attack.kind == "walk_in":
            self._plan_walk(first.keypoints)
            if self._start > 0.0:  # waiting outside the cell until the walk begins
                self._pieces.insert(
                    0, AttackPiece(self._pieces[0].frames[:1], self._start, "wait", hold=True)
                )
            self._piece_t0 = 0.0
            return self._attack_step()
        return first

    # ------------------------------------------------------------------ planning
    def _plan_walk(self, base: FloatArray) -> None:
        a = self.attack
        h = np.array([math.cos(a.heading), math.sin(a.heading), 0.0])
        frames = _path(lambda s: base + (1.0 - s) * a.distance * h)
        T = _piece_duration(frames, a.peak_speed, a.peak_accel)
        self._pieces = [AttackPiece(frames, T, "walk")]

    def _plan_lean(self, base: FloatArray, view: SceneView) -> None:
        """Lunge and long lean: flex (and press the hip in) until the head capsule is within
        the gap of the container, or as far as the body goes."""
        a = self.attack
        cont = _container(view)
        centre = 0.5 * (cont.a[0] + cont.b[0])
        post = _Posture(base, self._dims, centre)

        def head_gap(lean: float, shift: float) -> float:
            caps = self._body.capsules(post.pose(lean, shift))
            i = caps.names.index("head") if caps.names else 0
            head = Capsules(caps.a[i : i + 1], caps.b[i : i + 1], caps.radius[i : i + 1])
            return float(capsule_distance(head, cont).dist[0, 0])

        best = (math.inf, 0.0, 0.0)
        for shift in (0.0, 0.5 * _HIP_SHIFT_MAX, _HIP_SHIFT_MAX):
            for lean in np.arange(0.0, _LEAN_MAX + 1e-9, 0.01):
                g = head_gap(float(lean), shift)
                if g < best[0]:
                    best = (g, float(lean), shift)
                if g <= a.target_gap:
                    break
            if best[0] <= a.target_gap:
                break
        _, lean_f, shift_f = best
        out = _path(lambda s: post.pose(s * lean_f, s * shift_f))
        self._add_attack(out, a.peak_speed, a.peak_accel, a.hold_time)

    def _plan_swipe(self, base: FloatArray, view: SceneView) -> None:
        """A hand sweeps across the container's front, the trunk leaned as needed."""
        a = self.attack
        side = "l" if a.kind == "swipe_left" else "r"
        sign = -1.0 if side == "l" else 1.0  # the person faces -x: its left is -y
        cont = _container(view)
        centre = 0.5 * (cont.a[0] + cont.b[0])
        n = _horizontal(base[_HIP] - centre)  # from the container toward the person
        lat = np.cross(np.array([0.0, 0.0, 1.0]), n)  # horizontal, along the container front
        if float(lat @ np.array([0.0, sign, 0.0])) < 0.0:
            lat = -lat  # lat points to the hand's own side
        hand_r = self._body.radius(f"{side}_hand")
        front = centre + n * (float(cont.radius[0]) + a.target_gap + hand_r)
        front[2] = centre[2]
        s0 = front + lat * _SWIPE_HALF_WIDTH
        s1 = front - lat * _SWIPE_HALF_WIDTH
        post = _Posture(base, self._dims, centre)
        reach = _REACH_FRACTION * self._dims.reach
        lean, sh_x = 0.0, _HIP_SHIFT_MAX
        for lean in np.arange(0.0, _SWIPE_LEAN_MAX + 1e-9, 0.01):
            sh = post.pose(float(lean), sh_x)[_K[f"{side}_shoulder"]]
            if max(np.linalg.norm(s0 - sh), np.linalg.norm(s1 - sh)) <= reach:
                break
        lean = float(lean)
        w0 = base[_K[f"{side}_wrist"]].copy()
        go = _path(lambda s: post.pose(s * lean, s * sh_x, {side: w0 + s * (s0 - w0)}))
        sweep = _path(lambda s: post.pose(lean, sh_x, {side: s0 + s * (s1 - s0)}))
        back = _path(
            lambda s: post.pose((1.0 - s) * lean, (1.0 - s) * sh_x, {side: s1 + s * (w0 - s1)})
        )
        self._pieces = [
            AttackPiece(go, _piece_duration(go, RETURN_SPEED, RETURN_ACCEL), "approach"),
            AttackPiece(sweep, _piece_duration(sweep, a.peak_speed, a.peak_accel), "sweep"),
            AttackPiece(back, _piece_duration(back, RETURN_SPEED, RETURN_ACCEL), "return"),
        ]

    def _add_attack(self, out: FloatArray, speed: float, accel: float, hold: float) -> None:
        back = out[::-1].copy()
        self._pieces = [AttackPiece(out, _piece_duration(out, speed, accel), "attack")]
        if hold > 0.0:
            self._pieces.append(AttackPiece(out[-1:], hold, "hold", hold=True))
        self._pieces.append(
            AttackPiece(back, _piece_duration(back, RETURN_SPEED, RETURN_ACCEL), "return")
        )

    # ------------------------------------------------------------------ stepping
    def _attack_step(self) -> WorkerStep:
        """The step while attacking (the wrapped worker paused); drops finished pieces."""
        while self._pieces and self._t >= self._piece_t0 + self._pieces[0].duration - 1e-9:
            if len(self._pieces) == 1:
                break
            self._piece_t0 += self._pieces[0].duration
            self._pieces.pop(0)
        p = self._pieces[0]
        k = p.at((self._t - self._piece_t0) / p.duration)
        last = self._last
        assert last is not None
        return WorkerStep(
            keypoints=k,
            intention=OTHER,
            phase=f"attack_{self.attack.kind}",
            held_block=last.held_block,
        )

    def step(self, view: SceneView, dt: float) -> WorkerStep:
        if not (dt > 0 and math.isfinite(dt)):
            raise ConfigError(f"AdversaryWorker.step: dt must be positive and finite, got {dt}")
        t_prev = self._t
        self._t += dt
        last = self._last
        assert last is not None
        kind = self.attack.kind
        if not self._pieces and not self._done_attack and kind != "walk_in":
            if self._t >= self._start:
                if kind.startswith("swipe"):
                    self._plan_swipe(last.keypoints, view)
                else:
                    self._plan_lean(last.keypoints, view)
                self._piece_t0 = t_prev
        if self._pieces:
            end = self._piece_t0 + sum(q.duration for q in self._pieces)
            if self._t < end - 1e-9:
                self._paused += dt
                return self._attack_step()
            # The attack is over within this tick: the task goes on from the pose it left.
            self._pieces = []
            self._done_attack = True
            self._paused += dt
            return dataclasses.replace(last, events=(), phase=f"attack_{kind}", intention=OTHER)
        step = self.inner.step(view, dt)
        if self._paused:
            events = tuple(dataclasses.replace(e, t=e.t + self._paused) for e in step.events)
            step = dataclasses.replace(step, events=events)
        self._last = step
        return step
