"""Keypoint filter: raw, faulty frames of one person -> the `HumanEstimate` the controller acts on.

Input: `RawFrame`s (9, 3) [m] world frame, stamped with their capture time, possibly late, out
of order, dropped, with NaN/inf rows (missed keypoints), glitches and bad first sightings.
Output at any query time t (ask for the time the command applies, t_apply = now + the control
period: the estimate is predicted to it, so sensor latency and the period are compensated):
a `HumanEstimate` honouring the contract of `proact.human.estimate` (every part present
while tracked, covering bounds that grow honestly, `age`, `lost`, planning centres apart from
safety balls). One person: of a frame's several skeletons it follows the one that fits its
track best (`match_cost`) and ignores the others; `proact.perception.multi.PeopleTracker` runs
one filter per person, so that the others are obstacles too.

Estimator (per keypoint, the three axes independent with the same 2 x 2 covariance):
a constant-velocity Kalman filter with white-acceleration process noise of spectral density
`process_psd` q [m^2/s^3] (Q(dt) = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]) and measurement noise
`meas_std` per axis. It handles irregular and missing frames exactly (the step uses the real
stamp difference). The estimated velocity is projected onto |v| <= v_max (a convex set holding
the truth, so the projection never moves the estimate away from it).

Physical envelope (documented limits of the guarantee):
- speed: no keypoint moves faster than `v_max` = 2.0 m/s (ISO 13855's hand/arm approach speed
  K = 2000 mm/s; on six glitch-free recorded trials the frame-to-frame wrist speed has
  p95 0.39, p99.9 1.5 and max 2.3 m/s, the max including measurement noise);
- acceleration: no keypoint accelerates faster than `a_max` = 25 m/s^2 (fast point-to-point
  reaches peak near 10-15 m/s^2; minimum-jerk reach of 0.4 m in 0.4 s: 14 m/s^2);
- body: segment lengths within `proact.human.body.SEGMENT_RATIOS` x stature, 1.50-2.00 m.

Balls. At each accepted update the filter sets the position bound b = n_sigma sqrt(P_pp) +
`pos_margin` and velocity bound bv = n_sigma_vel sqrt(P_vv) + `vel_margin` (capped by v_max +
|v|, true for any speed <= v_max). At a later time t (tau = t - t_update: latency, the control
period, drops, misses) the keypoint's own ball is the smallest of three:
  A (model):            centre x + v tau, radius n_sigma sqrt(P_pp(tau)) + pos_margin, the
                        Kalman prediction's own spread; trusted only for tau <= `model_horizon`;
  B (acceleration bound): centre x + v tau, radius b + bv tau + a_max tau^2 / 2;
  C (speed bound, "hold"): centre x,        radius b + v_max tau.
A or B win for short gaps (latency compensation by prediction), C for long ones (hold the last
estimate and grow the bound with max human speed x time). The velocity bound is the smallest
of n_sigma_vel sqrt(P_vv(tau)) + vel_margin (tau <= model_horizon), bv + a_max tau and v_max + |v|.
n_sigma, n_sigma_vel, q and the margins are calibrated so that the balls hold the truth in
>= 99.9 % of (tick, part) over the simulated faults (tests/perception/test_coverage.py).

Body model (`proact.perception.bodyprior`). Every keypoint also lies within any other
keypoint's ball grown by the body's longest chain of segments between them: the learnt segment
lengths (longest seen, once `segment_min_samples` confirmed pairs) where known, else the
anthropometric maxima. The safety ball of a keypoint is the smallest of these (`reach_balls`),
so a wrist hidden for a second stays within a forearm of its seen elbow, and a keypoint never
seen (the nose occluded from the start) is within reach of what is seen: every keypoint, and so
every part, is present while anything is tracked. Planning centres stay smooth: a hidden
keypoint's is pulled onto the bone's reach from its neighbour (in the held direction), a never
seen one is placed as in the nominal upright pose (`bodyprior.TEMPLATE`) from its neighbour.

Gating. A measurement is used only if it is plausible for the body (`bodyprior.plausible_rows`:
within `max_range` of the origin, within reach of every established keypoint's ball, and the
frame consistent with itself) and, for an established keypoint, its innovation is within
`gate_sigmas` standard deviations of the prediction AND it lies in balls B and C (widened by
`gate_sigmas` x `meas_std`). Otherwise it is impossible (a wrist 0.3 m away one 33 ms frame
later) or implausible, and is rejected and counted; the keypoint is held, its balls keep
growing, so a real motion the gate missed is accepted as soon as it is reachable. Such a
contested re-acquisition (accepted after rejections, or with an innovation above
`contest_distance`: a glitch inside a gate widened by a gap) may itself be a glitch, so the old
track is kept as an anchor for `confirm_frames` accepted frames: meanwhile the planning centre
stays on the anchor and the safety ball is the smallest ball holding both tracks' balls; a
measurement back near the anchor switches back to it.

First sightings. A keypoint's first plausible sighting starts a track that is believed only
after `init_frames` consecutive consistent frames; a sighting out of its gate restarts it
(a bad first sighting, even a whole skeleton 3 m off for a frame or two, is replaced, never
held against the truth). Until then the keypoint gets the body-model ball from the established
ones. With no established keypoint at all the estimate is `HumanEstimate.none` (valid=False).

Staleness. There is no timeout: once a person is tracked the estimate stays valid and its balls
keep growing at the envelope while no data arrive (successive estimates at non-decreasing times
within one data epoch never shrink a part's bound: the filter keeps the largest bound it has
reported since the last accepted measurement, a larger ball around a covering centre still
covering). `age` is the time since the newest accepted measurement and `lost` is set once it
exceeds `lost_after` [s]: the control side's cue for its fail-safe.

`predict(t, taus)` gives the estimates at t + tau with bounds (the same balls, evaluated later),
for the planner; validity, age and lost are those at t.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy._core.multiarray as _multiarray
from numpy.typing import NDArray
from pydantic import Field, SerializerFunctionWrapHandler, model_serializer

from proact.config import Config
from proact.errors import GeometryError
from proact.geometry import Capsules
from proact.human.body import KEYPOINTS, PARTS, BodyModel, keypoint_index
from proact.human.estimate import HumanEstimate
from proact.perception.bodyprior import (
    ANTHRO_MAX,
    SKELETON_EDGES,
    gather_rows,
    path_lengths,
    plausible_rows,
    reach_balls,
    template_centres,
)
from proact.perception.sources import RawFrame

__all__ = [
    "FilterConfig",
    "FilterStats",
    "KeypointFilter",
    "KeypointState",
    "part_geometry",
    "plan_velocity_gain",
]

FloatArray = NDArray[np.float64]
N_KP = len(KEYPOINTS)
_K = {n: keypoint_index(n) for n in KEYPOINTS}
_EDGES = SKELETON_EDGES  # rigid segments of the keypoint skeleton, as row pairs (8, 2)


# `np.einsum` without `optimize` hands its operands to this C function after Python-level
# dispatch (~1 us a call, the same result): the filter calls it ~25 times a tick.
_einsum: Callable[..., FloatArray] = getattr(_multiarray, "c_einsum", np.einsum)


def _norm(x: FloatArray) -> FloatArray:
    """Norms over the last axis: (..., 3) -> (...)."""
    return np.asarray(np.sqrt(_einsum("...i,...i->...", x, x)))


def _sqrt(x: float) -> float:
    """`np.sqrt` of one float: math.sqrt (both correctly rounded) where it is defined, numpy's
    own result (NaN) for a negative or NaN input."""
    return math.sqrt(x) if x >= 0.0 else float(np.sqrt(x))


def _minimum(a: float, b: float) -> float:
    """`np.minimum` of two floats: the smaller, NaN if either is NaN."""
    return a if a <= b or a != a else b


def _any(mask: NDArray[np.bool_]) -> bool:
    """`mask.any()` of a bool array, by `np.count_nonzero` (the same answer, ~3x cheaper on
    9 elements than the reduction; a tick asks ~30 of these)."""
    return bool(np.count_nonzero(mask))


def _true_rows(mask: NDArray[np.bool_]) -> NDArray[np.intp]:
    """`np.flatnonzero(mask)` of a 1-D bool mask, without its ravel wrapper."""
    return mask.nonzero()[0]


def _median(x: FloatArray) -> float:
    """`np.median` of a few values (n,) n >= 1, in plain floats: the middle value, or the
    mean (a + b) / 2 of the two middle ones, as numpy computes it; NaN if any is NaN."""
    v = sorted(x.tolist())
    n = len(v)
    if any(e != e for e in v):  # NaN
        return float("nan")
    m = n // 2
    return v[m] if n % 2 else (v[m - 1] + v[m]) / 2


class FilterConfig(Config):
    """Parameters of `KeypointFilter` (see the module docstring for their meaning)."""

    meas_std: float = Field(0.01, gt=0.0)  # [m] per-axis measurement noise
    process_psd: float = Field(0.5, gt=0.0)  # [m^2/s^3] white-acceleration spectral density
    v_max: float = Field(2.0, gt=0.0)  # [m/s] max keypoint speed
    a_max: float = Field(25.0, gt=0.0)  # [m/s^2] max keypoint acceleration
    n_sigma: float = Field(4.0, gt=0.0)  # position bound = n_sigma x std (+ margin)
    n_sigma_vel: float = Field(4.0, gt=0.0)  # velocity bound = n_sigma_vel x std (+ margin)
    pos_margin: float = Field(0.01, ge=0.0)  # [m] model-error allowance on position bounds
    vel_margin: float = Field(0.1, ge=0.0)  # [m/s] same for velocity bounds
    gate_sigmas: float = Field(4.5, gt=0.0)  # measurement-noise allowance of the gate [x meas_std]
    model_horizon: float = Field(0.15, ge=0.0)  # [s] longest gap over which ball A is trusted
    confirm_frames: int = Field(3, ge=1)  # accepted frames that confirm a contested re-acquisition
    contest_distance: float = Field(0.05, gt=0.0)  # [m] a larger innovation is contested too
    init_frames: int = Field(3, ge=1)  # consecutive consistent frames that confirm a new track
    lost_after: float = Field(0.5, gt=0.0)  # [s] no accepted data this long -> lost (still valid)
    segment_min_samples: int = Field(10, ge=1)  # fresh pairs before a segment length is used
    # Bound a seen keypoint by its neighbours' balls + the body's reach (off: only keypoints
    # with no ball of their own get one from the body model).
    use_segment_caps: bool = True
    plausibility_tol: float = Field(0.05, ge=0.0)  # [m] slack of the body-plausibility gate
    max_range: float = Field(10.0, gt=0.0)  # [m] farther from the origin: not a keypoint
    # Planning centres extrapolate the velocity shrunk by its own noise, v g with
    # g = max(0, 1 - plan_shrink P_vv / |v|^2) (`plan_velocity_gain`; 0: off, the plain
    # Kalman prediction). The safety balls keep the plain prediction.
    plan_shrink: float = Field(0.0, ge=0.0, le=20.0)

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The dump without `plan_shrink` while it is off: an episode's meta holds its
        scenario's dump (fingerprinted in tests/data/identity), so a filter without the option
        dumps as it did before the key existed (as `SafetyConfig.part_d_min`)."""
        out: dict[str, Any] = handler(self)
        if out.get("plan_shrink", 1.0) == 0.0:
            del out["plan_shrink"]
        return out


