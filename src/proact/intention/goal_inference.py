"""Training-free baseline: Bayesian goal inference over the objects (Dragan & Srinivasa style).

A Boltzmann-rational reacher moving from s (where the hand was `horizon` [s] ago) to q (now)
toward goal g is more likely the cheaper the observed path is for that goal. With path-length
costs (C = length [m]):

    P(g | path s -> q) ∝ P(g) exp(-beta (L + |q - g|)) / exp(-beta |s - g|)

where L is the length of the path travelled from s to q (sampled every `path_spacing` [s] so
that tracking jitter does not add length). The "other" hypothesis (not reaching an object) is
a goal that can be reached from anywhere at no cost ("any place will do"): its likelihood
ratio is exp(-beta L) / exp(0). An idle hand (L = 0) thus gives every hypothesis the same
likelihood and the prior (`prior_other`) decides for "other"; a hand that moves efficiently
toward g keeps g's likelihood near 1 while "other" decays as exp(-beta L).

With several tracked points (both wrists) the one that travelled farthest over the horizon
is taken as the moving hand. Objects that are absent (NaN) get probability 0. Same
`predict_proba(window)` interface as `IntentionClassifier`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.errors import ModelError
from proact.intention.dataset import Sequence
from proact.intention.model import Window

__all__ = ["GoalInference", "GoalInferenceConfig"]

FloatArray = NDArray[np.float64]


class GoalInferenceConfig(Config):
    beta: float = Field(25.0, gt=0)  # [1/m] rationality: how sharply cost differences count
    horizon: float = Field(1.0, gt=0)  # [s] how far back the path starts
    path_spacing: float = Field(0.1, gt=0)  # [s] resampling of the path for its length
    prior_other: float = Field(0.5, gt=0, lt=1)  # prior of "other"; objects share the rest
    point_indices: tuple[int, ...] = ()  # rows of (T, K, 3) data to track; () = all
    # [m] where the tracked point ends relative to an object when it grasps it (e.g. the
    # wrist behind and above a block); the goal is object + offset
    goal_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


class GoalInference:
    """P(class | partial path) for classes ("other", object 1, ..., object n)."""

    def __init__(self, n_objects: int, config: GoalInferenceConfig | None = None) -> None:
        if n_objects < 1:
            raise ModelError("GoalInference needs at least one object")
        self.n_objects = n_objects
        self.config = config or GoalInferenceConfig()
        self.n_classes = n_objects + 1

    def _points(self, points: FloatArray) -> FloatArray:
        p = np.asarray(points, dtype=float)
        if p.ndim == 2:
            p = p[:, None, :]
        if self.config.point_indices:
            p = p[:, list(self.config.point_indices), :]
        return p

    def predict_proba_at(
        self, times: FloatArray, points: FloatArray, context: FloatArray, t_query: FloatArray
    ) -> FloatArray:
        """Probabilities (m, n_classes) at each of t_query (m,) [s].

        times (T,), points (T, K, 3) [m], context (m, n_objects, 3) [m] per query (NaN: absent).
        """
        cfg = self.config
        pts = self._points(points)
        times = np.asarray(times, dtype=float)
        tq = np.asarray(t_query, dtype=float)
        n_s = max(2, round(cfg.horizon / cfg.path_spacing) + 1)
        offs = np.linspace(-cfg.horizon, 0.0, n_s)
        ts = tq[:, None] + offs[None, :]  # (m, n_s)
        path = np.empty((len(tq), n_s, pts.shape[1], 3))
        for j in range(pts.shape[1]):
            for c in range(3):
                col = pts[:, j, c]
                ok = np.isfinite(col)
                path[:, :, j, c] = np.interp(ts, times[ok], col[ok]) if ok.any() else 0.0
        seg = np.linalg.norm(np.diff(path, axis=1), axis=-1)  # (m, n_s - 1, K)
        L_all = seg.sum(axis=1)  # (m, K)
        hand = np.argmax(L_all, axis=1)
        ar = np.arange(len(tq))
        L = L_all[ar, hand]  # (m,)
        s = path[ar, 0, hand]  # (m, 3)
        q = path[ar, -1, hand]
        O = np.asarray(context, dtype=float)
        if O.shape[1:] != (self.n_objects, 3):
            raise ModelError(f"context must be (m, {self.n_objects}, 3), got {O.shape}")
        present = np.all(np.isfinite(O), axis=2)
        Oz = np.where(present[..., None], O, 0.0) + np.asarray(cfg.goal_offset)
        d_q = np.linalg.norm(Oz - q[:, None, :], axis=2)
        d_s = np.linalg.norm(Oz - s[:, None, :], axis=2)
        n_present = np.maximum(present.sum(axis=1, keepdims=True), 1)
        log_prior_obj = np.log((1 - cfg.prior_other) / n_present)
        logit_obj = log_prior_obj - cfg.beta * (L[:, None] + d_q - d_s)
        logit_obj = np.where(present, logit_obj, -np.inf)
        logit_other = np.log(cfg.prior_other) - cfg.beta * L
        z = np.concatenate([logit_other[:, None], logit_obj], axis=1)
        z = z - z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return np.asarray(e / e.sum(axis=1, keepdims=True))

    def predict_proba(self, window: Window) -> FloatArray:
        """Class probabilities (n_classes,) at the newest instant of `window`."""
        if window.context is None:
            raise ModelError("GoalInference needs the object positions as context")
        t = np.asarray(window.times, dtype=float)
        return self.predict_proba_at(t, window.points, np.asarray(window.context)[None], t[-1:])[0]

    def predict_sequence(self, seq: Sequence) -> FloatArray:
        """Probabilities (T, n_classes) at every frame of a sequence (causal)."""
        if seq.context is None:
            raise ModelError("GoalInference needs sequences with object positions")
        return self.predict_proba_at(seq.times, seq.points, seq.context, seq.times)
