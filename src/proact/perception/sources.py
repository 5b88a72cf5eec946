"""Keypoint sources: a simulated sensor, recorded files and OpenPose JSON.

Every source produces `RawFrame`s: (9, 3) keypoints [m] in the world frame, order
`proact.human.body.KEYPOINTS`, with the capture time `stamp` [s]. A missing keypoint is a row
of NaN. Frames reach the filter late (latency), some never (drops), possibly out of order.

The contract, `KeypointSource`: `frames_until(t)` returns the frames that have arrived by
time `t` [s] and were not returned before, in arrival order. `check_keypoint_source(make)`
drives a source from `make()` twice and raises `SourceContractError` naming what is wrong
(Gymnasium's `check_env` for keypoint sources). The implementations:

- `SimulatedSource(SimulatedSensor(config, rng), truth)`: ground truth `truth(t)` plus the
  faults seen in the recorded data: Gaussian noise, latency with jitter, whole-frame drops,
  missed keypoints (occlusions lasting a few frames) and tracking glitches (a keypoint jumps
  0.1-0.3 m for one or a few frames); and, off by default (for red-team tests), long skeleton
  dropouts (0.2-2 s), NaN/inf values, bad first sightings (the first frames of a sighting
  offset by up to 3 m) and ghost skeletons (a second skeleton 0.5-1 m away, listed before or
  after the worker's). `SimulatedSensor.observe(t, truth)` is the same sensor driven by the
  caller (as the simulator does).
- `RecordedSource`: replays a (T, 9, 3) array at its frame rate; `RecordedSource.from_recording`
  reads a Human_Assembly_Data file (`proact.human.recorded`), `RecordedSource.from_openpose`
  a sequence of OpenPose JSON files.
- `read_openpose_json` / `read_openpose_sequence`: OpenPose's per-frame JSON output, either
  BODY_25 2-D keypoints back-projected with a given depth and camera intrinsics, or 3-D keypoints.
"""

from __future__ import annotations

import heapq
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.errors import PerceptionError
from proact.human.body import KEYPOINTS
from proact.human.recorded import RecordedPlacement, check_metres, read_recording

__all__ = [
    "CameraIntrinsics",
    "KeypointSource",
    "RawFrame",
    "RecordedSource",
    "SensorConfig",
    "SimulatedSensor",
    "SimulatedSource",
    "SourceContractError",
    "check_keypoint_source",
    "depth_at_pixels",
    "read_openpose_json",
    "read_openpose_sequence",
]

FloatArray = NDArray[np.float64]
N_KP = len(KEYPOINTS)


@dataclass(frozen=True)
class RawFrame:
    """One sensor frame: `keypoints` (9, 3) [m] world frame (NaN rows = missing), `stamp` [s].

    `stamp` is the capture time; `arrival` [s] when the frame reached the consumer (>= stamp).
    `others`: further skeletons (each (9, 3)) the detector found in the same image (a second
    person, or a ghost); the order of people in a frame means nothing (`skeletons`).
    """

    stamp: float
    keypoints: FloatArray
    arrival: float = float("nan")
    others: tuple[FloatArray, ...] = ()

    def __post_init__(self) -> None:
        k = np.asarray(self.keypoints, dtype=np.float64)
        if k.shape != (N_KP, 3):
            raise PerceptionError(f"RawFrame: keypoints must be ({N_KP}, 3), got {k.shape}")
        object.__setattr__(self, "keypoints", k)
        if not np.isfinite(self.arrival):
            object.__setattr__(self, "arrival", float(self.stamp))
        if self.others:
            others = tuple(np.asarray(o, dtype=np.float64) for o in self.others)
            for o in others:
                if o.shape != (N_KP, 3):
                    raise PerceptionError(
                        f"RawFrame: other skeletons must be ({N_KP}, 3), got {o.shape}"
                    )
            object.__setattr__(self, "others", others)

    @property
    def skeletons(self) -> tuple[FloatArray, ...]:
        """Every skeleton of the frame, (9, 3) each: `keypoints` first, then `others`."""
        return (self.keypoints, *self.others)


@runtime_checkable
class KeypointSource(Protocol):
    """Delivers keypoint frames as time passes.

    `frames_until(t)` returns the `RawFrame`s that have arrived by time `t` [s] (arrival <= t)
    and were not returned before, in arrival order; `t` does not decrease between calls.
    """

    def frames_until(self, t: float) -> list[RawFrame]: ...


# --------------------------------------------------------------------------- simulated sensor


