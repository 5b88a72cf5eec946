"""Stand-in worker (until `proact.human.worker` lands): a plain kinematic co-assembler.

Stands upright at `WORKER_BASE` facing -x; the right hand reaches each block with a
minimum-jerk profile, grasps, carries it in front of the container, waits until the block's
surface faces it and the container is still, inserts and goes on. In `command` mode (the
baseline) it first asks the robot for the surface and waits until it is shown. The other
arm rests. Surface order 1..4, block order within a surface ascending.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from proact.container import surface_of_block
from proact.human.scene import OTHER, SceneView, WorkerEvent, WorkerStep

__all__ = ["StandinWorker"]

FloatArray = NDArray[np.float64]

WORKER_BASE = np.array([1.40, 0.0])  # [m] (x, y) of the mid hip
UPPER_ARM = 0.33  # [m]
FOREARM = 0.30  # [m]


def _minjerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return float(s**3 * (10 - 15 * s + 6 * s**2))


def _elbow(shoulder: FloatArray, wrist: FloatArray, side: float) -> FloatArray:
    """Elbow of a 2-link arm: on the circle of solutions, as low and outward as possible."""
    d_vec = wrist - shoulder
    d = float(np.linalg.norm(d_vec))
    d = min(max(d, 1e-6), UPPER_ARM + FOREARM - 1e-6)
    u = d_vec / max(float(np.linalg.norm(d_vec)), 1e-9)
    a = (UPPER_ARM**2 - FOREARM**2 + d**2) / (2 * d)
    h = np.sqrt(max(UPPER_ARM**2 - a**2, 0.0))
    pole = np.array([0.0, 0.4 * side, -1.0])
    pole = pole - (pole @ u) * u
    pole /= max(float(np.linalg.norm(pole)), 1e-9)
    return np.asarray(shoulder + a * u + h * pole)


@dataclass
class StandinWorker:
    """A deterministic kinematic worker implementing `proact.human.scene.Worker`."""

    blocks: tuple[int, ...]
    command_mode: bool = False  # baseline: command each surface and wait for it
    lean: float = 0.0  # [m] forward lean of the upper body
    reach_time: float = 1.0  # [s]
    carry_time: float = 0.9  # [s]
    insert_time: float = 0.6  # [s]
    grasp_time: float = 0.3  # [s]
    _t: float = 0.0
    _queue: list[int] = field(default_factory=list)
    _phase: str = "idle"
    _phase_t: float = 0.0
    _from: FloatArray = field(default_factory=lambda: np.zeros(3))
    _to: FloatArray = field(default_factory=lambda: np.zeros(3))
    _wrist: FloatArray = field(default_factory=lambda: np.zeros(3))
    _held: int | None = None
    _commanded: int | None = None

    def _body(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        x, y = WORKER_BASE
        hip = np.array([x, y, 0.15])
        neck = np.array([x - self.lean, y, 0.62])
        r_sh = neck + np.array([0.0, 0.19, -0.02])
        l_sh = neck + np.array([0.0, -0.19, -0.02])
        return hip, neck, r_sh, l_sh

    def _rest(self) -> FloatArray:
        return np.array([WORKER_BASE[0] - 0.25, WORKER_BASE[1] + 0.2, 0.12])

    def _keypoints(self) -> FloatArray:
        hip, neck, r_sh, l_sh = self._body()
        nose = neck + np.array([-0.06, 0.0, 0.14])
        l_wr = np.array([WORKER_BASE[0] - 0.25, WORKER_BASE[1] - 0.2, 0.12])
        k = np.array(
            [
                nose,
                neck,
                r_sh,
                _elbow(r_sh, self._wrist, 1.0),
                self._wrist,
                l_sh,
                _elbow(l_sh, l_wr, -1.0),
                l_wr,
                hip,
            ]
        )
        return k

    def reset(self, rng: np.random.Generator) -> WorkerStep:
        del rng  # deterministic
        self._t = 0.0
        self._queue = sorted(self.blocks, key=lambda b: (surface_of_block(b), b))
        self._phase, self._phase_t = "idle", 0.0
        self._wrist = self._rest()
        self._held = None
        self._commanded = None
        return WorkerStep(self._keypoints(), OTHER, "idle")

    def _start(self, phase: str, to: FloatArray) -> None:
        self._phase, self._phase_t = phase, 0.0
        self._from, self._to = self._wrist.copy(), to.copy()

    def step(self, view: SceneView, dt: float) -> WorkerStep:
        self._t += dt
        self._phase_t += dt
        events: list[WorkerEvent] = []
        intention = OTHER
        t = view.t
        if self._phase == "idle" and self._queue:
            b = self._queue[0]
            s = surface_of_block(b)
            if self.command_mode and self._commanded != s:
                events.append(WorkerEvent("command", t, surface=s))
                self._commanded = s
                self._phase = "wait_robot"
            else:
                events.append(WorkerEvent("reach_start", t, block=b))
                self._start("reach", view.block_positions[b - 1])
        elif self._phase == "wait_robot":
            b = self._queue[0]
            if view.facing_surface == surface_of_block(b) and view.container_settled:
                events.append(WorkerEvent("reach_start", t, block=b))
                self._start("reach", view.block_positions[b - 1])
        elif self._phase == "reach":
            intention = self._queue[0]
            if self._phase_t >= self.reach_time:
                self._phase, self._phase_t = "grasp", 0.0
        elif self._phase == "grasp":
            if self._phase_t >= self.grasp_time:
                b = self._queue[0]
                events.append(WorkerEvent("grasp", t, block=b))
                self._held = b
                front = view.hole_positions[b - 1] + np.array([0.22, 0.0, 0.0])
                self._start("carry", front)
        elif self._phase == "carry":
            if self._phase_t >= self.carry_time:
                self._phase, self._phase_t = "wait", 0.0
        elif self._phase == "wait":
            b = self._queue[0]
            if view.facing_surface == surface_of_block(b) and view.container_settled:
                self._start("insert", view.hole_positions[b - 1])
        elif self._phase == "insert" and self._phase_t >= self.insert_time:
            b = self._queue.pop(0)
            events.append(WorkerEvent("insert", t, block=b))
            self._held = None
            self._phase, self._phase_t = "idle", 0.0
            if not self._queue:
                self._start("return", self._rest())
        duration = {
            "reach": self.reach_time,
            "carry": self.carry_time,
            "insert": self.insert_time,
            "return": self.reach_time,
        }.get(self._phase)
        if duration is not None:
            frac = _minjerk(self._phase_t / duration)
            self._wrist = self._from + frac * (self._to - self._from)
        done = not self._queue and self._phase == "return" and self._phase_t >= self.reach_time
        return WorkerStep(
            self._keypoints(), intention, self._phase, tuple(events), self._held, done
        )
