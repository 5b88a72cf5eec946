"""Labelled 3-D trajectory data for intention prediction.

An `IntentionDataset` is a list of `Sequence`s. Each sequence is a variable-length track of
one or more 3-D points (a wrist, or several keypoints) with a label per frame (a label per
sequence is broadcast to its frames) and optional context: the positions of objects, fixed
(n_objects, 3) or per frame (T, n_objects, 3), NaN rows for objects that are absent (held,
already used). Any labelled 3-D trajectory data fits, not only the container task.

`IntentionDataset.windows(spec)` cuts every sequence into the fixed-size raw windows the
classifier sees (`proact.intention.features`), one per frame (or every `stride` frames).
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.errors import ModelError
from proact.intention.features import FeatureSpec, make_inputs

__all__ = ["IntentionDataset", "Sequence", "WindowSet"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Sequence:
    """One recorded or generated track.

    times (T,) [s] increasing; points (T, K, 3) [m]; labels (T,) int; context None or
    (T, n_objects, 3) [m] (NaN rows: absent); group: who/what produced it (e.g. "worker3/trial1").
    """

    times: FloatArray
    points: FloatArray
    labels: IntArray
    context: FloatArray | None = None
    group: str = ""
    layout: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float).reshape(-1)
        T = len(t)
        p = np.asarray(self.points, dtype=float)
        if p.ndim == 2:
            p = p[:, None, :]
        if p.ndim != 3 or p.shape[0] != T or p.shape[2] != 3:
            raise ModelError(f"sequence {self.group!r}: points must be (T, K, 3), got {p.shape}")
        if T < 1 or np.any(np.diff(t) <= 0):
            raise ModelError(f"sequence {self.group!r}: times must be strictly increasing")
        lab = np.asarray(self.labels)
        if lab.ndim == 0:
            lab = np.full(T, int(lab))
        lab = lab.astype(np.int64).reshape(-1)
        if len(lab) != T:
            raise ModelError(f"sequence {self.group!r}: {len(lab)} labels for {T} frames")
        ctx = self.context
        if ctx is not None:
            c = np.asarray(ctx, dtype=float)
            if c.ndim == 2:
                c = np.broadcast_to(c, (T, *c.shape)).copy()
            if c.ndim != 3 or c.shape[0] != T or c.shape[2] != 3:
                raise ModelError(
                    f"sequence {self.group!r}: context must be (n_objects, 3) or "
                    f"(T, n_objects, 3), got {c.shape}"
                )
            object.__setattr__(self, "context", c)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "labels", lab)

    def __len__(self) -> int:
        return len(self.times)


@dataclass(frozen=True)
class WindowSet:
    """Fixed-size training/evaluation samples.

    X (m, raw_dim) flattened raw windows [m]; objects (m, n_objects, 3) [m] with absent rows
    set to 0; present (m, n_objects) bool; y (m,) labels; seq (m,) index of the source
    sequence; t (m,) [s] time of the window's newest sample.
    """

    X: FloatArray
    objects: FloatArray
    present: NDArray[np.bool_]
    y: IntArray
    seq: IntArray
    t: FloatArray

    def __len__(self) -> int:
        return len(self.y)

    def take(self, idx: ArrayLike) -> WindowSet:
        i = np.asarray(idx)
        return WindowSet(
            self.X[i], self.objects[i], self.present[i], self.y[i], self.seq[i], self.t[i]
        )

    @staticmethod
    def concat(parts: Seq[WindowSet]) -> WindowSet:
        return WindowSet(
            np.concatenate([p.X for p in parts]),
            np.concatenate([p.objects for p in parts]),
            np.concatenate([p.present for p in parts]),
            np.concatenate([p.y for p in parts]),
            np.concatenate([p.seq for p in parts]),
            np.concatenate([p.t for p in parts]),
        )


@dataclass(frozen=True)
class IntentionDataset:
    """Variable-length labelled 3-D trajectories (see module docstring)."""

    sequences: tuple[Sequence, ...]
    classes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        seqs = tuple(self.sequences)
        if not seqs:
            raise ModelError("an IntentionDataset needs at least one sequence")
        n_obj = {None if s.context is None else s.context.shape[1] for s in seqs}
        if len(n_obj) > 1:
            raise ModelError(f"sequences disagree on the number of objects: {n_obj}")
        object.__setattr__(self, "sequences", seqs)
        if not self.classes:
            n = max(int(s.labels.max()) for s in seqs) + 1
            if self.n_objects:
                n = max(n, self.n_objects + 1)
            object.__setattr__(self, "classes", tuple(str(i) for i in range(n)))
        bad = [s.group for s in seqs if s.labels.min() < 0 or s.labels.max() >= len(self.classes)]
        if bad:
            raise ModelError(f"labels outside 0..{len(self.classes) - 1} in sequences {bad}")

    @classmethod
    def from_arrays(
        cls,
        times: Seq[ArrayLike],
        points: Seq[ArrayLike],
        labels: Seq[ArrayLike],
        context: Seq[ArrayLike] | None = None,
        groups: Seq[str] | None = None,
        classes: Seq[str] = (),
    ) -> IntentionDataset:
        """Build from parallel lists (one entry per sequence)."""
        n = len(times)
        if len(points) != n or len(labels) != n:
            raise ModelError("times, points and labels must have one entry per sequence")
        seqs = []
        for i in range(n):
            ctx = None if context is None else np.asarray(context[i], dtype=float)
            seqs.append(
                Sequence(
                    np.asarray(times[i], dtype=float),
                    np.asarray(points[i], dtype=float),
                    np.asarray(labels[i]),
                    ctx,
                    group="" if groups is None else groups[i],
                )
            )
        return cls(tuple(seqs), tuple(classes))

    @property
    def n_objects(self) -> int:
        c = self.sequences[0].context
        return 0 if c is None else int(c.shape[1])

    @property
    def n_points(self) -> int:
        return int(self.sequences[0].points.shape[1])

    def __len__(self) -> int:
        return len(self.sequences)

    def subset(self, indices: Seq[int]) -> IntentionDataset:
        return IntentionDataset(tuple(self.sequences[i] for i in indices), self.classes)

    def reach_phase(self, windows: WindowSet) -> FloatArray:
        """(m,) how far into its reach each window ends: (t - t_start) / (t_end - t_start) in
        [0, 1] over the reach's frames (a maximal run of one label i > 0; 0 at its first
        frame, 1 at its last, just before the grasp), NaN for windows labelled 0.

        `windows` must come from this data set (`windows(spec, stride)`): `seq` indexes its
        sequences and `t` is a frame time of that sequence.
        """
        out = np.full(len(windows), np.nan)
        for k in np.unique(windows.seq).tolist():
            s = self.sequences[k]
            lab = s.labels
            phase = np.full(len(s), np.nan)
            edges = np.flatnonzero(np.diff(lab) != 0) + 1
            for a, b in zip(
                np.concatenate([[0], edges]), np.concatenate([edges, [len(s)]]), strict=True
            ):
                if lab[a] > 0:
                    span = s.times[b - 1] - s.times[a]
                    phase[a:b] = (s.times[a:b] - s.times[a]) / span if span > 0 else 1.0
            rows = np.flatnonzero(windows.seq == k)
            idx = np.searchsorted(s.times, windows.t[rows])
            if np.any(idx >= len(s)) or np.any(
                s.times[np.minimum(idx, len(s) - 1)] != windows.t[rows]
            ):
                raise ModelError(f"reach_phase: windows of sequence {k} are not at its frames")
            out[rows] = phase[idx]
        return out

    def windows(self, spec: FeatureSpec, stride: int = 1) -> WindowSet:
        """One raw window per `stride` frames of every sequence (see `WindowSet`)."""
        if spec.arch == "per_object" and spec.n_objects != self.n_objects:
            raise ModelError(
                f"the feature spec expects {spec.n_objects} objects, the data has {self.n_objects}"
            )
        parts = []
        for k, s in enumerate(self.sequences):
            idx = np.arange(0, len(s), stride)
            pts = spec.select_points(s.points)
            ctx = None if s.context is None else s.context[idx]
            if spec.arch != "per_object":
                ctx = None
            X, O, present = make_inputs(spec, s.times, pts, s.times[idx], ctx)
            parts.append(
                WindowSet(X, O, present, s.labels[idx], np.full(len(idx), k), s.times[idx])
            )
        return WindowSet.concat(parts)