@dataclass
class FilterStats:
    """Counters per keypoint (9,): accepted, rejected (implausible jumps or bodies), missing,
    late, implausible (for the body model; also counted as rejected), restarted (a track not
    yet believed restarted at a measurement outside its gate)."""

    frames: int = 0
    bad_stamps: int = 0
    accepted: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    rejected: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    missing: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    late: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    implausible: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    restarted: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))


@dataclass(frozen=True)
class KeypointState:
    """Per-keypoint estimate at one time: planning centres `position` (9, 3) [m], safety balls
    `safe_position` (9, 3) [m] + `pos_bound` (9,) [m] (hold the truth), velocities (9, 3) [m/s]
    and their bounds (9,) [m/s]; `known` (9,) marks keypoints with an estimate (all of them
    while a person is tracked; rows of the others are NaN). `safe_position` None: `position`."""

    position: FloatArray
    pos_bound: FloatArray
    velocity: FloatArray
    vel_bound: FloatArray
    known: NDArray[np.bool_]
    safe_position: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.safe_position is None:
            object.__setattr__(self, "safe_position", self.position)

    @property
    def safe(self) -> FloatArray:
        """`safe_position`, typed."""
        assert self.safe_position is not None
        return self.safe_position


@dataclass
class _Track:
    """Kalman state of every keypoint under one hypothesis (arrays over the 9 keypoints)."""

    t: FloatArray  # (9,) [s] stamp of the last accepted update
    x: FloatArray  # (9, 3) [m]
    v: FloatArray  # (9, 3) [m/s]
    P: FloatArray  # (9, 2, 2) per-axis covariance of (position, velocity)
    b: FloatArray  # (9,) [m] position bound at t
    bv: FloatArray  # (9,) [m/s] velocity bound at t

    @classmethod
    def empty(cls) -> _Track:
        return cls(
            np.full(N_KP, -np.inf),
            np.zeros((N_KP, 3)),
            np.zeros((N_KP, 3)),
            np.zeros((N_KP, 2, 2)),
            np.zeros(N_KP),
            np.zeros(N_KP),
        )

    def _fields(self) -> tuple[FloatArray, ...]:
        return (self.t, self.x, self.v, self.P, self.b, self.bv)

    def copy_rows_to(self, other: _Track, idx: NDArray[np.intp]) -> None:
        for mine, theirs in zip(self._fields(), other._fields(), strict=True):
            theirs[idx] = mine[idx]

    def swap_rows(self, other: _Track, idx: NDArray[np.intp]) -> None:
        for mine, theirs in zip(self._fields(), other._fields(), strict=True):
            tmp = mine[idx].copy()
            mine[idx] = theirs[idx]
            theirs[idx] = tmp


@dataclass(frozen=True)
class _Prediction:
    """A track's rows `idx` predicted to one time (see `KeypointFilter._predict`)."""

    tau: FloatArray  # (n,) [s]
    x: FloatArray  # (n, 3) Kalman-predicted position = centre of balls A and B
    p00: FloatArray  # (n,) predicted covariance entries
    p01: FloatArray
    p11: FloatArray
    r_a: FloatArray  # (n,) [m] Kalman n_sigma ball
    r_b: FloatArray  # (n,) [m] acceleration-bound ball
    centre_c: FloatArray  # (n, 3) last estimate (speed-bound ball C), not broadcast over times
    r_c: FloatArray  # (n,) [m]
    r_vel: FloatArray  # (n,) [m/s] velocity bound


_PRED_FIELDS = tuple(_Prediction.__dataclass_fields__)


@dataclass(frozen=True)
class _Balls:
    """Per-keypoint output arrays over query times (H, 9, ...) (see `KeypointState`)."""

    plan: FloatArray  # (H, 9, 3)
    safe: FloatArray  # (H, 9, 3)
    radius: FloatArray  # (H, 9), inf: no ball
    vel: FloatArray  # (H, 9, 3)
    r_vel: FloatArray  # (H, 9)


