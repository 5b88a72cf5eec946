"""Experts that label the points IADA asks about (or reject them as not human motion).

An `Expert` gets `Query`s - a raw window (a candidate motion), the training window it was
derived from and that window's label, the object positions - and answers each with a class
index, or None to reject ("not a plausible human motion") or abstain ("I cannot tell").
Every implementation passes the same contract test (tests/intention/test_experts.py).

- `SimulatedExpert`: the simulator's knowledge. The generator knows what the source motion
  was aiming at; a deviation of at most `trust_radius` [m] in every sample does not change
  what a person aims at, so the source label stands. Larger deviations, or motion a person
  cannot make (acceleration above `max_accel` [m/s^2]), are rejected.
- `ProcessExpert`: what a human expert has - it knows how the motion is generated (a
  minimum-jerk reach of the wrist to a grasp pose `grasp_offset` [m] from a block's centre)
  and *relabels*: a window whose hand heads for block k ("this is really a reach to block
  k"), or that is at rest or heads for no block ("other"), gets that label whatever the
  source's was; motion a person cannot make (acceleration above `max_accel`, speed above
  `max_speed`) is rejected ("not human motion"); ambiguous motion is abstained on.
- `InteractiveExpert`: draws the motion to a PNG and asks a person in the terminal
  (the input and output streams are arguments, so a test can script the answers).
- `ReferenceSetExpert`: labels by the nearest windows of a larger labelled set; abstains
  when none is within `radius` [m] or the neighbours disagree.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TextIO, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from proact.intention.dataset import WindowSet
from proact.intention.features import FeatureSpec

__all__ = [
    "Expert",
    "InteractiveExpert",
    "ProcessExpert",
    "Query",
    "ReferenceSetExpert",
    "SimulatedExpert",
    "max_acceleration",
    "max_speed",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Query:
    """A candidate motion to label.

    window (n_samples, n_points, 3) [m]; source (n_samples, n_points, 3) [m] the training
    window it came from; source_label its label; objects (n_objects, 3) [m] (NaN: absent;
    (0, 3) without objects); spacing [s] between samples.
    """

    window: FloatArray
    source: FloatArray
    source_label: int
    objects: FloatArray
    spacing: float


@runtime_checkable
class Expert(Protocol):
    """Labels queries: a class index each, or None (rejected / abstained)."""

    n_classes: int

    def label(self, queries: Sequence[Query]) -> list[int | None]: ...


def max_acceleration(window: FloatArray, spacing: float) -> float:
    """Largest second-difference acceleration [m/s^2] of any point in a (n, k, 3) window."""
    w = np.asarray(window, dtype=float)
    if w.shape[0] < 3:
        return 0.0
    acc = (w[2:] - 2 * w[1:-1] + w[:-2]) / spacing**2
    return float(np.max(np.linalg.norm(acc, axis=-1)))


def max_speed(window: FloatArray, spacing: float) -> float:
    """Largest first-difference speed [m/s] of any point in a (n, k, 3) window."""
    w = np.asarray(window, dtype=float)
    if w.shape[0] < 2:
        return 0.0
    return float(np.max(np.linalg.norm(np.diff(w, axis=0), axis=-1)) / spacing)


@dataclass
class SimulatedExpert:
    """Labels from the generator's knowledge of the target (see module docstring)."""

    n_classes: int
    trust_radius: float = 0.03  # [m] deviation that keeps the source's target
    max_accel: float = 20.0  # [m/s^2] above this the motion is not human

    def label(self, queries: Sequence[Query]) -> list[int | None]:
        out: list[int | None] = []
        for q in queries:
            dev = float(np.max(np.abs(q.window - q.source)))
            src_acc = max_acceleration(q.source, q.spacing)
            acc = max_acceleration(q.window, q.spacing)
            plausible = acc <= max(self.max_accel, src_acc)
            out.append(int(q.source_label) if dev <= self.trust_radius and plausible else None)
        return out


