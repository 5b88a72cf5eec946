"""Features for intention prediction: a window of the recent trajectory, relative to objects.

The network sees a *raw window*: the tracked points (a wrist, or several keypoints) sampled at
`n_samples` instants spaced `spacing` [s] apart, ending now::

    x = p(t - (n-1) * spacing), ..., p(t - spacing), p(t)      # (n_samples, n_points, 3) [m]

Two designs (`FeatureSpec.arch`):

- ``"global"``: any labelled 3-D trajectory data without objects. Features are the window
  positions relative to the newest sample, the newest sample itself, and the velocities
  (differences / spacing); one MLP maps them to the class logits.
- ``"per_object"``: data with object positions (context, (n_objects, 3)). Class 0 is "other"
  and class i means "reaching object i". One shared MLP scores each object from the
  window *relative to that object* (p - o_i, and the velocities), so the model does not care
  where the objects lie: a new layout is just new offsets. A second MLP scores "other" from
  the velocities alone. Objects that are absent (NaN rows: held or already inserted) get
  probability 0.

Every feature is *affine in the raw window* for a given context. Hence the composition
features -> normalisation -> ReLU MLP is itself a ReLU network on the raw window, and
`proact.intention.verify` can bound it exactly on an L-inf ball of wrist positions [m]:
"every recorded position may be off by up to eps metres".
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from proact.config import Config
from proact.errors import ModelError

__all__ = [
    "FeatureSpec",
    "global_feature_matrix",
    "make_inputs",
    "object_feature_matrices",
    "path_lengths",
    "sample_window",
    "sample_windows",
]

FloatArray = NDArray[np.float64]


class FeatureSpec(Config):
    """What the classifier looks at."""

    arch: Literal["global", "per_object"] = "per_object"
    n_samples: int = Field(6, ge=2, le=64)  # samples in the window, newest last
    spacing: float = Field(0.1, gt=0.0, le=2.0)  # [s] between window samples
    n_points: int = Field(1, ge=1, le=32)  # tracked points per frame (e.g. both wrists: 2)
    n_objects: int = Field(0, ge=0, le=256)  # objects in the context ("per_object" only)
    point_indices: tuple[int, ...] = ()  # rows taken from (T, K, 3) data; () = all rows
    # "all": the window holds every tracked point. "most_moving": only the point that
    # travelled farthest over the last `select_horizon` [s] (the active hand); the others
    # are ignored, and when that point's `mirror_y` entry is True the window and the
    # objects are mirrored in y (a left hand then looks like a right hand).
    select: Literal["all", "most_moving"] = "all"
    select_horizon: float = Field(1.0, gt=0.0, le=10.0)  # [s]
    mirror_y: tuple[bool, ...] = ()  # per tracked point; () = never mirror

    @model_validator(mode="after")
    def _check(self) -> FeatureSpec:
        if self.mirror_y and len(self.mirror_y) != self.n_points:
            raise ValueError("mirror_y must have one entry per tracked point (n_points)")
        if self.arch == "per_object" and self.n_objects < 1:
            raise ValueError("arch 'per_object' needs n_objects >= 1")
        if self.arch == "global" and self.n_objects != 0:
            raise ValueError("arch 'global' takes no objects (n_objects must be 0)")
        if self.point_indices and len(self.point_indices) != self.n_points:
            raise ValueError("point_indices must list exactly n_points rows")
        return self

    @property
    def net_points(self) -> int:
        """Points in the network's window: 1 when selecting the active point, else n_points."""
        return 1 if self.select == "most_moving" else self.n_points

    @property
    def raw_dim(self) -> int:
        """Length of the flattened raw window (n_samples * net_points * 3)."""
        return self.n_samples * self.net_points * 3

    @property
    def duration(self) -> float:
        """[s] time covered by the window."""
        return (self.n_samples - 1) * self.spacing

    @property
    def n_classes(self) -> int:
        """Classes of the per-object design: "other" plus one per object."""
        return self.n_objects + 1

    def select_points(self, points: FloatArray) -> FloatArray:
        """(T, K, 3) or (T, 3) -> (T, n_points, 3), picking `point_indices`."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim == 2:
            pts = pts[:, None, :]
        if pts.ndim != 3 or pts.shape[2] != 3:
            raise ModelError(f"points must have shape (T, 3) or (T, K, 3), got {pts.shape}")
        if self.point_indices:
            if max(self.point_indices) >= pts.shape[1]:
                raise ModelError(
                    f"point_indices {self.point_indices} do not fit data with "
                    f"{pts.shape[1]} points per frame"
                )
            pts = pts[:, list(self.point_indices), :]
        if pts.shape[1] != self.n_points:
            raise ModelError(
                f"the feature spec expects {self.n_points} points per frame, got {pts.shape[1]}"
            )
        return pts


def _velocity_matrix(spec: FeatureSpec) -> FloatArray:
    """(d_vel, raw_dim) map from the raw window to the window velocities [m/s]."""
    n, k = spec.n_samples, spec.net_points
    d = (n - 1) * k * 3
    V = np.zeros((d, spec.raw_dim))
    row = 0
    for s in range(1, n):
        for j in range(k * 3):
            V[row, s * k * 3 + j] = 1.0 / spec.spacing
            V[row, (s - 1) * k * 3 + j] = -1.0 / spec.spacing
            row += 1
    return V


def global_feature_matrix(spec: FeatureSpec) -> FloatArray:
    """(d_glob, raw_dim) linear map to the "global" features.

    For arch "global": [window relative to its newest sample, newest sample, velocities].
    For arch "per_object" (the "other" head): the velocities only.
    """
    V = _velocity_matrix(spec)
    if spec.arch == "per_object":
        return V
    n, k = spec.n_samples, spec.net_points
    d = spec.raw_dim
    last = np.zeros((k * 3, d))
    last[:, (n - 1) * k * 3 :] = np.eye(k * 3)
    rel = np.eye(d) - np.tile(last, (n, 1))
    rel = rel[: (n - 1) * k * 3]  # the newest sample is 0 relative to itself
    return np.vstack([rel, last, V])


def object_feature_matrices(spec: FeatureSpec) -> tuple[FloatArray, FloatArray]:
    """Affine map to the features of one object: f_i = A x + B o_i.

    Returns A (d_obj, raw_dim) and B (d_obj, 3): the window positions minus o_i, then the
    velocities (which do not depend on o_i).
    """
    n, k = spec.n_samples, spec.net_points
    V = _velocity_matrix(spec)
    A = np.vstack([np.eye(spec.raw_dim), V])
    B = np.zeros((A.shape[0], 3))
    B[: n * k * 3] = -np.tile(np.eye(3), (n * k, 1))
    return A, B


def sample_window(spec: FeatureSpec, times: FloatArray, points: FloatArray, t: float) -> FloatArray:
    """The raw window (n_samples, n_points, 3) ending at time `t` [s].

    `times` (T,) increasing [s], `points` (T, n_points, 3). Positions between frames are
    interpolated linearly; instants before the first frame take the first frame. NaN
    frames (lost tracking) are skipped by interpolating over them.
    """
    return sample_windows(spec, times, points, np.array([t]))[0]


def sample_windows(
    spec: FeatureSpec, times: FloatArray, points: FloatArray, t_query: FloatArray
) -> FloatArray:
    """Raw windows (m, n_samples, n_points, 3) ending at each of `t_query` (m,) [s]."""
    times = np.asarray(times, dtype=float)
    pts = np.asarray(points, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    offsets = (np.arange(spec.n_samples) - (spec.n_samples - 1)) * spec.spacing
    tq = t_query[:, None] + offsets[None, :]  # (m, n)
    out = np.empty((len(t_query), spec.n_samples, pts.shape[1], 3))
    for j in range(pts.shape[1]):
        for c in range(3):
            col = pts[:, j, c]
            ok = np.isfinite(col)
            if not ok.any():
                out[:, :, j, c] = 0.0
                continue
            out[:, :, j, c] = np.interp(tq, times[ok], col[ok])
    return out


def path_lengths(
    times: FloatArray, points: FloatArray, t_query: FloatArray, horizon: float, step: float
) -> FloatArray:
    """Length [m] (m, K) of each point's path over [t - horizon, t], sampled every `step` [s]."""
    n = max(2, round(horizon / step) + 1)
    offs = np.linspace(-horizon, 0.0, n)
    tq = np.asarray(t_query, dtype=float)[:, None] + offs[None, :]
    pts = np.asarray(points, dtype=float)
    out = np.zeros((tq.shape[0], pts.shape[1]))
    for j in range(pts.shape[1]):
        ok = np.all(np.isfinite(pts[:, j]), axis=1)
        if not ok.any():
            continue
        path = np.stack([np.interp(tq, times[ok], pts[ok, j, c]) for c in range(3)], axis=-1)
        out[:, j] = np.linalg.norm(np.diff(path, axis=1), axis=-1).sum(axis=1)
    return out