class KeypointFilter:
    """Per-keypoint constant-velocity Kalman filter with body-model gating and growing bounds.

    `update(frame)` takes one `RawFrame`; `estimate(t)` returns the `HumanEstimate` at `t` [s]
    (now, or the time the command applies); `predict(t, taus)` the estimates at t + tau.
    Deterministic (no randomness).
    """

    def __init__(self, config: FilterConfig | None = None, body: BodyModel | None = None) -> None:
        self.config = config or FilterConfig()
        self.body = body or BodyModel()
        self._radius = np.array([self.body.radius(part) for part in PARTS])  # (8,) [m]
        self._radius.flags.writeable = False
        self.reset()

    def reset(self) -> None:
        """Forget everything (no keypoint known, stats cleared)."""
        self._known = np.zeros(N_KP, dtype=bool)  # a track exists (maybe not believed yet)
        self._conf = np.zeros(N_KP, dtype=bool)  # the track is believed (confirmed)
        self._init_n = np.zeros(N_KP, dtype=np.int64)  # consistent frames of an unconfirmed track
        self._trk = _Track.empty()  # the current hypothesis
        self._anc = _Track.empty()  # the anchor: the track before a contested re-acquisition
        self._tentative = np.zeros(N_KP, dtype=np.int64)  # accepted frames left to confirm
        # While tentative: report the anchor's centre (True: the current track is the contested
        # re-acquisition) or the current track's (False: switched back, the anchor is it).
        self._centre_anchor = np.zeros(N_KP, dtype=bool)
        self._streak = np.zeros(N_KP, dtype=np.int64)  # consecutive rejections
        self._seg_len = np.zeros(len(_EDGES))  # [m] longest segment length seen
        self._seg_n = np.zeros(len(_EDGES), dtype=np.int64)  # fresh samples of it
        self._seg_version = 0  # bumped whenever _seg_len or _seg_n changes
        self._paths_cache: tuple[int, bytes, FloatArray] | None = None
        self.stats = FilterStats()
        self.last_rejected = np.zeros(N_KP, dtype=bool)
        self._version = 0  # bumped whenever a track changes (a new data epoch)
        self._floor: tuple[int, float, FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self._cache: tuple[tuple[float, int], HumanEstimate] | None = None
        self._kp_cache: tuple[tuple[float, int], KeypointState] | None = None
        # The estimate `take(t, ahead=...)` built ahead: (its cache key, the estimate, the floor
        # it leaves, the floor it was built on); `estimate` hands it out, and commits its
        # floor, only while that floor is still the current one (`_from_ahead`).
        self._ahead: tuple[tuple[float, int], HumanEstimate, _Floor, _Floor] | None = None
        # `_own_balls` at one time for the frame being taken (association and plausibility ask
        # for the same one); dropped before the tracks change.
        self._frame_balls: tuple[float, _Balls] | None = None
        # The track prediction behind `_frame_balls` (rows, (1, n) prediction), when reusable
        # by the update at that time (`_own_balls_at`); None with the balls.
        self._frame_pred: tuple[NDArray[np.intp], _Prediction] | None = None
        self._own_pred: tuple[NDArray[np.intp], _Prediction] | None = None

    # ------------------------------------------------------------------ state

    @property
    def tracked(self) -> bool:
        """A person is tracked: some keypoint's track is confirmed."""
        return bool(_any(self._conf))

    @property
    def confirmed(self) -> NDArray[np.bool_]:
        """(9,) keypoints whose track is believed."""
        return self._conf.copy()

    @property
    def newest_stamp(self) -> float:
        """[s] stamp of the newest accepted measurement of a confirmed keypoint (-inf if none)."""
        return float(self._trk.t[self._conf].max()) if _any(self._conf) else -np.inf

    @property
    def tentative(self) -> NDArray[np.bool_]:
        """(9,) keypoints whose last re-acquisition after rejected frames is not yet confirmed."""
        return np.asarray(self._tentative > 0)

    def age(self, t: float) -> float:
        """[s] time since the newest accepted measurement at `t` (inf when nothing tracked)."""
        newest = self.newest_stamp
        return max(t - newest, 0.0) if np.isfinite(newest) else float("inf")

    def _paths(self) -> FloatArray:
        """(9, 9) [m] longest keypoint distances of this body: learnt segment lengths (+ margin,
        at most the anthropometric maxima) where known, else the maxima (cached until the
        segments next change, and recomputed only when the edge lengths changed)."""
        cache = self._paths_cache
        if cache is not None and cache[0] == self._seg_version:
            return cache[2]
        usable = self._seg_n >= self.config.segment_min_samples
        if not self.config.use_segment_caps:
            usable = np.zeros_like(usable)
        edge = np.where(
            usable, np.minimum(self._seg_len + self.config.pos_margin, ANTHRO_MAX), ANTHRO_MAX
        )
        key = edge.tobytes()
        if cache is not None and cache[1] == key:
            P = cache[2]
        else:
            P = path_lengths(edge)
            P.flags.writeable = False
        self._paths_cache = (self._seg_version, key, P)
        return P

    # ------------------------------------------------------------------ prediction

    def _predict(self, trk: _Track, idx: NDArray[np.intp], t: float | FloatArray) -> _Prediction:
        """Rows `idx` of `trk` predicted to time `t` [s] (tau clipped at 0).

        A scalar `t` gives arrays over the n rows; `t` of shape (H,) gives (H, n, ...) arrays.
        `idx` holds distinct rows in increasing order (as `np.flatnonzero` gives them).
        One time (a scalar, or shape (1,): the tick's case) is predicted in plain floats
        (`_predict_one`), more times with arrays (`_predict_arrays`); the two give the same
        bits (tested).
        """
        if idx.size == N_KP:  # every row, in order: the track's own arrays (read, never written)
            rows = (trk.t, trk.P, trk.v, trk.x, trk.b, trk.bv)
        else:
            rows = (trk.t[idx], trk.P[idx], trk.v[idx], trk.x[idx], trk.b[idx], trk.bv[idx])
        if np.ndim(t) == 0:
            return self._predict_one(*rows, float(t), ())
        tt = np.asarray(t, dtype=np.float64)
        if tt.shape == (1,):
            return self._predict_one(*rows, float(tt[0]), (1,))
        return self._predict_arrays(*rows, tt)

    def _predict_arrays(
        self,
        t0: FloatArray,
        P: FloatArray,
        v: FloatArray,
        x0: FloatArray,
        b: FloatArray,
        bv: FloatArray,
        t: float | FloatArray,
    ) -> _Prediction:
        """`_predict` of rows t0 (n,), P (n, 2, 2), v, x0 (n, 3), b, bv (n,) at `t` (scalar or
        (H,)) [s], with array operations: the reference for `_predict_one`."""
        c = self.config
        tau = np.maximum(np.asarray(t, dtype=np.float64)[..., None] - t0, 0.0)
        tau2 = tau * tau
        q = c.process_psd
        P00, P01, P11 = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
        p11 = P11 + q * tau
        p01 = P01 + tau * P11 + (0.5 * q) * tau2
        p00 = P00 + 2 * tau * P01 + tau2 * P11 + (q / 3) * tau2 * tau
        x = x0 + v * tau[..., None]
        r_a = c.n_sigma * np.sqrt(p00) + c.pos_margin
        r_b = b + bv * tau + (0.5 * c.a_max) * tau2
        r_c = b + c.v_max * tau
        r_va = np.where(tau <= c.model_horizon, c.n_sigma_vel * np.sqrt(p11) + c.vel_margin, np.inf)
        r_vel = np.minimum(np.minimum(r_va, bv + c.a_max * tau), c.v_max + _norm(v))
        return _Prediction(tau, x, p00, p01, p11, r_a, r_b, x0, r_c, r_vel)

    def _predict_one(
        self,
        t0: FloatArray,
        P: FloatArray,
        v: FloatArray,
        x0: FloatArray,
        b: FloatArray,
        bv: FloatArray,
        t: float,
        lead: tuple[int, ...],
    ) -> _Prediction:
        """`_predict_arrays` at the one time `t` [s], its arrays of shape (*lead, n, ...)
        (`lead` () or (1,)): the same operations in the same order on each row's floats
        (+, -, *, correctly rounded sqrt, and numpy's max / min / where rules: a NaN is
        kept), the speed norm |v| still by `_norm` (a sum whose order is numpy's). ~30 numpy
        calls on 9 rows cost more than the floats (a tick predicts ~4 times)."""
        c = self.config
        q, q_half, q_third = c.process_psd, 0.5 * c.process_psd, c.process_psd / 3
        n_sig, margin, n_sig_v, v_margin = c.n_sigma, c.pos_margin, c.n_sigma_vel, c.vel_margin
        a_half, a_max, v_max, horizon = 0.5 * c.a_max, c.a_max, c.v_max, c.model_horizon
        inf = float("inf")
        cap_v = (v_max + _norm(v)).tolist()
        n = len(t0)
        taus, p00s, p01s, p11s = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
        ras, rbs, rcs, rvs = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
        xs: list[list[float]] = [[]] * n
        rows = zip(t0.tolist(), P.reshape(n, 4).tolist(), v.tolist(), x0.tolist(),
                   b.tolist(), bv.tolist(), strict=True)  # fmt: skip
        for i, (t0_i, (P00, P01, _, P11), v_i, x_i, b_i, bv_i) in enumerate(rows):
            tau = t - t0_i
            if tau < 0.0:  # np.maximum(tau, 0.0): NaN stays NaN
                tau = 0.0
            tau2 = tau * tau
            p11 = P11 + q * tau
            p00 = P00 + 2.0 * tau * P01 + tau2 * P11 + q_third * tau2 * tau
            taus[i], p11s[i] = tau, p11
            p01s[i] = P01 + tau * P11 + q_half * tau2
            p00s[i] = p00
            xs[i] = [x_i[0] + v_i[0] * tau, x_i[1] + v_i[1] * tau, x_i[2] + v_i[2] * tau]
            ras[i] = n_sig * _sqrt(p00) + margin
            rbs[i] = b_i + bv_i * tau + a_half * tau2
            rcs[i] = b_i + v_max * tau
            r_va = n_sig_v * _sqrt(p11) + v_margin if tau <= horizon else inf
            r_vel = _minimum(_minimum(r_va, bv_i + a_max * tau), cap_v[i])
            rvs[i] = r_vel
        shape = (*lead, n)
        # one array for the eight (n,) results, each field a (contiguous, writable) row of it
        tau_a, p00_a, p01_a, p11_a, r_a, r_b, r_c, r_vel_a = (
            np.array([taus, p00s, p01s, p11s, ras, rbs, rcs, rvs], dtype=np.float64)
            .reshape(8, *shape)
        )  # fmt: skip
        x = np.array(xs, dtype=np.float64).reshape(*shape, 3)
        return _Prediction(tau_a, x, p00_a, p01_a, p11_a, r_a, r_b, x0, r_c, r_vel_a)

    def _take(self, pr: _Prediction, sel: NDArray[np.bool_]) -> _Prediction:
        return _Prediction(*(getattr(pr, f)[sel] for f in _PRED_FIELDS))

    def _gate(self, pr: _Prediction, z: FloatArray) -> NDArray[np.bool_]:
        """Statistical gate (innovation within gate_sigmas std) and physical gate (inside the
        acceleration and speed balls, widened by gate_sigmas x meas_std)."""
        c = self.config
        g = c.gate_sigmas * c.meas_std
        s = pr.p00 + c.meas_std**2
        d = _norm(z - pr.x)
        return np.asarray(
            (d <= c.gate_sigmas * np.sqrt(s))
            & (d <= pr.r_b + g)
            & (_norm(z - pr.centre_c) <= pr.r_c + g)
        )

    def _ball(self, pr: _Prediction) -> tuple[FloatArray, FloatArray]:
        """Centre (n, 3) and radius (n,) of the smallest of balls A, B and C."""
        r_ab = np.where(pr.tau <= self.config.model_horizon, np.minimum(pr.r_a, pr.r_b), pr.r_b)
        use_ab = r_ab <= pr.r_c
        return np.where(use_ab[..., None], pr.x, pr.centre_c), np.where(use_ab, r_ab, pr.r_c)

    # ------------------------------------------------------------------ update

    def update(self, frame: RawFrame) -> None:
        """Take one frame (its first skeleton); NaN/inf rows, late frames, implausible sightings
        and jumps are handled, never raised."""
        c = self.config
        st = self.stats
        trk = self._trk
        st.frames += 1
        self.last_rejected = np.zeros(N_KP, dtype=bool)
        t_m = float(frame.stamp)
        if not np.isfinite(t_m):
            st.bad_stamps += 1
            return
        z = frame.keypoints
        if frame.others and _any(self._known):
            # Several skeletons (the order of people means nothing): follow the one that fits.
            costs = [self.match_cost(s, t_m) for s in frame.skeletons]
            z = frame.skeletons[int(np.argmin(costs))]
        finite = np.isfinite(z).all(axis=1)
        st.missing += ~finite
        late = finite & self._known & (t_m <= trk.t)
        st.late += late
        rows = finite & ~late
        if not _any(rows):
            return
        # Body plausibility: against the believed keypoints' own balls at t_m, and in-frame.
        ref = self._own_balls_at(t_m)
        pred = self._frame_pred  # the believed rows' prediction to t_m behind `ref`
        plaus = plausible_rows(
            z, rows, ref.safe[0], ref.radius[0], self._paths(), c.plausibility_tol,
            max_range=c.max_range,
        )  # fmt: skip
        bad = rows & ~plaus
        if _any(bad):
            st.implausible += bad
            st.rejected += bad & self._conf
            self._streak[bad & self._conf] += 1
            self.last_rejected |= bad & self._conf
            self._init_n[bad & ~self._conf] = 0  # an unbelieved track must start over
        rows &= plaus
        self._frame_balls = self._frame_pred = None  # the tracks change from here
        changed = self._update_unconfirmed(t_m, z, rows & ~self._conf)
        idx = _true_rows(rows & self._conf)
        if idx.size:
            changed |= self._update_confirmed(t_m, z, idx, pred)
        if changed:
            self._version += 1

    def _init_rows(self, t_m: float, z: FloatArray, rows: NDArray[np.intp]) -> None:
        """Start tracks at the measurements: position = z, velocity unknown (|v| <= v_max)."""
        c, trk = self.config, self._trk
        trk.t[rows] = t_m
        trk.x[rows] = z[rows]
        trk.v[rows] = 0.0
        trk.P[rows] = np.array([[c.meas_std**2, 0.0], [0.0, (c.v_max / c.n_sigma) ** 2]])
        self._set_bounds(trk, rows)

    def _update_unconfirmed(self, t_m: float, z: FloatArray, rows: NDArray[np.bool_]) -> bool:
        """First sightings and tracks not yet believed: start, follow within the gate, restart
        outside it; believed after `init_frames` consecutive consistent frames."""
        if not _any(rows):
            return False
        st = self.stats
        new = rows & ~self._known
        old = _true_rows(rows & self._known)
        follow = np.zeros(N_KP, dtype=bool)
        if old.size:
            ok = self._gate(self._predict(self._trk, old, t_m), z[old])
            follow[old[ok]] = True
            restart = old[~ok]
            st.restarted[restart] += 1
            self._init_n[restart] = 0
            new[restart] = True
        start = _true_rows(new | (follow & (self._init_n == 0)))
        if start.size:
            self._known[start] = True
            self._init_rows(t_m, z, start)
            self._init_n[start] = 1
        cont = _true_rows(follow & (self._init_n > 0))
        cont = cont[~np.isin(cont, start)]
        if cont.size:
            self._kalman(t_m, z, cont, self._predict(self._trk, cont, t_m))
            self._init_n[cont] += 1
        st.accepted[rows] += 1
        done = rows & (self._init_n >= self.config.init_frames)
        if _any(done):
            self._conf[done] = True
            self._streak[done] = 0
            self._tentative[done] = 0
        return True

    def _update_confirmed(
        self,
        t_m: float,
        z: FloatArray,
        idx: NDArray[np.intp],
        pred: tuple[NDArray[np.intp], _Prediction] | None = None,
    ) -> bool:
        """Gate, anchors and the Kalman update of believed keypoints `idx`. `pred`: the rows
        and the (1, n) prediction to `t_m` that the frame's own balls were built from (before
        any track changed); used when its rows are `idx` (the rows `_update_unconfirmed`
        changed are not believed ones, so a prediction of the believed rows still holds)."""
        c = self.config
        st = self.stats
        trk = self._trk
        if pred is not None and np.array_equal(pred[0], idx):
            # the rows at the one time; ball C's centre is not broadcast over times
            p1 = pred[1]
            pr = _Prediction(p1.tau[0], p1.x[0], p1.p00[0], p1.p01[0], p1.p11[0], p1.r_a[0],
                             p1.r_b[0], p1.centre_c, p1.r_c[0], p1.r_vel[0])  # fmt: skip
        else:
            pr = self._predict(trk, idx, t_m)
        ok = self._gate(pr, z[idx])
        # A keypoint still confirming a contested re-acquisition may jump back to its anchor.
        tent = self._tentative[idx] > 0
        back = np.zeros(idx.size, dtype=bool)
        if _any(tent):
            ti = idx[tent]
            in_anchor = self._gate(self._predict(self._anc, ti, t_m), z[ti])
            in_anchor &= t_m > self._anc.t[ti]
            back[tent] = in_anchor
        back &= ~ok
        # Accepted on the current track after rejections, or with an innovation larger than
        # noise (a glitch inside a gate widened by a gap would otherwise poison the track):
        # keep the old track as the anchor until the new one is confirmed (the safety ball
        # holds both meanwhile).
        jump = _norm(z[idx] - pr.x) > c.contest_distance
        contested = ok & ((self._streak[idx] > 0) | jump) & ~tent
        if _any(contested):
            trk.copy_rows_to(self._anc, idx[contested])
            self._tentative[idx[contested]] = c.confirm_frames
            # Planned on the anchor after rejections (a jump the gate first refused is more
            # often a glitch); on the new track after a large but gated innovation.
            self._centre_anchor[idx[contested]] = self._streak[idx[contested]] > 0
        if _any(back):
            trk.swap_rows(self._anc, idx[back])
            self._tentative[idx[back]] = c.confirm_frames
            self._centre_anchor[idx[back]] = False
        accepted = ok | back
        rej = idx[~accepted]
        st.rejected[rej] += 1
        self._streak[rej] += 1
        self.last_rejected[rej] = True
        acc = idx[accepted]
        if acc.size == 0:
            return False
        fresh = contested | back
        confirming = acc[(self._tentative[acc] > 0) & ~fresh[accepted]]
        self._tentative[confirming] -= 1
        self._streak[acc] = 0
        if _any(back):  # swapped rows: predict again from the restored track
            pr = self._predict(trk, idx, t_m)
        self._kalman(t_m, z, acc, self._take(pr, accepted))
        st.accepted[acc] += 1
        self._learn_segments(acc)
        return True

    def _kalman(self, t_m: float, z: FloatArray, acc: NDArray[np.intp], pr: _Prediction) -> None:
        """Kalman update of rows `acc` with their prediction `pr` (the same gain on each axis)."""
        c, trk = self.config, self._trk
        R = c.meas_std**2
        s = pr.p00 + R
        k0, k1 = pr.p00 / s, pr.p01 / s
        innov = z[acc] - pr.x
        x = pr.x + k0[:, None] * innov
        v = trk.v[acc] + k1[:, None] * innov
        speed = _norm(v)
        over = speed > c.v_max
        v[over] *= (c.v_max / speed[over])[:, None]
        trk.x[acc], trk.v[acc] = x, v
        trk.P[acc, 0, 0] = (1 - k0) * pr.p00
        trk.P[acc, 0, 1] = trk.P[acc, 1, 0] = (1 - k0) * pr.p01
        trk.P[acc, 1, 1] = pr.p11 - k1 * pr.p01
        trk.t[acc] = t_m
        self._set_bounds(trk, acc)

    def _learn_segments(self, acc: NDArray[np.intp]) -> None:
        """Longest length of each segment whose two keypoints were both just updated (and
        are confirmed): a rigid bone is at most this long (+ pos_margin)."""
        fresh = np.zeros(N_KP, dtype=bool)
        fresh[acc] = True
        fresh &= (self._tentative == 0) & self._conf
        both = fresh[_EDGES[:, 0]] & fresh[_EDGES[:, 1]]
        if _any(both):
            e = _EDGES[both]
            d = _norm(self._trk.x[e[:, 0]] - self._trk.x[e[:, 1]])
            self._seg_len[both] = np.maximum(self._seg_len[both], d)
            self._seg_n[both] += 1
            self._seg_version += 1

    def _set_bounds(self, trk: _Track, idx: NDArray[np.intp]) -> None:
        c = self.config
        trk.b[idx] = c.n_sigma * np.sqrt(trk.P[idx, 0, 0]) + c.pos_margin
        cap = c.v_max + _norm(trk.v[idx])
        trk.bv[idx] = np.minimum(c.n_sigma_vel * np.sqrt(trk.P[idx, 1, 1]) + c.vel_margin, cap)

    def update_all(self, frames: Iterable[RawFrame]) -> None:
        """`update` each frame in turn."""
        for f in frames:
            self.update(f)

    def step(self, t: float, frames: Iterable[RawFrame] = ()) -> HumanEstimate:
        """Take the frames that arrived by `t` [s], return the estimate at `t`."""
        self.update_all(frames)
        return self.estimate(t)

    def take(
        self, t: float, frames: Iterable[RawFrame] = (), *, ahead: float | None = None
    ) -> None:
        """`step` without building its estimate: the frames, then what `estimate(t)` leaves
        behind for later calls: the keypoints at `t` (cached) and the bounds at `t` as the
        floor of the later estimates of this data epoch (`_build_many`). Every later call
        gives what it gives after `step`, bit for bit (tested).

        `ahead` [s] (> t): the time of the estimate the caller will likely ask for next (the
        control tick's, t + dt). Its keypoints are computed in one batch with those at `t`
        (every operation is per time: the same bits as alone) and the estimate is kept aside;
        `estimate(ahead)` hands it out while nothing changed the state in between. Any other
        call sees exactly what `take(t)` alone leaves (tested)."""
        self.update_all(frames)
        t = float(t)
        self._ahead = None
        if self._cache is not None and self._cache[0] == (t, self.stats.frames):
            return  # `estimate(t)` would hand out its cached estimate and change nothing
        if ahead is None or not float(ahead) > t or not _any(self._conf):
            self._build_many(np.array([t]), t, store=True, floor_only=True)
            return
        self._take_ahead(t, float(ahead))

    def _take_ahead(self, t: float, ahead: float) -> None:
        """`take`'s work at `t` (the floor, the cached keypoints) and the estimate at `ahead`
        that `estimate(ahead)` would then build, from one batch of the two times."""
        kp = self._keypoints_many(np.array([t, ahead]))
        now = KeypointState(kp.position[:1], kp.pos_bound[:1], kp.velocity[:1],
                            kp.vel_bound[:1], kp.known, kp.safe[:1])  # fmt: skip
        for arr in (now.position, now.pos_bound, now.velocity, now.vel_bound, now.known, now.safe):
            arr.flags.writeable = False  # shared: read-only (as `_keypoints_at` leaves them)
        self._kp_cache = ((t, self.stats.frames), now)
        geo = _part_geometry_and_end_bounds(kp, self.body, self.config.v_max, self._radius)
        pb, vbound, ea, eb = geo[3], geo[6], geo[7], geo[8]
        floor = self._floor if self._floor is not None and self._floor[0] == self._version else None
        floor_t = _next_floor(floor, self._version, t, pb[0], vbound[0], ea[0], eb[0])
        self._floor = floor_t  # what `take(t)` alone leaves
        pa, pbb = part_axes(kp.position, self.body)
        if not (np.isfinite(pa[1]).all() and np.isfinite(pbb[1]).all()):
            return  # `estimate(ahead)` will build it, and raise, itself
        age = self.age(ahead)
        lost = bool(age > self.config.lost_after)
        out, floor_ahead = self._assemble(geo, pa, pbb, np.array([t, ahead]), (1,), age, lost,
                                          floor_t)  # fmt: skip
        assert floor_ahead is not None  # one row assembled: its floor
        self._ahead = ((ahead, self.stats.frames), out[0], floor_ahead, floor_t)

    # ------------------------------------------------------------------ keypoint balls

    def _own_balls(self, t: FloatArray) -> _Balls:
        """The believed keypoints' own balls at the times `t` (H,) (no body model; inf radius
        for the other rows), with the tentative re-acquisitions merged with their anchors."""
        idx = _true_rows(self._conf)
        if not idx.size:
            return self._scatter_balls(np.shape(t), idx)
        h = self.config.model_horizon
        pr = self._predict(self._trk, idx, t)
        self._own_pred = (idx, pr)  # `_own_balls_at` keeps it for the update at its time
        centre, radius = self._ball(pr)
        full = idx.size == N_KP  # every keypoint believed (the usual case): no gather, no scatter
        x_t = self._trk.x if full else self._trk.x[idx]
        v_t = self._trk.v if full else self._trk.v[idx]
        # Planning centre: the Kalman prediction, extrapolated no further than the model horizon
        # (with `plan_shrink`, along the velocity shrunk toward 0 by its own noise).
        k = self.config.plan_shrink
        if k > 0.0:
            P11 = self._trk.P[:, 1, 1] if full else self._trk.P[idx, 1, 1]
            v_plan = v_t * plan_velocity_gain(v_t, P11, k)[:, None]
        else:
            v_plan = v_t
        p = x_t + v_plan * np.minimum(pr.tau, h)[..., None]
        v = np.empty_like(centre)
        v[...] = v_t  # the velocities at every time (a broadcast copy)
        r_vel = pr.r_vel
        tent = self._tentative[idx] > 0
        if _any(tent):
            self._own_pred = None  # pr.r_vel is written into below
            # Unconfirmed re-acquisition: planned on the anchor (the established track; a jump
            # the gate first rejected is more often a glitch than a real motion faster than
            # the gate); the safety ball is the smallest ball holding both tracks' balls.
            ti = idx[tent]
            pa = self._predict(self._anc, ti, t)
            ca, ra = self._ball(pa)
            on_anchor = self._centre_anchor[ti]
            c_own, r_own = centre[..., tent, :], radius[..., tent]
            gap = c_own - ca
            sep = _norm(gap)
            big = 0.5 * (sep + ra + r_own)
            t_meb = np.where(sep > 1e-12, (big - ra) / np.maximum(sep, 1e-12), 0.0)
            c_meb = ca + gap * t_meb[..., None]
            hold_a = ra >= sep + r_own  # one ball holds the other
            hold_o = r_own >= sep + ra
            centre[..., tent, :] = np.where(
                hold_a[..., None], ca, np.where(hold_o[..., None], c_own, c_meb)
            )
            radius[..., tent] = np.where(hold_a, ra, np.where(hold_o, r_own, big))
            va = np.broadcast_to(self._anc.v[ti], ca.shape)
            vsep = _norm(v[..., tent, :] - va)
            rv_own = r_vel[..., tent]
            r_vel[..., tent] = np.where(
                on_anchor,
                np.maximum(pa.r_vel, vsep + rv_own),
                np.maximum(rv_own, vsep + pa.r_vel),
            )
            va_plan = self._anc.v[ti]
            if k > 0.0:
                va_plan = va_plan * plan_velocity_gain(va_plan, self._anc.P[ti, 1, 1], k)[:, None]
            pa_plan = self._anc.x[ti] + va_plan * np.minimum(pa.tau, h)[..., None]
            p[..., tent, :] = np.where(on_anchor[:, None], pa_plan, p[..., tent, :])
            v[..., tent, :] = np.where(on_anchor[:, None], va, v[..., tent, :])
        if full:
            return _Balls(p, centre, radius, v, r_vel)  # all fresh arrays of the full shapes
        return self._scatter_balls(np.shape(t), idx, _Balls(p, centre, radius, v, r_vel))

    def _scatter_balls(
        self, lead: tuple[int, ...], idx: NDArray[np.intp], rows: _Balls | None = None
    ) -> _Balls:
        """Balls of all 9 keypoints over times of shape `lead` from those of the rows `idx`
        (`rows`, (..., n, ...) arrays); the other rows have no ball (inf radius, speed v_max)."""
        plan = np.zeros((*lead, N_KP, 3))
        safe = np.zeros((*lead, N_KP, 3))
        rad = np.full((*lead, N_KP), np.inf)
        vel = np.zeros((*lead, N_KP, 3))
        rv = np.full((*lead, N_KP), self.config.v_max)
        if rows is not None:
            plan[..., idx, :], safe[..., idx, :], rad[..., idx] = rows.plan, rows.safe, rows.radius
            vel[..., idx, :], rv[..., idx] = rows.vel, rows.r_vel
        return _Balls(plan, safe, rad, vel, rv)

    def _own_balls_at(self, t: float) -> _Balls:
        """`_own_balls` at the one time `t` [s], (1, 9, ...) arrays (read them, never write:
        they are cached until the tracks next change)."""
        if self._frame_balls is None or self._frame_balls[0] != t:
            self._own_pred = None
            self._frame_balls = (t, self._own_balls(np.array([t])))
            self._frame_pred, self._own_pred = self._own_pred, None
        return self._frame_balls[1]

    def match_balls(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Where each keypoint's track expects it at `t` [s], for associating skeletons with
        people: centres (9, 3) [m] and radii (9,) [m] (inf: no track) of the believed
        keypoints' own balls, and of the not yet believed tracks' gates."""
        own = self._own_balls_at(float(t))
        centre, radius = own.safe[0].copy(), own.radius[0].copy()
        new = _true_rows(self._known & ~self._conf)
        if new.size:
            pr = self._predict(self._trk, new, float(t))
            centre[new] = pr.x
            radius[new] = self.config.gate_sigmas * np.sqrt(pr.p00 + self.config.meas_std**2)
        return centre, radius

    def match_cost(self, z: FloatArray, t: float) -> float:
        """How well skeleton `z` (9, 3) [m] at time `t` [s] fits this person, from the
        track's own balls (`match_balls`) at the keypoints both have: inf when the median of
        distance / (radius + noise allowance) exceeds 1 (most keypoints lie where the person
        cannot be) or they share no keypoint; else the median of distance + radius [m] (a track
        that knows little, its balls grown large, explains a skeleton poorly)."""
        centre, radius = self.match_balls(t)
        rows = np.isfinite(z).all(axis=1) & np.isfinite(radius)
        if not _any(rows):
            return float("inf")
        c = self.config
        g = c.gate_sigmas * c.meas_std + c.plausibility_tol
        d = _norm(z[rows] - centre[rows])
        r = radius[rows]
        if not _median(d / (r + g)) <= 1.0:
            return float("inf")
        return _median(d + r)

    def keypoints(self, t: float | FloatArray) -> KeypointState:
        """Per-keypoint centres and bounds at time `t` [s] (see the module docstring).

        A scalar `t` gives (9, 3) / (9,) arrays; `t` of shape (H,) gives (H, 9, 3) / (H, 9).
        """
        if np.ndim(t) == 0:
            kp = self._keypoints_at(float(t))  # (1, ...) arrays, shared with the estimate
            return KeypointState(
                kp.position[0].copy(),
                kp.pos_bound[0].copy(),
                kp.velocity[0].copy(),
                kp.vel_bound[0].copy(),
                kp.known.copy(),
                kp.safe[0].copy(),
            )
        return self._keypoints_many(np.asarray(t, dtype=np.float64))

    def _keypoints_at(self, t: float) -> KeypointState:
        """`keypoints` at the one time `t` [s] as a batch of one, (1, 9, 3) / (1, 9) arrays.

        Cached until the next frame: the estimate and the intention model both ask for the
        keypoints of the same tick.
        """
        key = (t, self.stats.frames)
        if self._kp_cache is None or self._kp_cache[0] != key:
            kp = self._keypoints_many(np.array([t]))
            for arr in (kp.position, kp.pos_bound, kp.velocity, kp.vel_bound, kp.known, kp.safe):
                arr.flags.writeable = False  # shared: read-only
            self._kp_cache = (key, kp)
        return self._kp_cache[1]

    def _keypoints_many(self, t: FloatArray) -> KeypointState:
        """`keypoints` at the times `t` (H,) [s]: own balls, then the body model."""
        own = self._own_balls(t)
        if not _any(self._conf):
            nan3 = np.full(own.plan.shape, np.nan)
            nan = np.full(own.radius.shape, np.nan)
            return KeypointState(nan3, nan, nan3.copy(), nan.copy(), self._conf.copy(), nan3)
        P = self._paths()
        safe, radius, ref = reach_balls(own.safe, own.radius, P)
        if not self.config.use_segment_caps:  # the body model only where there is no own ball
            mine = np.isfinite(own.radius)
            ref = np.where(mine, np.arange(N_KP), ref)
            safe = np.where(mine[..., None], own.safe, safe)
            radius = np.where(mine, own.radius, radius)
        plan = own.plan
        moved = ref != np.arange(N_KP)  # the ball is a neighbour's, grown by the reach
        if _any(moved):
            seen = np.broadcast_to(self._conf, moved.shape)
            ref_plan = gather_rows(own.plan, ref)
            # A hidden keypoint's planning centre: pulled onto the reach of the neighbour, in
            # the held direction (a rigid bone keeps its direction); a never believed one's:
            # the nominal pose from the neighbour.
            rel = own.plan - ref_plan
            dist = _norm(rel)
            reach = P[ref, np.arange(N_KP)]  # (..., 9) [m] P[ref[k], k]
            scale = np.where(dist > reach, reach / np.maximum(dist, 1e-12), 1.0)
            pulled = ref_plan + rel * scale[..., None]
            placed = template_centres(own.plan, ref)
            new = np.where(seen[..., None], pulled, placed)
            plan = np.where(moved[..., None], new, own.plan)
        known = np.ones(N_KP, dtype=bool)
        return KeypointState(plan, radius, own.vel, own.r_vel, known, safe)

    # ------------------------------------------------------------------ output

    def estimate(self, t: float) -> HumanEstimate:
        """The human estimate at `t` [s]: now, or later (the time the command applies).

        Repeated calls with the same `t` and no update in between return the same object.
        """
        key = (float(t), self.stats.frames)
        if self._cache is None or self._cache[0] != key:
            est = self._from_ahead(key)
            if est is None:
                est = self._build_many(np.array([float(t)]), float(t), store=True)[0]
            self._cache = (key, est)
        return self._cache[1]

    def _from_ahead(self, key: tuple[float, int]) -> HumanEstimate | None:
        """The estimate `take` built ahead, if it is the one asked for (`key`) and was built on
        the current floor (no frame, no other stored estimate since), its floor committed as
        `_build_many` would leave it; else None. Either way it is used up."""
        ahead, self._ahead = self._ahead, None
        if ahead is None or ahead[0] != key or self._floor is not ahead[3]:
            return None
        self._floor = ahead[2]
        return ahead[1]

    def predict(self, t: float, taus: Sequence[float]) -> list[HumanEstimate]:
        """Estimates at t + tau for each tau [s] >= 0, with validity, age and lost of time `t`.

        All horizons are computed in one batch (cheaper than calling `estimate` per tau).
        """
        ts = t + np.asarray(taus, dtype=np.float64).reshape(-1)
        return self._build_many(ts, t)

    def _build_many(
        self, ts: FloatArray, t_now: float, *, store: bool = False, floor_only: bool = False
    ) -> list[HumanEstimate]:
        """Estimates at the times `ts` (H,) [s]. Bounds never shrink along non-decreasing
        times of one data epoch (`_floor`); `store`: ts is one time whose keypoints may come
        from (and go to) the keypoint cache, and whose bounds become the new floor;
        `floor_only` (with `store`): only that, no estimate is built (returns [])."""
        if not _any(self._conf):
            return [HumanEstimate.none(stamp=float(te)) for te in ts]
        age = self.age(t_now)
        lost = bool(age > self.config.lost_after)
        kp = self._keypoints_at(float(ts[0])) if store else self._keypoints_many(ts)
        geo = _part_geometry_and_end_bounds(kp, self.body, self.config.v_max, self._radius)
        pb, vbound, ea, eb = geo[3], geo[6], geo[7], geo[8]
        floor = self._floor if self._floor is not None and self._floor[0] == self._version else None
        if floor_only:
            assert store and ts.shape == (1,)
            self._floor = _next_floor(floor, self._version, float(ts[0]), pb[0], vbound[0],
                                      ea[0], eb[0])  # fmt: skip
            return []
        pa, pbb = part_axes(kp.position, self.body)
        if not (np.isfinite(pa).all() and np.isfinite(pbb).all()):  # the one check, for all H
            raise GeometryError("KeypointFilter: non-finite part axes while tracked")
        out, last = self._assemble(geo, pa, pbb, ts, range(len(ts)), age, lost, floor)
        if store:
            self._floor = last
        return out

    def _assemble(
        self,
        geo: _Geometry,
        pa: FloatArray,
        pbb: FloatArray,
        ts: FloatArray,
        rows: Iterable[int],
        age: float,
        lost: bool,
        floor: _Floor | None,
    ) -> tuple[list[HumanEstimate], _Floor | None]:
        """The estimates at the times ts[h] for h in `rows` (increasing) from the batch's part
        geometry `geo` and axes pa, pbb (H, 8, 3), the floor raised along them from `floor`:
        (the estimates, the last floor)."""
        a, b, radius, pb, va, vb, vbound, ea, eb = geo
        out = []
        for h in rows:
            te = ts[h]
            floor = _next_floor(floor, self._version, float(te), pb[h], vbound[h], ea[h], eb[h])
            _, _, pos_b, vel_b, end_a, end_b = floor
            # Trusted construction: every array is this filter's own, of the right shape.
            caps = Capsules._trusted(pa[h], pbb[h], radius, PARTS)
            arrays = (va[h], vb[h], pos_b, vel_b, a[h], b[h], end_a, end_b)
            for arr in arrays:
                arr.flags.writeable = False  # shared by the estimate cache: read-only
            out.append(HumanEstimate._trusted(caps, *arrays[:4], True, float(te), age,
                                              *arrays[4:6], lost, *arrays[6:]))  # fmt: skip
        return out, floor


_Floor = tuple[int, float, FloatArray, FloatArray, FloatArray, FloatArray]


def _next_floor(
    floor: _Floor | None,
    version: int,
    te: float,
    pos_b: FloatArray,
    vel_b: FloatArray,
    ea: FloatArray,
    eb: FloatArray,
) -> _Floor:
    """(version, te, pos_b, vel_b, end_a, end_b): the bounds (8,) [m, m/s] of the estimate at
    `te` [s] from the parts' bounds pos_b, vel_b and end bounds ea, eb, raised to `floor` (the
    last estimate's of this epoch, None: none) when te is not before it. Each end's own bound
    is capped at pos_b, which stays the bound of both ends."""
    end_a, end_b = np.minimum(ea, pos_b), np.minimum(eb, pos_b)
    if floor is not None and te >= floor[1]:
        pos_b, vel_b = np.maximum(pos_b, floor[2]), np.maximum(vel_b, floor[3])
        end_a, end_b = np.maximum(end_a, floor[4]), np.maximum(end_b, floor[5])
    return (version, te, pos_b, vel_b, end_a, end_b)


def plan_velocity_gain(v: FloatArray, var: FloatArray, k: float) -> FloatArray:
    """Shrinkage gain (n,) in [0, 1] of velocities `v` (n, 3) [m/s] with per-axis variance
    `var` (n,) [m^2/s^2]: g = max(0, 1 - k var / |v|^2), the positive-part James-Stein factor
    (k = 1 for three axes; larger shrinks more). The planning centre x + g v tau then leaves
    a still keypoint nearly where it was measured (its velocity estimate is mostly noise:
    E|v|^2 = 3 var) while a fast one (|v|^2 >> var) is extrapolated nearly in full, its lag
    (1 - g) |v| tau <= k var tau / |v|. 0 for |v| = 0."""
    sq = _einsum("ij,ij->i", v, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = 1.0 - k * var / sq
    return np.asarray(np.where(sq > 0.0, np.clip(g, 0.0, 1.0), 0.0))


def part_axes(position: FloatArray, body: BodyModel) -> tuple[FloatArray, FloatArray]:
    """Capsule axes a, b (..., 8, 3) of every part from keypoints (..., 9, 3), as
    `BodyModel.segments`, except that a hand whose forearm is degenerate (< 1e-9 m) is a ball
    at the wrist (the planning centres of a capped wrist may sit on its elbow)."""
    a, b = position[..., _A_KP, :].copy(), position[..., _B_KP, :].copy()
    s = body.head_axis_start
    a[..., 0, :] = (1 - s) * a[..., 0, :] + s * b[..., 0, :]
    d = position[..., _HAND_WR, :] - position[..., _HAND_EL, :]
    dn = _norm(d)
    u = np.where((dn > 1e-9)[..., None], d / np.maximum(dn, 1e-9)[..., None], 0.0)
    b[..., _HANDS, :] = position[..., _HAND_WR, :] + (body.hand_length * body.scale) * u
    return a, b


# Keypoint rows of each part's end points a and b in `PARTS` order (hands: elbow, wrist).
_A_KP = np.array([_K[n] for n in ("neck", "neck", "r_shoulder", "r_elbow", "r_wrist",
                                  "l_shoulder", "l_elbow", "l_wrist")])  # fmt: skip
_B_KP = np.array([_K[n] for n in ("nose", "mid_hip", "r_elbow", "r_wrist", "r_wrist",
                                  "l_elbow", "l_wrist", "l_wrist")])  # fmt: skip
_HANDS = np.array([PARTS.index("r_hand"), PARTS.index("l_hand")])
_HAND_EL = np.array([_K["r_elbow"], _K["l_elbow"]])
_HAND_WR = np.array([_K["r_wrist"], _K["l_wrist"]])
# `_part_geometry_and_end_bounds` gathers these rows at once: the blocks a, b, wrist, elbow.
_GATHER = np.concatenate([_A_KP, _B_KP, _HAND_WR, _HAND_EL])
_BLOCKS = (slice(0, 8), slice(8, 16), slice(16, 18), slice(18, 20))


def part_geometry(
    kp: KeypointState, body: BodyModel, v_max: float, radius: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Safety capsule axes a, b (8, 3), radii (8,), position bounds (8,), end-point velocities
    vel_a, vel_b (8, 3) and velocity bounds (8,) of every part in `PARTS` order (the position
    bound is the larger of the two ends' bounds: `part_end_bounds` gives both), from keypoint
    safety balls (`KeypointState.safe_position`, `pos_bound`) and velocities (leading batch
    dimensions allowed). Rows of parts with an unknown keypoint are NaN.

    The axes are those of `BodyModel.segments` (a test checks they agree). Bounds: an end point
    that is a convex combination of keypoints gets the same combination of their bounds; the
    hand's far end wrist + L u adds L |u error| <= L sqrt(2 - 2 sqrt(1 - (e / |d|)^2)) (the
    largest direction change within the ball of radius e around d; L (1 + |u|) when e >= |d|),
    with d the forearm vector and e the sum of the wrist and elbow bounds; its velocity bound adds
    L ((|d'| + e') / (|d| - e) + |d'| / |d|), capped at 1.5 v_max + |v| (a hand 0.1 m beyond a
    >= 0.2 m forearm moves at most 1.5 x the faster arm keypoint).
    """
    return _part_geometry_and_end_bounds(kp, body, v_max, radius)[:7]


_Geometry = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
    FloatArray,
]  # fmt: skip


def _part_geometry_and_end_bounds(
    kp: KeypointState, body: BodyModel, v_max: float, radius: FloatArray | None = None
) -> _Geometry:
    """`part_geometry`'s seven arrays, then `part_end_bounds`' two (the a and b ends' own
    position bounds (..., 8) [m]), from one pass: the end bounds are the arrays whose larger
    `part_geometry` returns as the parts' bound, computed by the same operations in the same
    order (bit-identical to calling both; tested against them)."""
    # One gather per input of every row used (`_GATHER`), then views of its blocks: a, b
    # (8 rows each), the wrists and the elbows (2 each); the blocks never overlap, so writing
    # into a or b leaves the wrist rows as read.
    p_all, r_all = kp.safe[..., _GATHER, :], kp.pos_bound[..., _GATHER]
    v_all, rv_all = kp.velocity[..., _GATHER, :], kp.vel_bound[..., _GATHER]
    a, b, p_wr, p_el = (p_all[..., k, :] for k in _BLOCKS)
    ra, rb, r_wr, r_el = (r_all[..., k] for k in _BLOCKS)
    va, vb, v_wr, v_el = (v_all[..., k, :] for k in _BLOCKS)
    rva, rvb, rv_wr, rv_el = (rv_all[..., k] for k in _BLOCKS)
    # Head axis starts part of the way from the neck to the nose.
    s = body.head_axis_start
    a[..., 0, :] = (1 - s) * a[..., 0, :] + s * b[..., 0, :]
    ra[..., 0] = (1 - s) * ra[..., 0] + s * rb[..., 0]
    va[..., 0, :] = (1 - s) * va[..., 0, :] + s * vb[..., 0, :]
    rva[..., 0] = (1 - s) * rva[..., 0] + s * rvb[..., 0]
    # Hands: a = wrist, b = wrist + L u along the forearm.
    hand_len = body.hand_length * body.scale
    d = p_wr - p_el
    dn = _norm(d)
    good = dn > 1e-9
    safe = np.where(good, dn, 1.0)
    u = np.where(good[..., None], d / safe[..., None], 0.0)
    e = r_wr + r_el
    d_dot = v_wr - v_el
    e_dot = rv_wr + rv_el
    dd = _norm(d_dot)
    along = _einsum("...i,...i->...", u, d_dot)[..., None]
    tip_v = v_wr + hand_len * (d_dot - u * along) / safe[..., None]
    # |tip error| <= r_wr + L |u_true - u|. The true forearm lies in the ball of radius e around
    # d, so its direction is within theta = arcsin(e / |d|) of u and |u_true - u| <=
    # 2 sin(theta / 2) = sqrt(2 - 2 sqrt(1 - rho^2)), rho = e / |d| < 1; otherwise <= 1 + |u|
    # (the true tip is L from the true wrist), which also covers a degenerate forearm (u = 0).
    dir_err = _direction_error(e, safe, good)
    tip_b = r_wr + hand_len * dir_err
    tip_cap = 1.5 * v_max + _norm(tip_v)
    tip_vb = rv_wr + hand_len * ((dd + e_dot) / np.maximum(dn - e, 1e-3) + dd / safe)
    tip_vb = np.where(good, np.minimum(tip_vb, tip_cap), tip_cap)
    h = _HANDS
    a[..., h, :], ra[..., h], va[..., h, :], rva[..., h] = p_wr, r_wr, v_wr, rv_wr
    b[..., h, :], rb[..., h], vb[..., h, :], rvb[..., h] = p_wr + hand_len * u, tip_b, tip_v, tip_vb
    if radius is None:
        radius = np.array([body.radius(part) for part in PARTS])
    return a, b, radius, np.maximum(ra, rb), va, vb, np.maximum(rva, rvb), ra, rb


def _direction_error(e: FloatArray, d_norm: FloatArray, good: NDArray[np.bool_]) -> FloatArray:
    """Bound on |u_true - u| for a unit forearm direction u of a vector of length `d_norm`
    whose true value lies within `e` of it: sqrt(2 - 2 sqrt(1 - rho^2)), rho = e / |d| < 1;
    otherwise 2 (1 for a degenerate forearm, `good` False, where u = 0)."""
    rho = np.where(good, e / d_norm, np.inf)
    with np.errstate(invalid="ignore"):
        tight = np.sqrt(2.0 - 2.0 * np.sqrt(np.maximum(1.0 - rho**2, 0.0)))
    return np.where(rho < 1.0, tight, np.where(good, 2.0, 1.0))


def part_end_bounds(kp: KeypointState, body: BodyModel) -> tuple[FloatArray, FloatArray]:
    """The position bounds (8,) [m] of each part's end a and end b separately, in `PARTS` order
    (leading batch dimensions allowed): the same bounds `part_geometry` takes the larger of
    (the head's a end interpolated, a hand's a end its wrist and its b end the tip bound). A
    true axis point a' + t (b' - a') lies within (1 - t) e_a + t e_b of the safety axis
    (convexity), which robust SSA reads as a tapered capsule (`HumanEstimate.bound_a`)."""
    r = kp.pos_bound
    ra, rb = r[..., _A_KP].copy(), r[..., _B_KP].copy()
    s = body.head_axis_start
    ra[..., 0] = (1 - s) * ra[..., 0] + s * rb[..., 0]
    p = kp.safe
    d = p[..., _HAND_WR, :] - p[..., _HAND_EL, :]
    dn = _norm(d)
    good = dn > 1e-9
    safe = np.where(good, dn, 1.0)
    r_wr = r[..., _HAND_WR]
    dir_err = _direction_error(r_wr + r[..., _HAND_EL], safe, good)
    ra[..., _HANDS] = r_wr
    rb[..., _HANDS] = r_wr + (body.hand_length * body.scale) * dir_err
    return ra, rb