class SensorConfig(Config):
    """Fault model of the simulated keypoint sensor (defaults: a RealSense + OpenPose rig).

    The noise default (1 cm per axis) is about the frame-to-frame scatter of the recorded wrists
    at rest; glitch sizes (0.1-0.3 m) and their rarity follow the recorded data's faults.
    """

    rate: float = Field(30.0, gt=0.0)  # [Hz] camera frame rate
    noise_std: float = Field(0.01, ge=0.0)  # [m] per axis, isotropic Gaussian
    latency: float = Field(0.05, ge=0.0)  # [s] mean capture-to-arrival delay
    latency_jitter: float = Field(0.01, ge=0.0)  # [s] std of the delay (truncated at 0)
    drop_prob: float = Field(0.02, ge=0.0, le=1.0)  # whole frame never arrives
    miss_prob: float = Field(0.01, ge=0.0, le=1.0)  # per keypoint and frame: occlusion starts
    miss_mean_frames: float = Field(3.0, ge=1.0)  # mean occlusion length [frames]
    jump_prob: float = Field(0.003, ge=0.0, le=1.0)  # per keypoint and frame: glitch starts
    jump_min: float = Field(0.1, ge=0.0)  # [m] glitch offset size, uniform in [min, max]
    jump_max: float = Field(0.3, ge=0.0)  # [m]
    jump_mean_frames: float = Field(1.5, ge=1.0)  # mean glitch length [frames]
    # Red-team faults, off by default (no random draw is made for a fault that is off).
    dropout_prob: float = Field(0.0, ge=0.0, le=1.0)  # per frame: the skeleton vanishes (NaN)
    dropout_min: float = Field(0.2, ge=0.0)  # [s] dropout length, uniform in [min, max]
    dropout_max: float = Field(2.0, ge=0.0)  # [s]
    # [s] (start, length): one more dropout at a stated time (red-team: timed with an attack)
    dropout_at: tuple[float, float] | None = None
    nonfinite_prob: float = Field(0.0, ge=0.0, le=1.0)  # per keypoint and frame: NaN or +-inf
    bad_first_prob: float = Field(0.0, ge=0.0, le=1.0)  # a sighting starts with bad frames
    bad_first_frames: int = Field(2, ge=1)  # frames of a bad first sighting
    bad_first_min: float = Field(0.5, ge=0.0)  # [m] its offset, uniform in [min, max]
    bad_first_max: float = Field(3.0, ge=0.0)  # [m]
    ghost_prob: float = Field(0.0, ge=0.0, le=1.0)  # per frame: a ghost skeleton appears
    ghost_min: float = Field(0.5, ge=0.0)  # [m] its horizontal distance, uniform in [min, max]
    ghost_max: float = Field(1.0, ge=0.0)  # [m]
    ghost_duration: float = Field(2.0, gt=0.0)  # [s]
    ghost_first_prob: float = Field(0.5, ge=0.0, le=1.0)  # per frame: listed before the worker

    @model_validator(mode="after")
    def _ranges(self) -> SensorConfig:
        for lo, hi in (
            ("jump_min", "jump_max"),
            ("dropout_min", "dropout_max"),
            ("bad_first_min", "bad_first_max"),
            ("ghost_min", "ghost_max"),
        ):
            if getattr(self, hi) < getattr(self, lo):
                raise ValueError(f"{hi} must be >= {lo}")
        return self

    @classmethod
    def perfect(cls) -> SensorConfig:
        """No noise, no delay, no faults (ground truth at the frame rate)."""
        return cls(
            noise_std=0.0,
            latency=0.0,
            latency_jitter=0.0,
            drop_prob=0.0,
            miss_prob=0.0,
            jump_prob=0.0,
        )


@dataclass
class SensorTruth:
    """What the sensor did to one frame (for tests and evaluation)."""

    stamp: float
    keypoints: FloatArray  # (9, 3) true keypoints at capture
    dropped: bool
    missed: NDArray[np.bool_]  # (9,)
    jumped: NDArray[np.bool_]  # (9,)
    faulty: bool = False  # a red-team fault (dropout, bad first sighting) hit the whole frame
    ghost: FloatArray | None = None  # (9, 3) the ghost skeleton shown, if any