@dataclass
class ProcessExpert:
    """Relabels from the generating process (module docstring); the judgement, per query:

    1. *Not human motion* (None): any sample's acceleration above `max_accel` [m/s^2], or a
       speed above `max_speed` [m/s] (both from differences of the window samples, and never
       below the source's own, which is recorded motion).
    2. *Within trust* (`trust_radius` [m] of the source in every sample): the source label.
    3. Else the process decides (`decide`), from the newest sample p and the velocity v over
       the last `velocity_span` samples: the hand is *at block k* (|p - g_k| <= `near` [m],
       g_k = block k + `grasp_offset`) -> k (arriving, closing the hand on it); it rests
       (|v| <= `v_move` [m/s]) away from every block -> 0; it moves and heads for block k
       (cosine between v and g_k - p >= `cos_reach`, the best present block by at least
       `cos_margin` over the next) -> k; it moves and heads for no block (every cosine <
       `cos_other`) -> 0; anything else: abstain (None).
    4. A process label 0 for a reach source is an abstention: a reach often begins while the
       hand still finishes the previous motion, so "heads for no block" cannot overrule it.

    Windows are (n_samples, 1, 3) in the classifier's frame (a mirrored left hand comes with
    mirrored objects, so the rule is the same for either hand).
    """

    n_classes: int
    trust_radius: float = 0.01  # [m] deviation that keeps the source label as it is
    max_accel: float = 20.0  # [m/s^2]
    max_speed: float = 2.5  # [m/s]
    grasp_offset: tuple[float, float, float] = (0.05, 0.0, 0.06)  # [m] wrist - block centre
    near: float = 0.05  # [m]
    v_move: float = 0.08  # [m/s] slower than this the hand is at rest
    velocity_span: int = 2  # samples back for the velocity
    cos_reach: float = 0.9
    cos_margin: float = 0.05
    cos_other: float = 0.5

    def decide(self, window: FloatArray, objects: FloatArray, spacing: float) -> int | None:
        """The process label of one window (steps 3 of the class docstring), None: unclear."""
        w = np.asarray(window, dtype=float).reshape(window.shape[0], -1, 3)[:, 0]
        span = min(self.velocity_span, w.shape[0] - 1)
        p = w[-1]
        v = (w[-1] - w[-1 - span]) / (span * spacing)
        speed = float(np.linalg.norm(v))
        obj = np.asarray(objects, dtype=float).reshape(-1, 3)
        present = np.all(np.isfinite(obj), axis=1)
        if not present.any():
            return 0
        g = obj + np.asarray(self.grasp_offset)
        d = g - p
        dist = np.where(present, np.linalg.norm(d, axis=1), np.inf)
        k_near = int(np.argmin(dist))
        if dist[k_near] <= self.near:
            return k_near + 1
        if speed <= self.v_move:
            return 0
        cos = np.where(present, (d @ v) / np.maximum(dist * speed, 1e-12), -np.inf)
        order = np.argsort(-cos)
        best = float(cos[order[0]])
        second = float(cos[order[1]]) if present.sum() > 1 else -np.inf
        if best >= self.cos_reach and best - second >= self.cos_margin:
            return int(order[0]) + 1
        if best < self.cos_other:
            return 0
        return None

    def label(self, queries: Sequence[Query]) -> list[int | None]:
        out: list[int | None] = []
        for q in queries:
            acc = max_acceleration(q.window, q.spacing)
            speed = max_speed(q.window, q.spacing)
            if acc > max(self.max_accel, max_acceleration(q.source, q.spacing)) or speed > max(
                self.max_speed, max_speed(q.source, q.spacing)
            ):
                out.append(None)
                continue
            if float(np.max(np.abs(q.window - q.source))) <= self.trust_radius:
                out.append(int(q.source_label))
                continue
            lab = self.decide(q.window, q.objects, q.spacing)
            if lab is not None and (lab >= self.n_classes or (lab == 0 and q.source_label)):
                lab = None
            out.append(lab)
        return out


