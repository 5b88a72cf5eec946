"""Keypoint filter: raw, faulty frames -> the `HumanEstimate` the controller acts on.

Input: `RawFrame`s (9, 3) [m] world frame, stamped with their capture time, possibly late, out
of order, dropped, with NaN rows (missed keypoints) and glitches. Output at any query time t:
a `HumanEstimate` (capsules per part via `BodyModel`, end-point velocities, `pos_bound`,
`vel_bound`, `valid`, `stamp` = t, `age` = t - newest accepted capture), honouring the contract
of `proact.human.estimate`: only parts with an estimate, never a NaN.

Estimator (per keypoint, the three axes independent with the same 2 x 2 covariance):
a constant-velocity Kalman filter with white-acceleration process noise of spectral density
`process_psd` q [m^2/s^3] (Q(dt) = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]) and measurement noise
`meas_std` per axis. It handles irregular and missing frames exactly (the step uses the real
stamp difference). The estimated velocity is projected onto |v| <= v_max (a convex set holding
the truth, so the projection never moves the estimate away from it).

Physical assumptions (documented limits of the guarantee):
- speed: no keypoint moves faster than `v_max` = 2.0 m/s (ISO 13855's hand/arm approach speed
  K = 2000 mm/s; on six glitch-free recorded trials the frame-to-frame wrist speed has
  p95 0.39, p99.9 1.5 and max 2.3 m/s, the max including measurement noise);
- acceleration: no keypoint accelerates faster than `a_max` = 25 m/s^2 (fast point-to-point
  reaches peak near 10-15 m/s^2; minimum-jerk reach of 0.4 m in 0.4 s: 14 m/s^2).

Bounds. At each accepted update the filter sets the position bound b = n_sigma sqrt(P_pp) +
`pos_margin` and velocity bound bv = n_sigma sqrt(P_vv) + `vel_margin` (capped by v_max + |v|,
true for any speed <= v_max). At a later time t (tau = t - t_update: latency, drops, misses),
the keypoint is reported in the smallest of three balls:
  A (model):            centre x + v tau, radius n_sigma sqrt(P_pp(tau)) + pos_margin, the
                        Kalman prediction's own spread; trusted only for tau <= `model_horizon`;
  B (acceleration bound): centre x + v tau, radius b + bv tau + a_max tau^2 / 2;
  C (speed bound, "hold"): centre x,        radius b + v_max tau.
A or B win for short gaps (latency compensation by prediction), C for long ones (hold the last
estimate and grow the bound with max human speed x time). The velocity bound is the smallest
of n_sigma sqrt(P_vv(tau)) + vel_margin (tau <= model_horizon), bv + a_max tau and v_max + |v|.
Capsule end-point bounds follow from the keypoint bounds of the part (linear for head, torso
and arms; the hand's far end adds hand_length x the largest direction error of the forearm,
2 sin(arcsin(e / |d|) / 2) for a forearm d known to within e).
With the default sensor (1 cm noise, 50 ms latency, drops, occlusions, glitches) the bounds
hold the truth in > 99 % of ticks (tests/perception/test_filter.py measures it).

Gating (jump rejection): a measurement z is accepted only if its innovation is within
`gate_sigmas` standard deviations of the prediction AND z lies in both physical balls B and C
(widened by `gate_sigmas` x `meas_std`). Otherwise it is impossible (e.g. a wrist 0.3 m away
one 33 ms frame later) or implausible, and is rejected and counted. Rejected or missing
keypoints are held: their balls keep growing, so a real motion the gate missed is accepted as
soon as it is reachable. Such a contested re-acquisition (accepted after rejections) may itself
be a lasting glitch, so the old track is kept as an anchor for `confirm_frames` accepted frames:
meanwhile the reported keypoint stays centred on the anchor (so a controller that uses the
centre alone does not jump with a glitch) and its ball also covers the new track's ball, and a
measurement back near the anchor switches back to it. Thus a multi-frame glitch costs a larger
bound, not a wrong one, and the centre moves to the new track only once it is confirmed.

Rigid segments: the filter learns the longest length seen of each skeleton segment (neck-nose,
neck-shoulders, neck-hip, upper arms, forearms) from confirmed, simultaneously updated
keypoint pairs. Once a length L has `segment_min_samples` samples, the truth of a keypoint also
lies within its neighbour's ball grown by L (+ pos_margin): a wrist hidden behind the container
for a second stays within a forearm of its seen elbow instead of within 2 m of where it was
last seen. Its centre is then pulled onto the bone's reach from the neighbour (at most L from
it, in the held direction), and its radius is the smaller of the two balls seen from there
(at most 2 L plus the neighbour's radius). (Assumes the true segment lengths do not grow.)

Validity: when no keypoint has been accepted for `timeout` [s] (or never), the estimate is
`HumanEstimate.none` (valid=False): the safety controller must act on the worst case.
A keypoint never seen leaves its parts out (nothing is invented); one seen before is held.

`predict(t, taus)` gives the capsules at t + tau with bounds (the same balls, evaluated later),
for the planner; validity and age are those at t.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.geometry import Capsules
from proact.human.body import KEYPOINTS, PARTS, BodyModel, keypoint_index
from proact.human.estimate import HumanEstimate
from proact.perception.sources import RawFrame

__all__ = ["FilterConfig", "FilterStats", "KeypointFilter", "KeypointState"]

FloatArray = NDArray[np.float64]
N_KP = len(KEYPOINTS)
_K = {n: keypoint_index(n) for n in KEYPOINTS}


def _norm(x: FloatArray) -> FloatArray:
    """Norms over the last axis: (..., 3) -> (...)."""
    return np.asarray(np.sqrt(np.einsum("...i,...i->...", x, x)))


# Rigid segments of the keypoint skeleton (BODY_25 upper body), as row pairs.
_EDGES = np.array(
    [
        [_K[a], _K[b]]
        for a, b in (
            ("neck", "nose"),
            ("neck", "r_shoulder"),
            ("neck", "l_shoulder"),
            ("neck", "mid_hip"),
            ("r_shoulder", "r_elbow"),
            ("r_elbow", "r_wrist"),
            ("l_shoulder", "l_elbow"),
            ("l_elbow", "l_wrist"),
        )
    ]
)


class FilterConfig(Config):
    """Parameters of `KeypointFilter` (see the module docstring for their meaning)."""

    meas_std: float = Field(0.01, gt=0.0)  # [m] per-axis measurement noise
    process_psd: float = Field(1.0, gt=0.0)  # [m^2/s^3] white-acceleration spectral density
    v_max: float = Field(2.0, gt=0.0)  # [m/s] max keypoint speed
    a_max: float = Field(25.0, gt=0.0)  # [m/s^2] max keypoint acceleration
    n_sigma: float = Field(3.5, gt=0.0)  # bound = n_sigma x std (+ margin)
    pos_margin: float = Field(0.01, ge=0.0)  # [m] model-error allowance on position bounds
    vel_margin: float = Field(0.1, ge=0.0)  # [m/s] same for velocity bounds
    gate_sigmas: float = Field(4.5, gt=0.0)  # measurement-noise allowance of the gate [x meas_std]
    model_horizon: float = Field(0.15, ge=0.0)  # [s] longest gap over which ball A is trusted
    confirm_frames: int = Field(3, ge=1)  # accepted frames that confirm a contested re-acquisition
    timeout: float = Field(0.5, gt=0.0)  # [s] no accepted data this long -> valid=False
    segment_min_samples: int = Field(10, ge=1)  # fresh pairs before a segment length is used
    use_segment_caps: bool = True  # bound a held keypoint by its neighbour + segment length


@dataclass
class FilterStats:
    """Counters per keypoint (9,): accepted, rejected (implausible jumps), missing, late."""

    frames: int = 0
    bad_stamps: int = 0
    accepted: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    rejected: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    missing: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))
    late: NDArray[np.int64] = field(default_factory=lambda: np.zeros(N_KP, np.int64))


@dataclass(frozen=True)
class KeypointState:
    """Per-keypoint estimate at one time: centres (9, 3) [m], bounds (9,) [m], velocities
    (9, 3) [m/s], velocity bounds (9,) [m/s]; `known` (9,) marks keypoints ever seen (rows of
    unknown keypoints are NaN)."""

    position: FloatArray
    pos_bound: FloatArray
    velocity: FloatArray
    vel_bound: FloatArray
    known: NDArray[np.bool_]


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


class KeypointFilter:
    """Per-keypoint constant-velocity Kalman filter with physical gating and growing bounds.

    `update(frame)` takes one `RawFrame`; `estimate(t)` returns the `HumanEstimate` at `t` [s];
    `predict(t, taus)` the estimates at t + tau. Deterministic (no randomness).
    """

    def __init__(self, config: FilterConfig | None = None, body: BodyModel | None = None) -> None:
        self.config = config or FilterConfig()
        self.body = body or BodyModel()
        self._radius = np.array([self.body.radius(part) for part in PARTS])  # (8,) [m]
        self.reset()

    def reset(self) -> None:
        """Forget everything (no keypoint known, stats cleared)."""
        self._known = np.zeros(N_KP, dtype=bool)
        self._trk = _Track.empty()  # the current hypothesis
        self._anc = _Track.empty()  # the anchor: the track before a contested re-acquisition
        self._tentative = np.zeros(N_KP, dtype=np.int64)  # accepted frames left to confirm
        # While tentative: report the anchor's centre (True: the current track is the contested
        # re-acquisition) or the current track's (False: switched back, the anchor is it).
        self._centre_anchor = np.zeros(N_KP, dtype=bool)
        self._streak = np.zeros(N_KP, dtype=np.int64)  # consecutive rejections
        self._seg_len = np.zeros(len(_EDGES))  # [m] longest segment length seen
        self._seg_n = np.zeros(len(_EDGES), dtype=np.int64)  # fresh samples of it
        self.stats = FilterStats()
        self.last_rejected = np.zeros(N_KP, dtype=bool)
        self._cache: tuple[tuple[float, int], HumanEstimate] | None = None
        self._kp_cache: tuple[tuple[float, int], KeypointState] | None = None

    # ------------------------------------------------------------------ prediction

    def _predict(self, trk: _Track, idx: NDArray[np.intp], t: float | FloatArray) -> _Prediction:
        """Rows `idx` of `trk` predicted to time `t` [s] (tau clipped at 0).

        A scalar `t` gives arrays over the n rows; `t` of shape (H,) gives (H, n, ...) arrays.
        """
        c = self.config
        tau = np.maximum(np.asarray(t, dtype=np.float64)[..., None] - trk.t[idx], 0.0)
        tau2 = tau * tau
        P = trk.P[idx]
        q = c.process_psd
        p11 = P[:, 1, 1] + q * tau
        p01 = P[:, 0, 1] + tau * P[:, 1, 1] + (0.5 * q) * tau2
        p00 = P[:, 0, 0] + 2 * tau * P[:, 0, 1] + tau2 * P[:, 1, 1] + (q / 3) * tau2 * tau
        v = trk.v[idx]
        x0 = trk.x[idx]
        x = x0 + v * tau[..., None]
        b, bv = trk.b[idx], trk.bv[idx]
        r_a = c.n_sigma * np.sqrt(p00) + c.pos_margin
        r_b = b + bv * tau + (0.5 * c.a_max) * tau2
        r_c = b + c.v_max * tau
        r_va = np.where(tau <= c.model_horizon, c.n_sigma * np.sqrt(p11) + c.vel_margin, np.inf)
        r_vel = np.minimum(np.minimum(r_va, bv + c.a_max * tau), c.v_max + _norm(v))
        return _Prediction(tau, x, p00, p01, p11, r_a, r_b, x0, r_c, r_vel)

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
        """Take one frame; NaN rows, late frames and implausible jumps are handled, never raised."""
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
        finite = np.isfinite(z).all(axis=1)
        st.missing += ~finite
        R = c.meas_std**2
        # First sighting: position = measurement, velocity unknown (|v| <= v_max).
        new = np.flatnonzero(finite & ~self._known)
        if new.size:
            self._known[new] = True
            trk.t[new] = t_m
            trk.x[new] = z[new]
            trk.v[new] = 0.0
            trk.P[new] = np.array([[R, 0.0], [0.0, (c.v_max / c.n_sigma) ** 2]])
            self._set_bounds(trk, new)
            st.accepted[new] += 1
        old = finite & self._known
        old[new] = False
        late = old & (t_m <= trk.t)
        st.late += late
        idx = np.flatnonzero(old & ~late)
        if idx.size == 0:
            return
        pr = self._predict(trk, idx, t_m)
        ok = self._gate(pr, z[idx])
        # A keypoint still confirming a contested re-acquisition may jump back to its anchor.
        tent = self._tentative[idx] > 0
        back = np.zeros(idx.size, dtype=bool)
        if tent.any():
            ti = idx[tent]
            in_anchor = self._gate(self._predict(self._anc, ti, t_m), z[ti])
            in_anchor &= t_m > self._anc.t[ti]
            back[tent] = in_anchor
        back &= ~ok
        # Accepted on the current track after rejections: keep the old track as the anchor
        # until the new one is confirmed (the bound covers both meanwhile).
        contested = ok & (self._streak[idx] > 0) & ~tent
        if contested.any():
            trk.copy_rows_to(self._anc, idx[contested])
            self._tentative[idx[contested]] = c.confirm_frames
            self._centre_anchor[idx[contested]] = True
        if back.any():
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
            return
        fresh = contested | back
        confirming = acc[(self._tentative[acc] > 0) & ~fresh[accepted]]
        self._tentative[confirming] -= 1
        self._streak[acc] = 0
        if back.any():  # swapped rows: predict again from the restored track
            pr = self._predict(trk, idx, t_m)
        pr = self._take(pr, accepted)
        # Update (the same scalar gain on each axis).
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
        st.accepted[acc] += 1
        self._learn_segments(acc)

    def _learn_segments(self, acc: NDArray[np.intp]) -> None:
        """Longest length of each segment whose two keypoints were both just updated (and
        are confirmed): a rigid bone is at most this long (+ pos_margin)."""
        fresh = np.zeros(N_KP, dtype=bool)
        fresh[acc] = True
        fresh &= self._tentative == 0
        both = fresh[_EDGES[:, 0]] & fresh[_EDGES[:, 1]]
        if both.any():
            e = _EDGES[both]
            d = _norm(self._trk.x[e[:, 0]] - self._trk.x[e[:, 1]])
            self._seg_len[both] = np.maximum(self._seg_len[both], d)
            self._seg_n[both] += 1

    def _set_bounds(self, trk: _Track, idx: NDArray[np.intp]) -> None:
        c = self.config
        trk.b[idx] = c.n_sigma * np.sqrt(trk.P[idx, 0, 0]) + c.pos_margin
        cap = c.v_max + _norm(trk.v[idx])
        trk.bv[idx] = np.minimum(c.n_sigma * np.sqrt(trk.P[idx, 1, 1]) + c.vel_margin, cap)

    def update_all(self, frames: Iterable[RawFrame]) -> None:
        """`update` each frame in turn."""
        for f in frames:
            self.update(f)

    def step(self, t: float, frames: Iterable[RawFrame] = ()) -> HumanEstimate:
        """Take the frames that arrived by `t` [s], return the estimate at `t`."""
        self.update_all(frames)
        return self.estimate(t)

    # ------------------------------------------------------------------ output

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
            )
        return self._keypoints_many(np.asarray(t, dtype=np.float64))

    def _keypoints_at(self, t: float) -> KeypointState:
        """`keypoints` at the one time `t` [s] as a batch of one, (1, 9, 3) / (1, 9) arrays.

        Cached until the next frame: the estimate and the intention model both ask for the
        keypoints of the same tick. (A batch of one gives the same values as a scalar time:
        every operation is elementwise or a per-row reduction.)
        """
        key = (t, self.stats.frames)
        if self._kp_cache is None or self._kp_cache[0] != key:
            kp = self._keypoints_many(np.array([t]))
            for arr in (kp.position, kp.pos_bound, kp.velocity, kp.vel_bound, kp.known):
                arr.flags.writeable = False  # shared: read-only
            self._kp_cache = (key, kp)
        return self._kp_cache[1]

    def _keypoints_many(self, t: FloatArray) -> KeypointState:
        """`keypoints` at the times `t` (H,) [s]."""
        lead = np.shape(t)
        idx = np.flatnonzero(self._known)
        pos = np.full((*lead, N_KP, 3), np.nan)
        vel = np.full((*lead, N_KP, 3), np.nan)
        rb = np.full((*lead, N_KP), np.nan)
        rv = np.full((*lead, N_KP), np.nan)
        if idx.size:
            pr = self._predict(self._trk, idx, t)
            centre, radius = self._ball(pr)
            v = self._trk.v[idx]  # (n, 3): the same at every time
            r_vel = pr.r_vel
            tent = self._tentative[idx] > 0
            if tent.any():
                # Unconfirmed re-acquisition: centred on the anchor (the established track;
                # a jump the gate first rejected is more often a glitch than a real motion
                # faster than the gate), with the ball also holding the new track's ball.
                pa = self._predict(self._anc, idx[tent], t)
                ca, ra = self._ball(pa)
                on_anchor = self._centre_anchor[idx[tent]]
                sep = _norm(centre[..., tent, :] - ca)
                va = np.broadcast_to(self._anc.v[idx[tent]], ca.shape)
                v = np.broadcast_to(v, centre.shape).copy()
                vsep = _norm(v[..., tent, :] - va)
                r_own, rv_own = radius[..., tent], r_vel[..., tent]
                radius[..., tent] = np.where(
                    on_anchor, np.maximum(ra, sep + r_own), np.maximum(r_own, sep + ra)
                )
                r_vel[..., tent] = np.where(
                    on_anchor,
                    np.maximum(pa.r_vel, vsep + rv_own),
                    np.maximum(rv_own, vsep + pa.r_vel),
                )
                centre[..., tent, :] = np.where(on_anchor[:, None], ca, centre[..., tent, :])
                v[..., tent, :] = np.where(on_anchor[:, None], va, v[..., tent, :])
            pos[..., idx, :], rb[..., idx] = centre, radius
            vel[..., idx, :], rv[..., idx] = v, r_vel
            if self.config.use_segment_caps:
                self._cap_by_segments(pos, rb)
        return KeypointState(pos, rb, vel, rv, self._known.copy())

    def _cap_by_segments(self, pos: FloatArray, rb: FloatArray) -> None:
        """In place: a keypoint whose ball is larger than its neighbour's ball grown by the
        segment length (a bone is rigid) takes that ball instead. Two passes along the chain.

        The steps (src -> dst along one bone) run in order, each seeing the updates of the
        earlier ones. They are evaluated in one batch from the current step on: a step's
        result is kept until the first step that changes a ball, which is applied, and the
        batch is evaluated again after it (changes are rare, so this is one or two batches
        instead of up to 32 single steps, with the same floating-point operations).
        """
        usable = (self._seg_n >= self.config.segment_min_samples) & self._known[_EDGES].all(1)
        if not usable.any():
            return
        edges = _EDGES[usable]
        length = self._seg_len[usable] + self.config.pos_margin
        # Quick exit: no keypoint's ball exceeds its neighbour's grown ball (the usual case).
        r_i, r_j = rb[..., edges[:, 0]], rb[..., edges[:, 1]]
        if not (np.any(r_i + length < r_j) or np.any(r_j + length < r_i)):
            return
        # Steps in order: two passes; per bone (i, j) first i -> j, then j -> i.
        src = np.tile(np.stack([edges[:, 0], edges[:, 1]], axis=1).reshape(-1), 2)
        dst = np.tile(np.stack([edges[:, 1], edges[:, 0]], axis=1).reshape(-1), 2)
        bone = np.tile(np.repeat(length, 2), 2)
        k = 0
        while k < src.size:
            cand, centre, better = _segment_steps(pos, rb, src[k:], dst[k:], bone[k:])
            hit = np.flatnonzero(better.reshape(-1, src.size - k).any(axis=0))
            if hit.size == 0:
                return
            f, d = int(hit[0]), int(dst[k + hit[0]])
            b = better[..., f]
            rb[..., d] = np.where(b, cand[..., f], rb[..., d])
            pos[..., d, :] = np.where(b[..., None], centre[..., f, :], pos[..., d, :])
            k += f + 1

    @property
    def newest_stamp(self) -> float:
        """[s] stamp of the newest accepted measurement (-inf if none)."""
        return float(self._trk.t[self._known].max()) if self._known.any() else -np.inf

    @property
    def tentative(self) -> NDArray[np.bool_]:
        """(9,) keypoints whose last re-acquisition after rejected frames is not yet confirmed."""
        return np.asarray(self._tentative > 0)

    def estimate(self, t: float) -> HumanEstimate:
        """The human estimate at `t` [s] (see the module docstring).

        Repeated calls with the same `t` and no update in between return the same object.
        """
        key = (float(t), self.stats.frames)
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self._build(t, t))
        return self._cache[1]

    def predict(self, t: float, taus: Sequence[float]) -> list[HumanEstimate]:
        """Estimates at t + tau for each tau [s] >= 0, with validity and age of time `t`.

        All horizons are computed in one batch (cheaper than calling `estimate` per tau).
        """
        ts = t + np.asarray(taus, dtype=np.float64).reshape(-1)
        return self._build_many(ts, t)

    def _build(self, t_eval: float, t_now: float) -> HumanEstimate:
        return self._build_many(np.array([t_eval]), t_now, single=True)[0]

    def _build_many(
        self, ts: FloatArray, t_now: float, *, single: bool = False
    ) -> list[HumanEstimate]:
        """Estimates at the times `ts` (H,) [s]; `single`: ts is one time whose keypoints
        may come from (and go to) the keypoint cache."""
        newest = self.newest_stamp
        age = t_now - newest if np.isfinite(newest) else np.inf
        if not age <= self.config.timeout:
            return [HumanEstimate.none(stamp=float(te), age=float(age)) for te in ts]
        kp = self._keypoints_at(float(ts[0])) if single else self._keypoints_many(ts)
        a, b, radius, pb, va, vb, vbound = part_geometry(
            kp, self.body, self.config.v_max, self._radius
        )
        ok = np.isfinite(pb) & np.isfinite(vbound)
        for arr in (a, b, va, vb):
            ok &= np.isfinite(arr).all(axis=-1)
        out = []
        for h, te in enumerate(ts):
            good = ok[h]
            if good.all():  # every part (the usual case): views, no copies
                sel: slice | NDArray[np.bool_] = slice(None)
                names = PARTS
            else:
                sel = good
                names = tuple(p for p, g in zip(PARTS, good.tolist(), strict=True) if g)
            caps = Capsules(a[h, sel], b[h, sel], radius[sel], names)
            out.append(
                HumanEstimate(
                    caps,
                    va[h, sel],
                    vb[h, sel],
                    pb[h, sel],
                    vbound[h, sel],
                    True,
                    float(te),
                    float(max(age, 0.0)),
                )
            )
            for arr in (out[-1].vel_a, out[-1].vel_b, out[-1].pos_bound, out[-1].vel_bound):
                arr.flags.writeable = False  # shared by the estimate cache: read-only
        return out


def _segment_steps(
    pos: FloatArray, rb: FloatArray, src: NDArray[np.intp], dst: NDArray[np.intp], L: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Segment-cap steps src -> dst with bone lengths L (K,) [m] from the balls (pos, rb):
    the candidate radius (..., K), centre (..., K, 3) and whether it is smaller (..., K).

    The truth lies in dst's own ball and in src's ball grown by the bone. Centre: dst's
    estimate pulled onto the bone's reach from src (a rigid bone keeps its direction);
    radius: the smaller of the two balls seen from that centre. (Centring on src would give
    the tightest ball but moves a briefly hidden keypoint a whole bone away, e.g. a shoulder
    onto the neck, which a controller using the centre would act on.)
    """
    p_src = pos[..., src, :]
    rel = pos[..., dst, :] - p_src
    dist = _norm(rel)
    scale = np.where(dist > L, L / np.maximum(dist, 1e-12), 1.0)
    centre = p_src + rel * scale[..., None]
    near = np.minimum(dist, L)
    shift = dist - near
    r_dst = rb[..., dst]
    cand = np.minimum(r_dst + shift, near + rb[..., src] + L)
    return cand, centre, cand < r_dst - 1e-12