@dataclass
class SimulatedSensor:
    """Ground truth plus noise, latency, drops, occlusions and glitches; all draws from `rng`.

    Call `observe(t, keypoints_true)` every simulation tick (at least at the frame rate); it
    captures a frame whenever a capture time has passed (using the truth given at that tick) and
    returns the frames that have arrived by `t`, in arrival order.
    """

    config: SensorConfig
    rng: np.random.Generator
    t0: float = 0.0  # [s] first capture time
    history: list[SensorTruth] = field(default_factory=list)
    keep_history: bool = False
    _next_capture: float = field(init=False)
    _queue: list[tuple[float, int, RawFrame]] = field(init=False, default_factory=list)
    _miss_left: NDArray[np.int64] = field(init=False)
    _jump_left: NDArray[np.int64] = field(init=False)
    _jump_offset: FloatArray = field(init=False)
    _count: int = field(init=False, default=0)
    _dropout_until: float = field(init=False, default=-np.inf)
    _bad_left: int = field(init=False, default=0)
    _bad_offset: FloatArray = field(init=False)
    _sighting: bool = field(init=False, default=True)  # the next shown frame starts a sighting
    _ghost_until: float = field(init=False, default=-np.inf)
    _ghost_offset: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self._next_capture = self.t0
        self._miss_left = np.zeros(N_KP, dtype=np.int64)
        self._jump_left = np.zeros(N_KP, dtype=np.int64)
        self._jump_offset = np.zeros((N_KP, 3))
        self._bad_offset = np.zeros((N_KP, 3))
        self._ghost_offset = np.zeros(3)

    def _red_team(
        self, stamp: float, truth: FloatArray, meas: FloatArray
    ) -> tuple[FloatArray, tuple[FloatArray, ...], bool, FloatArray | None]:
        """The off-by-default faults applied to one frame's measurement `meas` (9, 3): returns
        the worker's skeleton, the other skeletons, whether a fault hit the whole frame, and
        the ghost. Draws nothing for a fault whose probability is 0."""
        c, rng = self.config, self.rng
        faulty = False
        if c.dropout_prob > 0.0 and stamp >= self._dropout_until and rng.random() < c.dropout_prob:
            self._dropout_until = stamp + rng.uniform(c.dropout_min, c.dropout_max)
        if c.dropout_at is not None and c.dropout_at[0] <= stamp < sum(c.dropout_at):
            self._dropout_until = max(self._dropout_until, sum(c.dropout_at))
        if stamp < self._dropout_until:
            meas = np.full((N_KP, 3), np.nan)
            self._sighting = True
            faulty = True
        elif c.bad_first_prob > 0.0 and self._sighting:
            self._sighting = False
            if rng.random() < c.bad_first_prob:
                self._bad_left = c.bad_first_frames
                d = rng.normal(size=3)
                d *= rng.uniform(c.bad_first_min, c.bad_first_max) / max(
                    float(np.linalg.norm(d)), 1e-12
                )
                whole = rng.random() < 0.5  # the whole skeleton, else one keypoint
                self._bad_offset = np.zeros((N_KP, 3))
                if whole:
                    self._bad_offset[:] = d
                else:
                    self._bad_offset[int(rng.integers(N_KP))] = d
        if self._bad_left > 0 and not faulty:
            self._bad_left -= 1
            meas = meas + self._bad_offset
            faulty = True
        if c.nonfinite_prob > 0.0:
            rows = np.flatnonzero(rng.random(N_KP) < c.nonfinite_prob)
            if rows.size:  # one coordinate of the keypoint becomes NaN, +inf or -inf
                meas = meas.copy()
                cols = rng.integers(3, size=rows.size)
                meas[rows, cols] = rng.choice(np.array([np.nan, np.inf, -np.inf]), size=rows.size)
        others: tuple[FloatArray, ...] = ()
        ghost = None
        if c.ghost_prob > 0.0:
            if stamp >= self._ghost_until and rng.random() < c.ghost_prob:
                self._ghost_until = stamp + c.ghost_duration
                ang = rng.uniform(0.0, 2.0 * np.pi)
                dist = rng.uniform(c.ghost_min, c.ghost_max)
                self._ghost_offset = dist * np.array([np.cos(ang), np.sin(ang), 0.0])
            if stamp < self._ghost_until:
                ghost = (
                    truth + self._ghost_offset + rng.normal(0.0, max(c.noise_std, 1e-9), (N_KP, 3))
                )
                if rng.random() < c.ghost_first_prob:
                    meas, others = ghost, (meas,)
                else:
                    others = (ghost,)
        return meas, others, faulty, ghost

    def _durations(self, n: int, mean: float) -> NDArray[np.int64]:
        # Geometric lengths >= 1 frame with the given mean.
        return np.asarray(self.rng.geometric(1.0 / mean, size=n), dtype=np.int64)

    def _capture(self, stamp: float, truth: FloatArray) -> None:
        c, rng = self.config, self.rng
        # Occlusions (missed keypoints) and glitches evolve even when the frame is dropped.
        # (a draw of size 0 takes nothing from the generator: skipping it changes no stream)
        start_miss = (self._miss_left == 0) & (rng.random(N_KP) < c.miss_prob)
        n_miss = int(np.count_nonzero(start_miss))
        if n_miss:
            self._miss_left[start_miss] = self._durations(n_miss, c.miss_mean_frames)
        start_jump = (self._jump_left == 0) & (rng.random(N_KP) < c.jump_prob)
        n_jump = int(np.count_nonzero(start_jump))
        if n_jump:
            d = rng.normal(size=(n_jump, 3))
            d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
            self._jump_offset[start_jump] = d * rng.uniform(c.jump_min, c.jump_max, (n_jump, 1))
            self._jump_left[start_jump] = self._durations(n_jump, c.jump_mean_frames)
        missed = self._miss_left > 0
        jumped = (self._jump_left > 0) & ~missed
        noise = rng.normal(0.0, c.noise_std, (N_KP, 3)) if c.noise_std > 0 else np.zeros((N_KP, 3))
        dropped = bool(rng.random() < c.drop_prob)
        delay = max(0.0, c.latency + c.latency_jitter * float(rng.normal()))
        self._miss_left = np.maximum(self._miss_left - 1, 0)
        self._jump_left = np.maximum(self._jump_left - 1, 0)
        meas = np.asarray(truth, dtype=np.float64) + noise
        if np.count_nonzero(jumped):
            meas[jumped] += self._jump_offset[jumped]
        if np.count_nonzero(missed):
            meas[missed] = np.nan
        meas, others, faulty, ghost = self._red_team(stamp, np.asarray(truth, float), meas)
        if self.keep_history:
            self.history.append(
                SensorTruth(
                    stamp, np.array(truth, dtype=float), dropped, missed, jumped, faulty, ghost
                )
            )
        if not dropped:
            frame = RawFrame(stamp, meas, stamp + delay, others)
            heapq.heappush(self._queue, (frame.arrival, self._count, frame))

    def observe(self, t: float, keypoints_true: ArrayLike) -> list[RawFrame]:
        """Capture (if due) from `keypoints_true` (9, 3) at time `t` [s]; frames arrived by `t`."""
        truth = np.asarray(keypoints_true, dtype=np.float64)
        if truth.shape != (N_KP, 3):
            raise PerceptionError(f"SimulatedSensor: truth must be ({N_KP}, 3), got {truth.shape}")
        period = 1.0 / self.config.rate
        if self._next_capture <= t + 1e-12:
            # The frame shows the truth of this tick, so it is stamped with this tick's time;
            # capture times missed between ticks are skipped (the camera was not read).
            self._capture(t, truth)
            while self._next_capture <= t + 1e-12:
                self._count += 1
                self._next_capture = self.t0 + self._count * period
        out: list[RawFrame] = []
        while self._queue and self._queue[0][0] <= t + 1e-12:
            out.append(heapq.heappop(self._queue)[2])
        return out