_MIRROR = np.array([1.0, -1.0, 1.0])


def make_inputs(
    spec: FeatureSpec,
    times: FloatArray,
    points: FloatArray,
    t_query: FloatArray,
    context: FloatArray | None,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Network inputs at each of t_query (m,): X (m, raw_dim), objects (m, n_obj, 3), present.

    points (T, n_points, 3) (already `select_points`-ed); context None or (m, n_objects, 3)
    per query (NaN rows: absent). Applies the active-point selection and mirroring of the
    spec; absent objects' rows are set to 0 and flagged in `present` (m, n_objects).
    """
    times = np.asarray(times, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    m = len(t_query)
    W = sample_windows(spec, times, points, t_query)  # (m, n, K, 3)
    mirror = np.zeros(m, dtype=bool)
    if spec.select == "most_moving":
        L = path_lengths(times, points, t_query, spec.select_horizon, spec.spacing)
        k = np.argmax(L, axis=1)
        W = W[np.arange(m), :, k][:, :, None, :]
        if spec.mirror_y:
            mirror = np.asarray(spec.mirror_y, dtype=bool)[k]
    W = np.where(mirror[:, None, None, None], W * _MIRROR, W)
    X = W.reshape(m, -1)
    n_obj = spec.n_objects if spec.arch == "per_object" else 0
    if n_obj == 0:
        return X, np.zeros((m, 0, 3)), np.zeros((m, 0), dtype=bool)
    if context is None:
        raise ModelError(f"the feature spec needs the positions of {n_obj} objects")
    O = np.asarray(context, dtype=float)
    if O.shape != (m, n_obj, 3):
        raise ModelError(f"context must be ({m}, {n_obj}, 3), got {O.shape}")
    present = np.all(np.isfinite(O), axis=2)
    O = np.where(present[..., None], O, 0.0)
    O = np.where(mirror[:, None, None], O * _MIRROR, O)
    return X, O, present