# Keypoint rows of each part's end points a and b in `PARTS` order (hands: elbow, wrist).
_A_KP = np.array([_K[n] for n in ("neck", "neck", "r_shoulder", "r_elbow", "r_wrist",
                                  "l_shoulder", "l_elbow", "l_wrist")])  # fmt: skip
_B_KP = np.array([_K[n] for n in ("nose", "mid_hip", "r_elbow", "r_wrist", "r_wrist",
                                  "l_elbow", "l_wrist", "l_wrist")])  # fmt: skip
_HANDS = np.array([PARTS.index("r_hand"), PARTS.index("l_hand")])
_HAND_EL = np.array([_K["r_elbow"], _K["l_elbow"]])
_HAND_WR = np.array([_K["r_wrist"], _K["l_wrist"]])


def part_geometry(
    kp: KeypointState, body: BodyModel, v_max: float, radius: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Capsule axes a, b (8, 3), radii (8,), position bounds (8,), end-point velocities
    vel_a, vel_b (8, 3) and velocity bounds (8,) of every part in `PARTS` order, from keypoint
    centres and bounds. Rows of parts with an unknown keypoint are NaN.

    The axes are those of `BodyModel.segments` (a test checks they agree). Bounds: an end point
    that is a convex combination of keypoints gets the same combination of their bounds; the
    hand's far end wrist + L u adds L |u error| <= L sqrt(2 - 2 sqrt(1 - (e / |d|)^2)) (the
    largest direction change within the ball of radius e around d; L (1 + |u|) when e >= |d|),
    with d the forearm vector and e the sum of the wrist and elbow bounds; its velocity bound adds
    L ((|d'| + e') / (|d| - e) + |d'| / |d|), capped at 1.5 v_max + |v| (a hand 0.1 m beyond a
    >= 0.2 m forearm moves at most 1.5 x the faster arm keypoint).
    """
    p, r, v, rv = kp.position, kp.pos_bound, kp.velocity, kp.vel_bound
    a, b = p[..., _A_KP, :], p[..., _B_KP, :]
    ra, rb = r[..., _A_KP], r[..., _B_KP]
    va, vb = v[..., _A_KP, :], v[..., _B_KP, :]
    rva, rvb = rv[..., _A_KP], rv[..., _B_KP]
    # Head axis starts part of the way from the neck to the nose.
    s = body.head_axis_start
    a[..., 0, :] = (1 - s) * a[..., 0, :] + s * b[..., 0, :]
    ra[..., 0] = (1 - s) * ra[..., 0] + s * rb[..., 0]
    va[..., 0, :] = (1 - s) * va[..., 0, :] + s * vb[..., 0, :]
    rva[..., 0] = (1 - s) * rva[..., 0] + s * rvb[..., 0]
    # Hands: a = wrist, b = wrist + L u along the forearm.
    hand_len = body.hand_length * body.scale
    el, wr = _HAND_EL, _HAND_WR
    p_wr, v_wr, r_wr, rv_wr = p[..., wr, :], v[..., wr, :], r[..., wr], rv[..., wr]
    d = p_wr - p[..., el, :]
    dn = _norm(d)
    good = dn > 1e-9
    safe = np.where(good, dn, 1.0)
    u = np.where(good[..., None], d / safe[..., None], 0.0)
    e = r_wr + r[..., el]
    d_dot = v_wr - v[..., el, :]
    e_dot = rv_wr + rv[..., el]
    dd = _norm(d_dot)
    along = np.einsum("...i,...i->...", u, d_dot)[..., None]
    tip_v = v_wr + hand_len * (d_dot - u * along) / safe[..., None]
    # |tip error| <= r_wr + L |u_true - u|. The true forearm lies in the ball of radius e around
    # d, so its direction is within theta = arcsin(e / |d|) of u and |u_true - u| <=
    # 2 sin(theta / 2) = sqrt(2 - 2 sqrt(1 - rho^2)), rho = e / |d| < 1; otherwise <= 1 + |u|
    # (the true tip is L from the true wrist), which also covers a degenerate forearm (u = 0).
    rho = np.where(good, e / safe, np.inf)
    with np.errstate(invalid="ignore"):
        tight = np.sqrt(2.0 - 2.0 * np.sqrt(np.maximum(1.0 - rho**2, 0.0)))
    dir_err = np.where(rho < 1.0, tight, np.where(good, 2.0, 1.0))
    tip_b = r_wr + hand_len * dir_err
    tip_cap = 1.5 * v_max + _norm(tip_v)
    tip_vb = rv_wr + hand_len * ((dd + e_dot) / np.maximum(dn - e, 1e-3) + dd / safe)
    tip_vb = np.where(good, np.minimum(tip_vb, tip_cap), tip_cap)
    h = _HANDS
    a[..., h, :], ra[..., h], va[..., h, :], rva[..., h] = p_wr, r_wr, v_wr, rv_wr
    b[..., h, :], rb[..., h], vb[..., h, :], rvb[..., h] = p_wr + hand_len * u, tip_b, tip_v, tip_vb
    if radius is None:
        radius = np.array([body.radius(part) for part in PARTS])
    return a, b, radius, np.maximum(ra, rb), va, vb, np.maximum(rva, rvb)