@dataclass
class SimulatedSource:
    """`sensor` watching the ground truth `truth(t)` (9, 3) [m, world frame]: a `KeypointSource`.

    `frames_until(t)` is `sensor.observe(t, truth(t))`, so call it every simulation tick (at
    least at the sensor's frame rate), as `SimulatedSensor.observe` asks.
    """

    sensor: SimulatedSensor
    truth: Callable[[float], ArrayLike]

    def frames_until(self, t: float) -> list[RawFrame]:
        return self.sensor.observe(t, self.truth(t))


# --------------------------------------------------------------------------- recorded source


@dataclass
class RecordedSource:
    """Replays world-frame keypoints `keypoints` (T, 9, 3) captured at `fps` [Hz] from `t0`.

    `frames_until(t)` returns the frames captured at or before `t - latency` not yet returned.
    NaN rows are passed on as they are (the filter copes with them).
    """

    keypoints: FloatArray
    fps: float = 30.0
    t0: float = 0.0
    latency: float = 0.0  # [s]
    _next: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        k = np.asarray(self.keypoints, dtype=np.float64)
        if k.ndim != 3 or k.shape[1:] != (N_KP, 3):
            raise PerceptionError(
                f"RecordedSource: keypoints must be (T, {N_KP}, 3), got {k.shape}"
            )
        if not self.fps > 0:
            raise PerceptionError(f"RecordedSource: fps must be positive, got {self.fps}")
        self.keypoints = k

    def __len__(self) -> int:
        return int(self.keypoints.shape[0])

    @property
    def duration(self) -> float:
        """[s] from the first to the last frame."""
        return (len(self) - 1) / self.fps

    def stamp(self, i: int) -> float:
        return self.t0 + i / self.fps

    def frames_until(self, t: float) -> list[RawFrame]:
        out = []
        while self._next < len(self) and self.stamp(self._next) + self.latency <= t + 1e-12:
            s = self.stamp(self._next)
            out.append(RawFrame(s, self.keypoints[self._next], s + self.latency))
            self._next += 1
        return out

    def reset(self) -> None:
        self._next = 0

    @classmethod
    def from_recording(
        cls, path: str | Path, placement: RecordedPlacement | None = None, *, latency: float = 0.0
    ) -> RecordedSource:
        """A Human_Assembly_Data file (`proact.human.recorded`) placed in the world frame by
        `placement` and replayed at its `fps` from t = 0, `latency` [s] late."""
        placement = placement or RecordedPlacement()
        return cls(read_recording(path).to_world(placement), placement.fps, latency=latency)

    @classmethod
    def from_openpose(
        cls,
        paths: Sequence[str | Path],
        *,
        fps: float = 30.0,
        t0: float = 0.0,
        latency: float = 0.0,
        depth: float | ArrayLike | None = None,
        intrinsics: CameraIntrinsics | None = None,
        T_world_cam: ArrayLike | None = None,
        min_confidence: float = 0.1,
        units_per_metre: float = 1.0,
    ) -> RecordedSource:
        """OpenPose per-frame JSON files (sorted by name) replayed at `fps` from `t0`, `latency`
        [s] late: the frames of `read_openpose_sequence` (same arguments), same stamps."""
        if not paths:
            raise PerceptionError("RecordedSource.from_openpose: no OpenPose files given")
        frames = read_openpose_sequence(
            paths,
            fps=fps,
            t0=t0,
            depth=depth,
            intrinsics=intrinsics,
            T_world_cam=T_world_cam,
            min_confidence=min_confidence,
            units_per_metre=units_per_metre,
        )
        return cls(np.stack([f.keypoints for f in frames]), fps, t0, latency)