@dataclass
class ReferenceSetExpert:
    """Labels by the nearest examples in a larger labelled set of windows.

    Distance: L-inf between raw windows [m], so the reference set should come from the
    same object layouts as the queries (e.g. more recordings of the training setups). An
    object label of a reference window is carried over to the query's object at the same
    place (within `object_tol` [m]), else the expert abstains.
    """

    n_classes: int
    reference: WindowSet
    spec: FeatureSpec
    radius: float = 0.04  # [m] farthest neighbour that still counts
    k: int = 5  # neighbours that vote
    agreement: float = 0.8  # share of votes the winning label needs
    object_tol: float = 0.05  # [m]

    def label(self, queries: Sequence[Query]) -> list[int | None]:
        R = self.reference.X
        out: list[int | None] = []
        for q in queries:
            d = np.max(np.abs(R - q.window.reshape(1, -1)), axis=1)
            near = np.flatnonzero(d <= self.radius)
            if near.size == 0:
                out.append(None)
                continue
            near = near[np.argsort(d[near])][: self.k]
            votes = [self._carry(int(i), q) for i in near]
            labels, counts = np.unique([v for v in votes if v is not None], return_counts=True)
            if labels.size == 0 or counts.max() < self.agreement * len(votes):
                out.append(None)
                continue
            out.append(int(labels[np.argmax(counts)]))
        return out

    def _carry(self, i: int, q: Query) -> int | None:
        y = int(self.reference.y[i])
        if y == 0 or self.spec.arch != "per_object":
            return y
        o_ref = self.reference.objects[i, y - 1]
        obj = np.where(np.isfinite(q.objects), q.objects, np.inf)
        dist = np.linalg.norm(obj - o_ref, axis=1)
        j = int(np.argmin(dist))
        return j + 1 if dist[j] <= self.object_tol else None


@dataclass
class InteractiveExpert:
    """Shows each query as a picture and asks a person (answers: a class, r, or s).

    Answers: a class index or name -> that class; "r" -> reject (not human motion);
    "s" or an empty line or end of input -> abstain. Invalid answers are asked again
    (`retries` times).
    """

    n_classes: int
    classes: tuple[str, ...]
    picture_dir: Path
    input_stream: TextIO = sys.stdin
    output_stream: TextIO = sys.stdout
    retries: int = 2
    _count: int = 0

    def label(self, queries: Sequence[Query]) -> list[int | None]:
        out: list[int | None] = []
        for q in queries:
            self._count += 1
            png = self.render(q, self.picture_dir / f"query_{self._count:04d}.png")
            print(
                f"query {self._count}: motion drawn in {png}; it came from a "
                f"'{self.classes[q.source_label]}' example.",
                file=self.output_stream,
            )
            out.append(self._ask())
        return out

    def _ask(self) -> int | None:
        names = {c.lower(): i for i, c in enumerate(self.classes)}
        for _ in range(self.retries + 1):
            print(
                f"  class? [0-{self.n_classes - 1} or name, r = reject, s = skip] ",
                end="",
                file=self.output_stream,
                flush=True,
            )
            line = self.input_stream.readline()
            if line == "":
                return None  # end of input: abstain
            a = line.strip().lower()
            if a in ("", "s"):
                return None
            if a == "r":
                return None
            if a.isdigit() and 0 <= int(a) < self.n_classes:
                return int(a)
            if a in names:
                return names[a]
            print(f"  not understood: {line.strip()!r}", file=self.output_stream)
        return None

    @staticmethod
    def render(q: Query, path: Path) -> Path:
        """Draw the query (top view and side view) to `path` (PNG)."""
        from matplotlib.figure import Figure  # no pyplot: no global figure state

        path.parent.mkdir(parents=True, exist_ok=True)
        fig = Figure(figsize=(8, 4))
        axes = fig.subplots(1, 2)
        for ax, (i, j, name) in zip(
            axes, [(0, 1, "top (x, y)"), (0, 2, "side (x, z)")], strict=True
        ):
            for p in range(q.window.shape[1]):
                ax.plot(
                    q.source[:, p, i],
                    q.source[:, p, j],
                    "--",
                    color="0.6",
                    label="source" if p == 0 else None,
                )
                ax.plot(
                    q.window[:, p, i],
                    q.window[:, p, j],
                    "-o",
                    color="C3",
                    ms=3,
                    label="query" if p == 0 else None,
                )
                ax.plot(q.window[-1, p, i], q.window[-1, p, j], "o", color="C3", ms=7)
            for k, o in enumerate(q.objects):
                if np.all(np.isfinite(o)):
                    ax.plot(o[i], o[j], "s", color="C0", ms=5)
                    ax.annotate(str(k + 1), (o[i], o[j]), fontsize=7)
            ax.set_title(name)
            ax.set_aspect("equal", adjustable="datalim")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=80)
        return path
