"""Object perception: YOLO-style detections of blocks and the container, and insertion events.

`ObjectDetector(config, rng).detect(t, block_positions, container_position)` returns what a
2-D detector plus depth would give each frame: per visible object a `Detection` (label, noisy
3-D position, confidence), with misses (a visible object not reported), occasional false
positives (a spurious "block" somewhere on the table) and confidences drawn so that true
detections tend to score higher than false ones.

`InsertionDetector(config, rng).observe(t, events, remaining)` turns the true "insert" events
into the detected ones the progress tracker sees (`proact.task.ProgressTracker.update` reads
`.kind == "insert"` and `.block`): each true insertion is missed with probability `p_miss`,
reported after `delay` [s] otherwise, and false alarms (a block that was not inserted) arrive as
a Poisson process of rate `false_rate` [1/s], naming a block uniformly among `remaining`.

In an episode (default `ObjectPerceptionConfig.kind = "perceived"`) the simulation side runs
an `ObjectCamera` (the detector at its frame rate and latency, with the hand hiding the blocks
it covers and, mostly, the block it holds, plus the insertion detector), and the robot side an
`ObjectMap` that turns the detections into the blocks believed on the table (12, 3) (NaN: not
there). `kind = "exact"` passes the true table and insertions through, as before.

Default figures (assumptions for a YOLO-class detector on an RGB-D camera about 1 m from the
table, a small model such as YOLOv5s / YOLOv8n fine-tuned on the 12 coloured blocks):

- rate 15 Hz and latency 0.07 s: inference itself is ~5-10 ms on a desktop GPU (~20-40 ms on
  a Jetson-class board) at 640 px; the camera's exposure and transfer, depth alignment and the
  3-D lift add tens of ms, and the detector shares the camera with the 30 Hz keypoint network.
- position noise 0.01 m per axis: a box centre good to 2-5 px at ~1.5 mm/px, and the depth of
  a structured-light / stereo camera at 1 m good to ~1 % (RealSense D4xx class).
- a visible block missed in 5 % of frames (per-frame recall ~0.95 at confidence 0.5, what
  fine-tuned single-scene detectors typically reach; COCO-wide mAP50 of small models is only
  ~0.5-0.65, but on 12 known, distinctive objects recall is much higher).
- 0.05 spurious detections per frame anywhere on the worker's side of the table, scored low
  (Beta(2, 5)): a confidence threshold of 0.5 keeps ~11 % of them.
- a block within 0.06 m of the palm is hidden in 85 % of frames (recall collapses beyond
  ~50 % occlusion); the block in the hand is seen (at the palm) in only 30 % of frames.
- insertions (a hole-state classifier, or the block disappearing into the container): missed
  5 %, reported 0.3 s late, false alarms 0.005 /s (one per ~3 minutes).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.errors import PerceptionError
from proact.human.body import KEYPOINTS
from proact.human.scene import WorkerEvent

__all__ = [
    "HAND_LENGTH",
    "Detection",
    "DetectorConfig",
    "InsertionConfig",
    "InsertionDetection",
    "InsertionDetector",
    "ObjectCamera",
    "ObjectCameraConfig",
    "ObjectDetector",
    "ObjectFrame",
    "ObjectMap",
    "ObjectMapConfig",
    "ObjectPerceptionConfig",
    "hand_points",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Detection:
    """One detected object: `label` ("block_<i>" or "container"), `position` (3,) [m] world."""

    label: str
    position: FloatArray
    confidence: float
    stamp: float  # [s] capture time
    true_positive: bool = True  # ground truth, for evaluation only

    @property
    def block(self) -> int | None:
        """The block number of a block detection, else None."""
        return int(self.label.split("_")[1]) if self.label.startswith("block_") else None


class DetectorConfig(Config):
    """Noise and error rates of the object detector (per frame; figures: module docstring)."""

    noise_std: float = Field(0.01, ge=0.0)  # [m] per axis
    container_noise_std: float = Field(0.01, ge=0.0)  # [m] per axis
    p_miss: float = Field(0.05, ge=0.0, le=1.0)  # a visible object is not reported
    false_per_frame: float = Field(0.05, ge=0.0)  # mean spurious detections per frame
    # [m] where spurious detections appear: the worker's side of the table (proact.layout)
    table_x: tuple[float, float] = (0.9, 1.3)
    table_y: tuple[float, float] = (-0.5, 0.5)  # [m]
    n_blocks: int = Field(12, ge=1)


@dataclass
class ObjectDetector:
    """Noisy, imperfect detections of blocks and the container; all draws from `rng`."""

    config: DetectorConfig
    rng: np.random.Generator

    def detect(
        self, t: float, block_positions: ArrayLike, container_position: ArrayLike | None = None
    ) -> list[Detection]:
        """Detections at time `t` [s] of the blocks (n_blocks, 3) [m] (NaN rows: not visible,
        e.g. held or inserted) and of the container (3,) (None: not visible)."""
        c, rng = self.config, self.rng
        blocks = np.asarray(block_positions, dtype=np.float64)
        if blocks.shape != (c.n_blocks, 3):
            raise PerceptionError(
                f"ObjectDetector: block_positions must be ({c.n_blocks}, 3), got {blocks.shape}"
            )
        out: list[Detection] = []
        visible = np.isfinite(blocks).all(axis=1)
        hit = rng.random(c.n_blocks) >= c.p_miss
        noise = rng.normal(0.0, 1.0, (c.n_blocks, 3)) * c.noise_std
        conf = rng.beta(8.0, 2.0, c.n_blocks)
        for i in np.flatnonzero(visible & hit):
            out.append(Detection(f"block_{i + 1}", blocks[i] + noise[i], float(conf[i]), t))
        if container_position is not None:
            p = np.asarray(container_position, dtype=np.float64).reshape(3)
            if np.isfinite(p).all() and rng.random() >= c.p_miss:
                n = rng.normal(0.0, c.container_noise_std, 3)
                out.append(Detection("container", p + n, float(rng.beta(8.0, 2.0)), t))
        for _ in range(int(rng.poisson(c.false_per_frame))):
            pos = np.array([rng.uniform(*c.table_x), rng.uniform(*c.table_y), 0.02])
            label = f"block_{int(rng.integers(1, c.n_blocks + 1))}"
            out.append(Detection(label, pos, float(rng.beta(2.0, 5.0)), t, False))
        return out


@dataclass(frozen=True)
class InsertionDetection:
    """A detected "block inserted" event (duck-types `WorkerEvent` for the progress tracker)."""

    t: float  # [s] when the detection is reported
    block: int
    true_event: bool  # ground truth: False for a false alarm (evaluation only)
    kind: Literal["insert"] = "insert"


class InsertionConfig(Config):
    """Error model of the block-inserted event detector."""

    p_miss: float = Field(0.05, ge=0.0, le=1.0)  # a true insertion is never reported
    false_rate: float = Field(0.005, ge=0.0)  # [1/s] false alarms (Poisson)
    delay: float = Field(0.3, ge=0.0)  # [s] from the insertion to its report


@dataclass
class InsertionDetector:
    """True insert events in, detected insert events (with misses and false alarms) out."""

    config: InsertionConfig
    rng: np.random.Generator
    _pending: list[InsertionDetection] = field(default_factory=list)
    _t_last: float | None = None

    @property
    def pending(self) -> list[InsertionDetection]:
        """Detections made but not reported yet (a copy)."""
        return list(self._pending)

    def observe(
        self, t: float, events: Iterable[WorkerEvent], remaining: Sequence[int]
    ) -> list[InsertionDetection]:
        """Detections reported by time `t` [s].

        `events`: the worker's events since the last call (only kind "insert" is used);
        `remaining`: blocks not yet inserted (false alarms name one of them).
        """
        c, rng = self.config, self.rng
        for ev in events:
            if ev.kind != "insert" or ev.block is None:
                continue
            if rng.random() >= c.p_miss:
                self._pending.append(InsertionDetection(ev.t + c.delay, ev.block, True))
        dt = 0.0 if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        n_false = int(rng.poisson(c.false_rate * dt)) if dt > 0 else 0
        if n_false and len(remaining):
            for tf in np.sort(rng.uniform(t - dt, t, n_false)):
                block = int(remaining[int(rng.integers(len(remaining)))])
                self._pending.append(InsertionDetection(float(tf), block, False))
        due = sorted((d for d in self._pending if d.t <= t + 1e-12), key=lambda d: d.t)
        self._pending = [d for d in self._pending if d.t > t + 1e-12]
        return due


# ---------------------------------------------------------------------- episode wiring
HAND_LENGTH = 0.08  # [m] wrist keypoint to the palm's centre, along the forearm
_R_ELBOW, _R_WRIST = KEYPOINTS.index("r_elbow"), KEYPOINTS.index("r_wrist")
_L_ELBOW, _L_WRIST = KEYPOINTS.index("l_elbow"), KEYPOINTS.index("l_wrist")


def hand_points(keypoints: ArrayLike) -> FloatArray:
    """(2, 3) [m] palm centres (right, left) from keypoints (9, 3) [m] (`KEYPOINTS` order):
    the wrist moved `HAND_LENGTH` along elbow -> wrist. NaN rows where the wrist is unknown;
    the wrist itself where the elbow is unknown or on the wrist."""
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape != (len(KEYPOINTS), 3):
        raise PerceptionError(
            f"hand_points: keypoints must be ({len(KEYPOINTS)}, 3), got {kp.shape}"
        )
    out = np.full((2, 3), np.nan)
    for row, (e, w) in enumerate(((_R_ELBOW, _R_WRIST), (_L_ELBOW, _L_WRIST))):
        wrist = kp[w]
        if not np.isfinite(wrist).all():
            continue
        d = wrist - kp[e]
        n = _norm3(d) if np.isfinite(d).all() else 0.0
        out[row] = wrist + d * (HAND_LENGTH / n) if n > 1e-6 else wrist
    return out


def _norm3(d: FloatArray) -> float:
    """|d| [m] of one vector (3,): `np.linalg.norm`'s own arithmetic for a vector (sqrt of
    d . d), without its Python-level dispatch."""
    return float(np.sqrt(d.dot(d)))


def _near_hand(points: FloatArray, hands: FloatArray, radius: float) -> NDArray[np.bool_]:
    """(n,) each point (n, 3) within `radius` [m] of a finite hand point of `hands` (k, 3)."""
    return _near_finite_hand(points, hands[np.isfinite(hands).all(axis=1)], radius)


def _near_finite_hand(points: FloatArray, hands: FloatArray, radius: float) -> NDArray[np.bool_]:
    """`_near_hand` for hand points (k, 3) already all finite (a frame's tests share them).
    The distances are `np.linalg.norm(..., axis=2)`'s arithmetic: sqrt of the sum of squares."""
    if len(hands) == 0 or len(points) == 0:
        return np.zeros(len(points), dtype=np.bool_)
    x = points[:, None, :] - hands[None, :, :]
    d = np.sqrt(np.add.reduce(x * x, axis=2))
    with np.errstate(invalid="ignore"):
        return np.asarray((d <= radius).any(axis=1), dtype=np.bool_)


class ObjectCameraConfig(Config):
    """The simulated object camera: detector frame rate and latency, hand occlusion, the
    detector's and the insertion detector's error models (figures: module docstring)."""

    rate: float = Field(15.0, gt=0.0, le=100.0)  # [Hz] detector frames
    latency: float = Field(0.07, ge=0.0, le=1.0)  # [s] capture -> detections available
    detector: DetectorConfig = DetectorConfig()
    occlusion_radius: float = Field(0.06, ge=0.0)  # [m] palm centre to block centre
    p_occluded: float = Field(0.85, ge=0.0, le=1.0)  # a block under the palm is hidden
    p_held_visible: float = Field(0.3, ge=0.0, le=1.0)  # the block in hand is seen at the palm
    insertion: InsertionConfig = InsertionConfig()


class ObjectMapConfig(Config):
    """How the robot turns detections into the blocks on the table (`ObjectMap`)."""

    min_confidence: float = Field(0.5, ge=0.0, le=1.0)  # detections below are dropped
    gate: float = Field(0.05, gt=0.0)  # [m] a detection within this of a block's spot is it
    n_confirm: int = Field(2, ge=1)  # consecutive frames that put a block on the table
    # [s] unexplained absence that takes a block off the table: ~5 frames at 15 Hz, so that
    # p_miss = 0.05 alone takes a block off ~0.05^5 * 12 blocks * 13 frames/s ~ 1 in 50 h
    vanish_time: float = Field(0.35, ge=0.0)
    occlusion_radius: float = Field(0.08, ge=0.0)  # [m] a perceived palm this close hides it
    hand_gate: float = Field(0.15, gt=0.0)  # [m] an off-spot detection this close: in hand
    table_z_max: float = Field(0.08, gt=0.0)  # [m] higher detections are not on the table
    # The in-hand test of a block reported inserted (`ObjectMap.watch`): a CUSUM of the
    # per-frame log-likelihood ratio "held" vs "inserted" of seeing it within `held_gate` of a
    # perceived palm. Held, it is seen there in p_held_visible 0.3 x recall 0.95 x P(conf >=
    # 0.5 | Beta(8, 2)) 0.98 x ~0.9 within the gate (the palm is perceived a few cm off) ~ 0.25
    # of frames; inserted, only a false detection can be: 0.05 per frame x P(conf >= 0.5 |
    # Beta(2, 5)) 0.11 x 1/12 labels x the share of the 0.4 m^2 table within 0.08 m of a palm
    # on it (0.05) ~ 2.3e-5, taken 4x higher. A sighting adds ln(0.25 / 1e-4) = 7.8, a frame
    # without one ln(0.75 / 0.9999) = -0.29; the test decides "held" at held_log_ratio
    # ln(1e7) = 16.1: three sightings within ~25 frames (1.7 s). By Lorden's bound the mean
    # run to a wrong decision on a truly inserted block is >= 1e7 frames (> 180 h at 15 Hz).
    held_gate: float = Field(0.08, gt=0.0)  # [m] a detection this close to a palm: in hand
    p_seen_held: float = Field(0.25, gt=0.0, lt=1.0)  # per frame, a held block sighted in hand
    p_seen_false: float = Field(1e-4, gt=0.0, lt=1.0)  # per frame, a block not held "sighted"
    held_log_ratio: float = Field(16.1, gt=0.0)  # CUSUM threshold of the in-hand test

    @model_validator(mode="after")
    def _held_rates_ordered(self) -> ObjectMapConfig:
        if self.p_seen_false >= self.p_seen_held:
            raise ValueError(
                f"p_seen_false ({self.p_seen_false}) must be below p_seen_held "
                f"({self.p_seen_held}): else a sighting in hand is no evidence of holding"
            )
        return self


class ObjectPerceptionConfig(Config):
    """Blocks and insertions: `perceived` (camera + detector faults, the robot's `ObjectMap`,
    insertions detected with misses and false alarms) or `exact` (the truth at once)."""

    kind: Literal["perceived", "exact"] = "perceived"
    camera: ObjectCameraConfig = ObjectCameraConfig()
    map: ObjectMapConfig = ObjectMapConfig()


@dataclass(frozen=True)
class ObjectFrame:
    """One detector frame: the capture `stamp` [s] and its detections."""

    stamp: float
    detections: tuple[Detection, ...]


@dataclass
class _Insert:
    """A true insertion as the insertion detector reads it (duck-types `WorkerEvent`)."""

    t: float
    block: int
    kind: str = "insert"


class ObjectCamera:
    """The simulated object camera (simulation side): truth in each control tick, detector
    frames and detected insertions out.

    `observe(t, table, keypoints, inserted)`: the blocks on the table (12, 3) [m] (NaN: held,
    inserted or not in the task), the worker's true keypoints (9, 3) [m] and the blocks that
    went in this tick. A frame is captured at the first tick at or after each detector period
    (1 / `rate`) and delivered `latency` later; the block under either palm is hidden with
    `p_occluded`, the held block (the task block off the table and not inserted) is seen at
    the holding palm (`handedness`) with `p_held_visible`. `read(t)` returns the frames and the
    insertion reports due by `t`. `reports` keeps every insertion report delivered, in order
    (with its ground truth, for evaluation only).
    """

    def __init__(
        self,
        config: ObjectCameraConfig,
        rng: np.random.Generator,
        task_blocks: Iterable[int],
        handedness: str = "right",
    ) -> None:
        det_rng, ins_rng, occ_rng = rng.spawn(3)
        self.config = config
        self.detector = ObjectDetector(config.detector, det_rng)
        self.insertions = InsertionDetector(config.insertion, ins_rng)
        self._rng = occ_rng
        self.task_blocks = frozenset(task_blocks)
        self._hand_row = 0 if handedness == "right" else 1
        self._inserted: set[int] = set()
        self._next_capture = 0.0
        self._queue: list[ObjectFrame] = []  # captured, not yet delivered
        self._ready: list[InsertionDetection] = []
        self.reports: list[InsertionDetection] = []
        self.n_frames = 0
        self.n_hidden = 0  # visible block-frames hidden by a hand

    def observe(
        self, t: float, table: ArrayLike, keypoints: ArrayLike, inserted: Sequence[int]
    ) -> None:
        c = self.config
        self._inserted.update(inserted)
        remaining = sorted(self.task_blocks - self._inserted)
        events = [_Insert(t, int(b)) for b in inserted]
        self._ready.extend(self.insertions.observe(t, events, remaining))  # type: ignore[arg-type]
        if t + 1e-9 < self._next_capture:
            return
        while self._next_capture <= t + 1e-9:
            self._next_capture += 1.0 / c.rate
        blocks = np.array(table, dtype=np.float64)
        hands = hand_points(keypoints)
        on_table: NDArray[np.bool_] = np.asarray(np.isfinite(blocks).all(axis=1))
        hidden = on_table & _near_hand(np.nan_to_num(blocks), hands, c.occlusion_radius)
        hidden &= self._rng.random(len(blocks)) < c.p_occluded
        self.n_hidden += int(hidden.sum())
        blocks[hidden] = np.nan
        held = [b for b in remaining if not on_table[b - 1]]
        palm = hands[self._hand_row]
        if len(held) == 1 and np.isfinite(palm).all() and self._rng.random() < c.p_held_visible:
            blocks[held[0] - 1] = palm
        self._queue.append(ObjectFrame(t, tuple(self.detector.detect(t, blocks))))
        self.n_frames += 1

    def pending_true(self) -> tuple[int, ...]:
        """Blocks whose true insertion report is not delivered yet (evaluation only)."""
        pending = self.insertions.pending + self._ready
        return tuple(d.block for d in pending if d.true_event)

    def read(self, t: float) -> tuple[tuple[ObjectFrame, ...], tuple[InsertionDetection, ...]]:
        """(frames, insertion reports) available by `t` [s], each in time order."""
        lat = self.config.latency
        frames = tuple(f for f in self._queue if f.stamp + lat <= t + 1e-9)
        self._queue = self._queue[len(frames) :]
        reports = tuple(self._ready)
        self._ready.clear()
        self.reports.extend(reports)
        return frames, reports


class ObjectMap:
    """The blocks on the table as the robot believes them, from detector frames.

    Per block: a `spot` (mean of the detections gated to it) while it is on the table. A block
    comes onto the table after `n_confirm` consecutive frames with a confident detection
    (>= `min_confidence`) below `table_z_max`, within `gate` of each other and not under a
    perceived palm. It leaves the table when (a) a confident detection of it lies off its
    spot near a perceived palm (seen in the hand) while its spot is empty, or (b) its spot has
    been empty for `vanish_time` of frames in which no perceived palm was over it (a hand over
    the block explains a miss). Detections off a block's spot and away from the hands are
    ignored (false detections, or another instance). Never raises on NaN keypoints or on any
    detections; labels outside 1..n_blocks are ignored.

    The in-hand test of a block reported inserted: `watch(block, t)` starts it on the frames
    stamped after `t` [s]; on each such frame with a perceived palm, the statistic
    S <- max(0, S + llr) grows by ln(p_seen_held / p_seen_false) if a confident detection of
    the block lies within `held_gate` of a palm, else by ln((1 - p_seen_held) / (1 -
    p_seen_false)) < 0 (a CUSUM test of "in a hand" against "in its hole"; figures:
    `ObjectMapConfig`). `in_hand(block)` turns true, and stays so until the next `watch` or
    `unwatch`, once S reaches `held_log_ratio`: the report was false. One stray false
    detection at the palm never decides; only repeated sightings within a short time do.
    """

    def __init__(self, config: ObjectMapConfig, n_blocks: int = 12) -> None:
        self.config = config
        self.n_blocks = n_blocks
        self._spot = np.full((n_blocks, 3), np.nan)
        self._n = np.zeros(n_blocks, dtype=np.int64)
        self._on = np.zeros(n_blocks, dtype=np.bool_)
        self._unseen = np.zeros(n_blocks)  # [s] unexplained absence
        self._last_seen = np.full(n_blocks, -np.inf)  # [s] stamp of the last spot detection
        self._cand = np.full((n_blocks, 3), np.nan)
        self._cand_n = np.zeros(n_blocks, dtype=np.int64)
        self._watch_since = np.full(n_blocks, np.nan)  # [s] in-hand test start (NaN: off)
        self._held_llr = np.zeros(n_blocks)  # the in-hand test's CUSUM statistic [-]
        self._in_hand = np.zeros(n_blocks, dtype=np.bool_)  # the test decided "held"
        c = config
        self._llr_seen = float(np.log(c.p_seen_held / c.p_seen_false))
        self._llr_unseen = float(np.log((1.0 - c.p_seen_held) / (1.0 - c.p_seen_false)))
        self._stamp: float | None = None
        self.removals = 0  # blocks taken off the table
        self.arrivals = 0  # blocks put on the table

    @property
    def positions(self) -> FloatArray:
        """(n_blocks, 3) [m] spots of the blocks on the table; NaN rows: not on the table."""
        out = self._spot.copy()
        out[~self._on] = np.nan
        return out

    def seen_since(self, block: int, t: float) -> bool:
        """Block (1..n) is on the table and was detected at its spot in a frame after `t` [s]."""
        i = block - 1
        return 0 <= i < self.n_blocks and bool(self._on[i]) and bool(self._last_seen[i] > t)

    def watch(self, block: int, t: float) -> None:
        """Start (or start again) the in-hand test of `block` (1..n; others are ignored) on
        the frames stamped after `t` [s]: S = 0, `in_hand` false."""
        i = block - 1
        if 0 <= i < self.n_blocks:
            self._watch_since[i], self._held_llr[i], self._in_hand[i] = t, 0.0, False

    def unwatch(self, block: int) -> None:
        """Stop the in-hand test of `block` (1..n; others are ignored)."""
        i = block - 1
        if 0 <= i < self.n_blocks:
            self._watch_since[i], self._held_llr[i], self._in_hand[i] = np.nan, 0.0, False

    def in_hand(self, block: int) -> bool:
        """The in-hand test of `block` (watched) decided it is in a hand: its report was false."""
        i = block - 1
        return 0 <= i < self.n_blocks and bool(self._in_hand[i])

    def held_evidence(self, block: int) -> float:
        """The in-hand test's statistic S [-] (log-likelihood ratio; 0 when not watched)."""
        i = block - 1
        return float(self._held_llr[i]) if 0 <= i < self.n_blocks else 0.0

    def update(self, frames: Iterable[ObjectFrame], keypoints: ArrayLike) -> FloatArray:
        """Take the frames (in time order) with the perceived keypoints (9, 3) [m] (NaN: not
        seen); returns `positions`."""
        frames = tuple(frames)
        if frames:  # the hands matter only to frames (most ticks bring none)
            kp = np.asarray(keypoints, dtype=np.float64)
            ok = kp.shape == (len(KEYPOINTS), 3)
            hands = hand_points(kp) if ok else np.full((2, 3), np.nan)
            for frame in frames:
                self._frame(frame, hands)
        return self.positions

    def _frame(self, frame: ObjectFrame, hands: FloatArray) -> None:
        c, n = self.config, self.n_blocks
        palms = hands[np.isfinite(hands).all(axis=1)]  # the finite hand points, once a frame
        dt = 0.0 if self._stamp is None else max(frame.stamp - self._stamp, 0.0)
        self._stamp = frame.stamp
        seen = np.zeros(n, dtype=np.bool_)
        in_hand = np.zeros(n, dtype=np.bool_)
        cand_hit = np.zeros(n, dtype=np.bool_)
        at_palm = np.zeros(n, dtype=np.bool_)  # a confident detection within held_gate of a palm
        for d in frame.detections:
            b = d.block
            p = np.asarray(d.position, dtype=np.float64)
            if b is None or not 1 <= b <= n or d.confidence < c.min_confidence:
                continue
            if p.shape != (3,) or not np.isfinite(p).all():
                continue
            i = b - 1
            if not at_palm[i] and not np.isnan(self._watch_since[i]):  # watched
                at_palm[i] = _near_finite_hand(p[None], palms, c.held_gate)[0]
            if self._on[i]:
                if _norm3(p - self._spot[i]) <= c.gate:
                    if not seen[i]:
                        k = min(int(self._n[i]) + 1, 30)
                        self._spot[i] += (p - self._spot[i]) / k
                        self._n[i] = k
                    seen[i] = True
                    self._last_seen[i] = frame.stamp
                elif _near_finite_hand(p[None], palms, c.hand_gate)[0]:
                    in_hand[i] = True
                continue
            if p[2] > c.table_z_max or _near_finite_hand(p[None], palms, c.occlusion_radius)[0]:
                continue
            if self._cand_n[i] > 0 and _norm3(p - self._cand[i]) <= c.gate:
                if not cand_hit[i]:
                    self._cand_n[i] += 1
                    self._cand[i] += (p - self._cand[i]) / self._cand_n[i]
            elif not cand_hit[i]:
                self._cand[i], self._cand_n[i] = p, 1
            cand_hit[i] = True
        self._cand_n[~cand_hit] = 0
        for j in np.flatnonzero(~self._on & (self._cand_n >= c.n_confirm)):
            self._on[j], self._spot[j], self._n[j] = True, self._cand[j], self._cand_n[j]
            self._unseen[j], self._last_seen[j], self._cand_n[j] = 0.0, frame.stamp, 0
            self.arrivals += 1
        self._unseen[seen] = 0.0
        missing = self._on & ~seen
        covered = missing & _near_finite_hand(np.nan_to_num(self._spot), palms, c.occlusion_radius)
        self._unseen[missing & ~covered] += dt
        expired = (self._unseen >= c.vanish_time - 1e-9) & ~covered
        gone = missing & (in_hand | expired)
        self.removals += int(gone.sum())
        self._on[gone] = False
        self._unseen[gone] = 0.0
        self._test_in_hand(frame.stamp, hands, at_palm)

    def _test_in_hand(self, stamp: float, hands: FloatArray, at_palm: NDArray[np.bool_]) -> None:
        """One frame of the in-hand test (class docstring): frames without a perceived palm,
        or stamped at or before a block's `watch` time, carry no evidence."""
        if not np.isfinite(hands).all(axis=1).any():
            return
        with np.errstate(invalid="ignore"):
            active = stamp > self._watch_since  # NaN (not watched): False
        if not active.any():
            return
        llr = np.where(at_palm, self._llr_seen, self._llr_unseen)
        self._held_llr[active] = np.maximum(self._held_llr[active] + llr[active], 0.0)
        self._in_hand |= active & (self._held_llr >= self.config.held_log_ratio)