# --------------------------------------------------------------------------- OpenPose JSON


class CameraIntrinsics(Config):
    """Pinhole intrinsics [pixels]: u = fx X / Z + cx, v = fy Y / Z + cy."""

    fx: float = Field(gt=0.0)
    fy: float = Field(gt=0.0)
    cx: float
    cy: float


def _fail(path: Path | str, what: str) -> PerceptionError:
    return PerceptionError(f"{path}: {what}")


def _person_array(path: Path | str, person: dict[str, object], key: str, width: int) -> FloatArray:
    raw = person.get(key)
    if not isinstance(raw, list):
        raise _fail(path, f"'{key}' must be a list of numbers")
    if any(isinstance(v, list) for v in raw):
        raise _fail(
            path,
            f"'{key}' must be one flat list [x, y, ..., score, x, y, ...] as OpenPose writes it, "
            "got a nested list (one list per keypoint?)",
        )
    try:
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(path, f"'{key}' holds values that are not numbers") from None
    if arr.ndim != 1 or arr.size % width:
        raise _fail(
            path,
            f"'{key}' must hold keypoints x {width} values (BODY_25: 25 x {width}), "
            f"got {arr.size} values",
        )
    n = arr.size // width
    if n == 18:
        raise _fail(
            path,
            f"'{key}' holds 18 keypoints: a COCO-18 file (OpenPose --model_pose COCO), whose "
            "keypoint order differs; proact reads BODY_25 (25 keypoints)",
        )
    if n < N_KP:
        raise _fail(
            path,
            f"'{key}' must hold >= {N_KP} keypoints x {width} values (BODY_25: 25 x {width}), "
            f"got {arr.size} values ({n} keypoints)",
        )
    return arr.reshape(-1, width)[:N_KP]


def depth_at_pixels(
    depth_image: FloatArray, u: FloatArray, v: FloatArray, half: int = 2
) -> FloatArray:
    """Depth [m] (n,) at pixels (u, v) (n,): the median of the valid (> 0, finite) depths in
    the (2 half + 1)^2 window around each rounded pixel; NaN outside the image or if none is
    valid (depth cameras write 0 where they have no depth)."""
    h, w = depth_image.shape
    out = np.full(u.shape, np.nan)
    for i, (ui, vi) in enumerate(zip(u.tolist(), v.tolist(), strict=True)):
        if not (np.isfinite(ui) and np.isfinite(vi)):
            continue
        c, r = round(ui), round(vi)
        if not (0 <= c < w and 0 <= r < h):
            continue
        win = depth_image[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1]
        good = win[np.isfinite(win) & (win > 0)]
        if good.size:
            out[i] = float(np.median(good))
    return out


