"""Evaluation of intention predictors on labelled sequences (pure functions of predictions).

A predictor is anything with `predict_sequence(seq) -> (T, n_classes)` (causal: frame k
uses frames <= k only): `IntentionClassifier`, `GoalInference`. The decision at a frame is
the most probable class.

Per reach (a maximal run of frames labelled i > 0, ending at the grasp):

- final decision: the decision at the reach's last frame (just before the grasp);
- lead time [s]: t_grasp - t_first, where t_first is the earliest frame from which the
  decision is i and stays i until the grasp (0 when the final decision is wrong);
- accuracy vs fraction observed: the decision after a fraction f of the reach's duration.

Per frame: accuracy, the confusion matrix (rows true, columns decided), and the false-alarm
rate (frames labelled "other" decided as a reach).
"""

from __future__ import annotations

from collections.abc import Sequence as Seq
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from proact.intention.dataset import IntentionDataset, Sequence

__all__ = [
    "FRACTIONS",
    "EvalResult",
    "Predictor",
    "evaluate",
    "false_alarm_rate",
    "lead_times",
    "reach_segments",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
FRACTIONS: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


class Predictor(Protocol):
    def predict_sequence(self, seq: Sequence) -> FloatArray: ...


def reach_segments(labels: IntArray) -> list[tuple[int, int, int]]:
    """Maximal runs of one label > 0: (start, stop (exclusive), label)."""
    lab = np.asarray(labels)
    out = []
    k = 0
    T = len(lab)
    while k < T:
        if lab[k] > 0:
            j = k
            while j < T and lab[j] == lab[k]:
                j += 1
            out.append((k, j, int(lab[k])))
            k = j
        else:
            k += 1
    return out


def lead_times(
    times: FloatArray, labels: IntArray, decisions: IntArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Per reach: lead time [s] and whether the final decision is right (see module doc).

    t_grasp is the time of the first frame after the reach (or the last frame's time plus
    one frame interval at the end of a sequence).
    """
    t = np.asarray(times, dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    leads = []
    right = []
    for a, b, lab in reach_segments(labels):
        t_grasp = t[b] if b < len(t) else t[-1] + dt
        ok = decisions[a:b] == lab
        if not ok[-1]:
            leads.append(0.0)
            right.append(False)
            continue
        wrong = np.flatnonzero(~ok)
        first = a if wrong.size == 0 else a + int(wrong[-1]) + 1
        leads.append(float(t_grasp - t[first]))
        right.append(True)
    return np.array(leads), np.array(right, dtype=bool)


def accuracy_at_fractions(
    labels: IntArray, decisions: IntArray, fractions: Seq[float] = FRACTIONS
) -> FloatArray:
    """Per reach and fraction: decision right after that fraction observed, (n_reach, n_f)."""
    rows = []
    for a, b, lab in reach_segments(labels):
        n = b - a
        idx = [a + min(n - 1, max(0, int(np.ceil(f * n)) - 1)) for f in fractions]
        rows.append([decisions[i] == lab for i in idx])
    return np.array(rows, dtype=float).reshape(-1, len(fractions))


def false_alarm_rate(decisions: IntArray, labels: IntArray | None = None) -> float:
    """Share of "other" frames (all frames if unlabelled) decided as a reach."""
    d = np.asarray(decisions)
    if labels is not None:
        d = d[np.asarray(labels) == 0]
    return float(np.mean(d > 0)) if d.size else float("nan")


@dataclass
class EvalResult:
    """Metrics of one predictor on one data set (accuracies in [0, 1], times [s])."""

    frame_accuracy: float
    final_accuracy: float
    n_reaches: int
    lead_median: float
    lead_mean: float
    accuracy_vs_fraction: dict[float, float]
    false_alarm_rate: float
    confusion: IntArray
    leads: FloatArray = field(repr=False)

    def summary(self) -> dict[str, float]:
        out = {
            "frame_accuracy": self.frame_accuracy,
            "final_accuracy": self.final_accuracy,
            "n_reaches": float(self.n_reaches),
            "lead_median_s": self.lead_median,
            "lead_mean_s": self.lead_mean,
            "false_alarm_rate": self.false_alarm_rate,
        }
        for f, a in self.accuracy_vs_fraction.items():
            out[f"acc_at_{round(f * 100)}pct"] = a
        return out


def evaluate(predictor: Predictor, data: IntentionDataset) -> EvalResult:
    """All metrics of `predictor` on every sequence of `data` (see module docstring)."""
    n_cls = len(data.classes)
    conf = np.zeros((n_cls, n_cls), dtype=np.int64)
    leads, rights, fracs = [], [], []
    dec_all, lab_all = [], []
    for seq in data.sequences:
        probs = predictor.predict_sequence(seq)
        dec = np.argmax(probs, axis=1)
        np.add.at(conf, (seq.labels, dec), 1)
        lt, ok = lead_times(seq.times, seq.labels, dec)
        leads.append(lt)
        rights.append(ok)
        fracs.append(accuracy_at_fractions(seq.labels, dec))
        dec_all.append(dec)
        lab_all.append(seq.labels)
    L = np.concatenate(leads)
    R = np.concatenate(rights)
    F = np.concatenate(fracs)
    d = np.concatenate(dec_all)
    y = np.concatenate(lab_all)
    return EvalResult(
        frame_accuracy=float(np.mean(d == y)),
        final_accuracy=float(R.mean()) if R.size else float("nan"),
        n_reaches=int(R.size),
        lead_median=float(np.median(L)) if L.size else float("nan"),
        lead_mean=float(L.mean()) if L.size else float("nan"),
        accuracy_vs_fraction={
            f: float(F[:, i].mean()) if F.size else float("nan") for i, f in enumerate(FRACTIONS)
        },
        false_alarm_rate=false_alarm_rate(d, y),
        confusion=conf,
        leads=L,
    )
