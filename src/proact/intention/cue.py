"""An early reach-direction cue, fused with the intention network's probabilities.

The network needs about 0.3-0.5 s of a reach before it says which block (README, "What each
part buys"): its window still holds the end of the previous motion. The working hand's
displacement from the point where it last rested already points at the block cluster it
goes to about 0.2 s into the reach. This module turns that displacement into a likelihood
per block and multiplies it into the network's probabilities (a log-linear fusion), using
only what the robot perceives: the filtered wrist keypoints, the blocks the object map sees
on the table, and the task state the progress tracker believes.

The working hand does not rest at a reach start: it is still finishing its previous motion
(the return from the container), and the filtered wrist keypoints carry 0.1-0.3 m/s of
velocity noise. So the cue is read from the wrist's *velocity*, fitted over a short window,
and accumulated over frames. Per hand h (wrist keypoint) at time t:

- velocity v [m/s]: the least-squares slope of the wrist's positions over the last
  `window` [s] (world frame; with `horizontal`, its x, y part, and every direction below
  likewise in the horizontal plane); its gate g = clip((|v| - speed_min) / (speed_full -
  speed_min), 0, 1);
- for each candidate block k (seen on the table, allowed by the task graph in the believed
  state, at least `min_block_distance` from the wrist), cos_k = v . (b_k - w) / (|v| |b_k -
  w|), and this frame's log-likelihood ratio against "other" l_k = gain * g * (cos_k -
  cos0); every other class (0 "other", blocks not seen, not allowed or too near) has 0;
- the hand with the larger gate gives the frame's l (one hand reaches at a time);
- evidence E = decay * E + l over frames (decay 0: this frame alone), clipped to
  +-`max_evidence` [nats]; E is what is fused.

Fusion (`fuse`): p_c proportional to p_net_c * exp(l_c), normalised. A still hand (g = 0) leaves
the network's probabilities as they are; a reach toward block k raises k and the blocks in
its direction, and lowers the blocks the hand moves away from. Blocks of surfaces already done,
or of another surface while one is in progress, are not candidates: the cue can turn the
robot only toward a surface the task allows, and never raises an alert on its own.

Release (`ReachCueConfig.release`, used by `proact.sim.system.FusedIntention.released`): a
missed insertion report of a surface's last block leaves the robot believing that surface
still in progress and that block still in the hand, so the next surface's reach is ignored
until the worker's next grasp. A moving hand and a confident reach for another surface's
block say the hand is free, so the system takes the held block as inserted then (one hand,
one block: the held-block tracker's own inference, ~1.5 s earlier); the object map's
in-hand test takes a wrong one back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.errors import ModelError

__all__ = ["ReachCue", "ReachCueConfig", "fit_velocity", "fuse", "reach_loglik"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_XY = np.array([1.0, 1.0, 0.0])  # the horizontal plane's components (world z is up)
_P_FLOOR = 1e-12  # probabilities are floored here before the log (a 0 stays ~0 after fusion)


class ReachCueConfig(Config):
    """Settings of the reach-direction cue (module docstring), chosen on tuning workers 0-23
    only: first open loop, replaying settings on the intention stage's recorded inputs
    (`benchmarks/intention_lag.py --record`, then ``--cue-replay``; 39 surface changes the
    robot had to turn for: the turn 0.707 -> 0.682 s after the reach start, false turns 31
    -> 27; the 3-D direction, gain 4-20, cos0 0.7-0.9, windows 0.1-0.3 s and no evidence
    memory were no better), then in closed loop (`benchmarks/intention_lag.py --workers 24
    --population tuning`, with the release inference): the turn 0.71 -> 0.52 s, the worker's
    wait 6.98 -> 6.19 s per episode (constant "other" 8.95, oracle 5.47), task 69.86 ->
    69.20 s (README "What each part buys")."""

    enabled: bool = True  # False: the network's probabilities reach the policy unchanged
    gain: float = Field(12.0, ge=0.0)  # [nats] per unit of cosine above `cos0`, at full gate
    cos0: float = Field(0.8, ge=-1.0, lt=1.0)  # cosine neither raised nor lowered
    window: float = Field(0.2, gt=0.0)  # [s] the velocity fit's span
    speed_min: float = Field(0.3, ge=0.0)  # [m/s] below: no cue (the filter's noise)
    speed_full: float = Field(0.6, gt=0.0)  # [m/s] from here the cue is fully on
    decay: float = Field(0.5, ge=0.0, lt=1.0)  # evidence kept from one frame to the next
    max_evidence: float = Field(6.0, gt=0.0)  # [nats] |E| clip
    min_block_distance: float = Field(0.08, ge=0.0)  # [m] blocks nearer the wrist: no cue
    hands: tuple[int, ...] = (4, 7)  # keypoint indices of the wrists (r_wrist, l_wrist)
    # Velocity and block directions in the horizontal plane only (world x, y): a reach lowers
    # the hand toward the table whichever block it goes to, so the vertical part of the
    # motion says nothing about which one; offline on tuning workers the horizontal cosine
    # put the right surface first at +0.27 s in 78 % of surface changes (3-D: 70 %).
    horizontal: bool = True
    # The reach releases the held block (`proact.sim.system.FusedIntention.released`): while
    # the block believed in the hand is the last of the surface believed in progress and is
    # not on the table, a moving hand (gate >= `release_gate`) and a fused probability >=
    # `release_threshold` on blocks of other surfaces on `release_k` consecutive frames mean
    # the hand is free, so the held block went in (its insertion report was missed). On the
    # main build 6 of 39 surface turns of tuning workers 0-23 waited 1.6-2.5 s for a missed
    # report of the previous surface's last block (recovered only at the next grasp). Chosen
    # on the same recordings: the network alone put >= 0.7 (0.8, 0.9) on another surface's
    # blocks for 2 frames while the worker still held such a last block 6 (4, 2) times in
    # 24 episodes; of the 2 at 0.9, one was with the hand still (the worker waiting), which
    # the gate removes. In closed loop on the same 24 tuning workers (with the cue) it bought
    # little: with it 69.20 s, wait 6.19 s, turn 0.52 s; without it 69.19 s, 6.20 s, 0.55 s.
    release: bool = True
    release_threshold: float = Field(0.9, gt=0.0, le=1.0)
    release_k: int = Field(2, ge=1)
    release_gate: float = Field(0.5, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> ReachCueConfig:
        if self.speed_full <= self.speed_min:
            raise ValueError(
                f"speed_full ({self.speed_full}) must exceed speed_min ({self.speed_min})"
            )
        if not self.hands or any(not 0 <= h < 9 for h in self.hands):
            raise ValueError(f"hands must be keypoint indices in 0..8, got {self.hands}")
        return self


def reach_loglik(
    wrist: FloatArray,
    velocity: FloatArray,
    blocks: FloatArray,
    candidate: BoolArray,
    gate: float,
    config: ReachCueConfig,
) -> FloatArray:
    """(n_blocks + 1,) one frame's log-likelihood ratios against "other" (index 0 is 0).

    `wrist` (3,) [m], `velocity` (3,) [m/s], world frame; `blocks` (n_blocks, 3) [m] (NaN:
    not seen; block i is class i + 1); `candidate` (n_blocks,) the blocks the task allows
    now; `gate` in [0, 1]. Non-candidates, unseen blocks and blocks nearer the wrist than
    `min_block_distance` get 0. With `config.horizontal` only the x, y parts count."""
    wrist = np.asarray(wrist, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    blocks = np.asarray(blocks, dtype=np.float64)
    n = blocks.shape[0]
    out = np.zeros(n + 1)
    if config.horizontal:
        v, wrist, blocks = v * _XY, wrist * _XY, blocks * _XY[None, :]
    vn = float(np.linalg.norm(v))
    if gate <= 0.0 or not np.isfinite(vn) or vn <= 0.0:
        return out
    e = blocks - wrist[None, :]
    en = np.linalg.norm(e, axis=1)
    ok = np.asarray(candidate, dtype=bool) & np.isfinite(en) & (en >= config.min_block_distance)
    ok &= en > 0.0
    if not ok.any():
        return out
    cos = (e[ok] @ v) / (en[ok] * vn)
    out[1:][ok] = config.gain * gate * (cos - config.cos0)
    return out


def fit_velocity(times: ArrayLike, points: ArrayLike) -> FloatArray | None:
    """(3,) [m/s] the least-squares slope of `points` (n, 3) [m] over `times` (n,) [s];
    None with fewer than two distinct times."""
    t = np.asarray(times, dtype=np.float64)
    if t.size < 2:
        return None
    tc = t - t.mean()
    den = float(tc @ tc)
    if den <= 0.0:
        return None
    p = np.asarray(points, dtype=np.float64)
    return np.asarray((tc @ (p - p.mean(axis=0))) / den)


def fuse(p_net: FloatArray, loglik: FloatArray) -> FloatArray:
    """(n,) the network's probabilities `p_net` (n,) times exp(`loglik`) (n,), normalised.

    Log-linear: log p = log max(p_net, 1e-12) + loglik - logsumexp. Zero log-likelihoods give
    `p_net` back (normalised). Raises `ModelError` on shape mismatch or non-finite input."""
    p = np.asarray(p_net, dtype=np.float64)
    ll = np.asarray(loglik, dtype=np.float64)
    if p.shape != ll.shape or p.ndim != 1:
        raise ModelError(f"fuse: p_net {p.shape} and loglik {ll.shape} must be equal (n,)")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(ll))):
        raise ModelError("fuse: p_net and loglik must be finite")
    if not ll.any():
        return p / p.sum()
    z = np.log(np.maximum(p, _P_FLOOR)) + ll
    z -= z.max()
    q = np.exp(z)
    return np.asarray(q / q.sum())


@dataclass
class ReachCue:
    """The cue's state over a stream of keypoint frames (module docstring).

    `update(t, keypoints, blocks, candidate)` with keypoints (9, 3) [m] (NaN: not seen),
    blocks (n_blocks, 3) [m] (NaN: not on the table) and candidate (n_blocks,) returns the
    accumulated log-likelihood ratios E (n_blocks + 1,) (0: no cue; 0 on every block that is
    not a candidate now)."""

    config: ReachCueConfig = field(default_factory=ReachCueConfig)
    gate: float = 0.0  # the last update's gate in [0, 1] (the moving hand's; 0: none moves)
    _hist: dict[int, list[tuple[float, FloatArray]]] = field(default_factory=dict)
    _evidence: FloatArray | None = None

    def velocity(self, hand: int, t: float) -> tuple[FloatArray, FloatArray] | None:
        """(wrist (3,) [m], velocity (3,) [m/s]) of keypoint `hand` from its frames within
        `window` of `t` [s] (after `update`), or None (fewer than two, or not seen at t)."""
        hist = self._hist.get(hand, [])
        if not hist or hist[-1][0] != t:
            return None
        ts = np.array([h[0] for h in hist])
        ps = np.array([h[1] for h in hist])
        v = fit_velocity(ts, ps)
        return None if v is None else (ps[-1], v)

    def update(
        self, t: float, keypoints: FloatArray, blocks: FloatArray, candidate: BoolArray
    ) -> FloatArray:
        kp = np.asarray(keypoints, dtype=np.float64)
        cfg = self.config
        n = np.asarray(blocks).shape[0]
        if self._evidence is None or self._evidence.shape != (n + 1,):
            self._evidence = np.zeros(n + 1)
        best: tuple[float, FloatArray, FloatArray] | None = None
        for i in cfg.hands:
            hist = self._hist.setdefault(i, [])
            w = kp[i]
            if np.all(np.isfinite(w)):
                hist.append((t, w.copy()))
            while hist and hist[0][0] < t - cfg.window - 1e-9:
                hist.pop(0)
            got = self.velocity(i, t)
            if got is None:
                continue
            vel = got[1] * _XY if cfg.horizontal else got[1]
            g = (float(np.linalg.norm(vel)) - cfg.speed_min) / (cfg.speed_full - cfg.speed_min)
            g = float(np.clip(g, 0.0, 1.0))
            if best is None or g > best[0]:
                best = (g, got[0], got[1])
        ll = np.zeros(n + 1)
        self.gate = best[0] if best is not None else 0.0
        if best is not None and best[0] > 0.0:
            ll = reach_loglik(best[1], best[2], blocks, candidate, best[0], cfg)
        e = np.clip(cfg.decay * self._evidence + ll, -cfg.max_evidence, cfg.max_evidence)
        self._evidence = e
        out = e.copy()
        out[1:][~np.asarray(candidate, dtype=bool)] = 0.0  # a block the task no longer allows
        return out