def read_openpose_json(
    path: str | Path,
    *,
    depth: float | ArrayLike | None = None,
    intrinsics: CameraIntrinsics | None = None,
    T_world_cam: ArrayLike | None = None,
    person: int | None = None,
    min_confidence: float = 0.1,
    units_per_metre: float = 1.0,
) -> FloatArray:
    """(9, 3) world keypoints [m] of one person from an OpenPose JSON file.

    With `depth` [m] (a scalar, one value per BODY_25 keypoint, (25,) or (9,), or a depth image
    (H, W) aligned with the colour image, sampled by `depth_at_pixels`) and `intrinsics`, the
    2-D `pose_keypoints_2d` are back-projected; otherwise the 3-D
    `pose_keypoints_3d` (x, y, z, score; divided by `units_per_metre`, e.g. 1000 for mm) are used.
    Points are then mapped by `T_world_cam` (4, 4) (identity if None). A keypoint with
    confidence below `min_confidence` (OpenPose writes 0 for undetected) is NaN.
    `person`: index in "people"; None takes the person with the highest summed confidence over
    the nine keypoints. No person in the file gives all-NaN keypoints.
    Malformed files raise `PerceptionError` naming the file.
    """
    path = Path(path)
    if not (np.isfinite(units_per_metre) and units_per_metre > 0):
        raise _fail(path, f"units_per_metre must be > 0 (e.g. 1000 for mm), got {units_per_metre}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise _fail(path, "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(path, f"cannot read file ({exc})") from None
    except json.JSONDecodeError as exc:
        raise _fail(
            path, f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("people"), list):
        raise _fail(path, "expected an object with a 'people' list (OpenPose --write_json output)")
    people = data["people"]
    use_2d = depth is not None
    if use_2d and intrinsics is None:
        raise _fail(path, "2-D keypoints need camera intrinsics to back-project with depth")
    key, width = ("pose_keypoints_2d", 3) if use_2d else ("pose_keypoints_3d", 4)
    if not people:
        return np.full((N_KP, 3), np.nan)
    arrays = []
    for i, p in enumerate(people):
        if not isinstance(p, dict):
            raise _fail(path, f"people[{i}] must be an object")
        arrays.append(_person_array(path, p, key, width))
    if person is None:
        idx = int(np.argmax([np.nansum(a[:, -1]) for a in arrays]))
    elif 0 <= person < len(arrays):
        idx = person
    else:
        raise _fail(path, f"person {person} requested, file has {len(arrays)}")
    a = arrays[idx]
    conf = a[:, -1]
    if use_2d:
        assert intrinsics is not None
        u, v = a[:, 0], a[:, 1]
        dd = np.asarray(depth, dtype=np.float64)
        if dd.ndim == 2 and dd.size > 25:
            zz = depth_at_pixels(dd, u, v)
        else:
            zz = dd.ravel()
            if zz.size == 1:
                zz = np.full(N_KP, zz[0])
            elif zz.size in (N_KP, 25):
                zz = zz[:N_KP]
            else:
                raise _fail(
                    path, f"depth must be a scalar, 9 or 25 values or a depth image, got {dd.shape}"
                )
        pts = np.column_stack(
            [(u - intrinsics.cx) / intrinsics.fx * zz, (v - intrinsics.cy) / intrinsics.fy * zz, zz]
        )
        pts[~(zz > 0)] = np.nan
    else:
        pts = a[:, :3] / units_per_metre
    pts[~(conf >= min_confidence) | ~np.isfinite(pts).all(axis=1)] = np.nan
    check_metres(pts, f"{path} ({key} / units_per_metre {units_per_metre:g})")
    if T_world_cam is not None:
        T = np.asarray(T_world_cam, dtype=np.float64)
        if T.shape != (4, 4):
            raise PerceptionError(f"T_world_cam must be (4, 4), got {T.shape}")
        pts = pts @ T[:3, :3].T + T[:3, 3]
    return np.asarray(pts)


def read_openpose_sequence(
    paths: Sequence[str | Path],
    *,
    fps: float = 30.0,
    t0: float = 0.0,
    depth: float | ArrayLike | None = None,
    intrinsics: CameraIntrinsics | None = None,
    T_world_cam: ArrayLike | None = None,
    min_confidence: float = 0.1,
    units_per_metre: float = 1.0,
) -> list[RawFrame]:
    """Frames from OpenPose per-frame JSON files (sorted by name), stamped t0 + i / fps."""
    files = sorted(Path(p) for p in paths)
    return [
        RawFrame(
            t0 + i / fps,
            read_openpose_json(
                f,
                depth=depth,
                intrinsics=intrinsics,
                T_world_cam=T_world_cam,
                min_confidence=min_confidence,
                units_per_metre=units_per_metre,
            ),
        )
        for i, f in enumerate(files)
    ]


# --------------------------------------------------------------------------- contract checker


class SourceContractError(PerceptionError):
    """A keypoint source breaks the `KeypointSource` contract (`check_keypoint_source`)."""


_K = {name: i for i, name in enumerate(KEYPOINTS)}
_UP = np.array([0.0, 0.0, 1.0])
WORKSPACE_LOW = np.array([-4.0, -4.0, -1.5])  # [m] world-frame box every keypoint lies in
WORKSPACE_HIGH = np.array([4.0, 4.0, 3.0])  # [m]
_BONES: dict[str, tuple[str, str, float, float]] = {  # name: (keypoint, keypoint, min, max [m])
    "shoulder width": ("l_shoulder", "r_shoulder", 0.15, 0.6),
    "right upper arm": ("r_shoulder", "r_elbow", 0.1, 0.5),
    "left upper arm": ("l_shoulder", "l_elbow", 0.1, 0.5),
    "right forearm": ("r_elbow", "r_wrist", 0.1, 0.5),
    "left forearm": ("l_elbow", "l_wrist", 0.1, 0.5),
    "neck to shoulder midpoint": ("neck", "shoulders", 0.0, 0.1),
}


def _median_where_seen(values: FloatArray) -> float | None:
    """Median of the finite entries of (n,) `values`; None if there are none."""
    v = values[np.isfinite(values)]
    return float(np.median(v)) if v.size else None


def _check_body(name: str, K: FloatArray) -> int:
    """Units, frame and keypoint order from (n, 9, 3) keypoints: medians over the frames that
    show the keypoints each check needs (robust to glitches). Returns how many checks ran."""
    pts = {n: K[:, i] for n, i in _K.items()}
    pts["shoulders"] = 0.5 * (pts["l_shoulder"] + pts["r_shoulder"])
    left = pts["l_shoulder"] - pts["r_shoulder"]  # toward the person's left
    fwd = np.cross(left, _UP)  # left x up = forward, for a person with z up
    fwd /= np.maximum(np.linalg.norm(fwd, axis=1, keepdims=True), 1e-9)
    checks: list[tuple[str, FloatArray, float, float]] = [
        (f"{bone} [m]", np.linalg.norm(pts[a] - pts[b], axis=1), lo, hi)
        for bone, (a, b, lo, hi) in _BONES.items()
    ]
    z = {n: p[:, 2] for n, p in pts.items()}  # heights [m]
    nose_ahead = np.sum((pts["nose"] - pts["neck"]) * fwd, axis=1)
    checks += [
        ("neck above mid_hip (z up) [m]", z["neck"] - z["mid_hip"], 0.2, 1.2),
        ("nose above neck [m]", z["nose"] - z["neck"], 0.0, 0.5),
        ("right shoulder level with the neck [m]", z["r_shoulder"] - z["neck"], -0.1, 0.1),
        ("left shoulder level with the neck [m]", z["l_shoulder"] - z["neck"], -0.1, 0.1),
        ("nose in front of the neck (left/right order) [m]", nose_ahead, 0.0, 0.5),
        ("facing the robot (forward x < 0)", fwd[:, 0], -1.0, 0.0),
        ("across the table from the robot (neck x > 0) [m]", pts["neck"][:, 0], 0.0, 4.0),
    ]
    ran = 0
    for what, values, lo, hi in checks:
        med = _median_where_seen(values)
        if med is None:
            continue
        ran += 1
        if not lo <= med <= hi:
            raise SourceContractError(
                f"{name}: {what}: median {med:.3f} outside [{lo}, {hi}]: not metres in the world "
                f"frame (z up, worker on +x) in the order {', '.join(KEYPOINTS)}?"
            )
    return ran


def check_keypoint_source(
    make: Callable[[], KeypointSource],
    *,
    duration: float = 5.0,
    dt: float = 0.01,
    t_start: float = 0.0,
    ordered: bool = True,
) -> list[RawFrame]:
    """Drive a fresh source from `make()` twice and check the `KeypointSource` contract.

    `frames_until(t)` is called every `dt` [s] for t in [t_start, t_start + duration]. Checks:
    the source is a `KeypointSource` and returns lists of `RawFrame`; keypoints are (9, 3)
    float64, each row finite or all NaN (an unseen keypoint), within the workspace box
    (`WORKSPACE_LOW`..`WORKSPACE_HIGH` [m]); stamps and arrivals finite, stamp <= arrival <=
    t of the call, arrivals non-decreasing, no frame twice, stamps non-decreasing (unless
    not `ordered`: a source with latency jitter may deliver a late frame after a newer one);
    median body measures (bone lengths, the torso upright in z, the nose in front of the
    shoulder line, the worker on +x facing -x) those of metres in the world frame in the
    order `KEYPOINTS`; at least one frame and one body measure; and the second run equal to
    the first bit for bit (same seed, same file). Returns the first run's frames; raises
    `SourceContractError` naming the source, the frame and the fault.
    """
    times = t_start + dt * np.arange(round(duration / dt) + 1)

    def run() -> tuple[str, list[tuple[float, RawFrame]]]:
        src = make()
        name = type(src).__name__
        if not isinstance(src, KeypointSource):
            raise SourceContractError(f"{name} does not implement KeypointSource.frames_until")
        out: list[tuple[float, RawFrame]] = []
        for t in times.tolist():
            got = src.frames_until(t)
            if not isinstance(got, list):
                raise SourceContractError(f"{name}: frames_until returned {type(got).__name__}")
            out.extend((t, f) for f in got)
        return name, out

    name, first = run()
    if not first:
        raise SourceContractError(f"{name}: delivered no frame in {duration} s")
    last_arrival, last_stamp = -np.inf, -np.inf
    for i, (t, f) in enumerate(first):
        if not isinstance(f, RawFrame):
            raise SourceContractError(f"{name} frame {i}: {type(f).__name__}, want RawFrame")
        where = f"{name} frame {i} (stamp {f.stamp!r})"
        k = f.keypoints
        if not isinstance(k, np.ndarray) or k.shape != (N_KP, 3) or k.dtype != np.float64:
            raise SourceContractError(f"{where}: keypoints must be a ({N_KP}, 3) float64 array")
        seen = np.isfinite(k).all(axis=1)
        if not (seen | np.isnan(k).all(axis=1)).all():
            bad = [KEYPOINTS[j] for j in np.flatnonzero(~seen & ~np.isnan(k).all(axis=1))]
            raise SourceContractError(f"{where}: rows {bad} are neither finite nor all NaN")
        if ((k[seen] < WORKSPACE_LOW) | (k[seen] > WORKSPACE_HIGH)).any():
            raise SourceContractError(
                f"{where}: keypoints outside the workspace box {WORKSPACE_LOW.tolist()}.."
                f"{WORKSPACE_HIGH.tolist()} m: not metres in the world frame?"
            )
        if not (np.isfinite(f.stamp) and np.isfinite(f.arrival)):
            raise SourceContractError(f"{where}: stamp and arrival must be finite")
        if not f.stamp <= f.arrival <= t + 1e-9:
            raise SourceContractError(
                f"{where}: want stamp <= arrival {f.arrival!r} <= the time asked {t!r}"
            )
        if f.arrival < last_arrival:
            raise SourceContractError(f"{where}: arrived before the frame returned before it")
        if ordered and f.stamp < last_stamp:
            raise SourceContractError(f"{where}: stamp earlier than the frame before it")
        last_arrival, last_stamp = f.arrival, max(last_stamp, f.stamp)
    stamps = [f.stamp for _, f in first]
    if len(set(stamps)) != len(stamps):
        raise SourceContractError(f"{name}: a frame was returned twice (repeated stamps)")
    if not _check_body(name, np.stack([f.keypoints for _, f in first])):
        raise SourceContractError(f"{name}: no frame shows two connected keypoints to check")
    _, second = run()
    if len(second) != len(first):
        raise SourceContractError(
            f"{name}: a second source from make() gave {len(second)} frames, not {len(first)}"
        )
    for i, ((ta, a), (tb, b)) in enumerate(zip(first, second, strict=True)):
        same = (
            ta == tb
            and a.stamp == b.stamp
            and a.arrival == b.arrival
            and np.array_equal(a.keypoints, b.keypoints, equal_nan=True)
        )
        if not same:
            raise SourceContractError(
                f"{name} frame {i}: the second run differs (not deterministic)"
            )
    return [f for _, f in first]
