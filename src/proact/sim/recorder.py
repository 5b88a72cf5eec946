"""The episode log's arrays: one table of fields, and the recorder that fills it tick by tick.

`LOG_FIELDS` is the one place a log array is declared: its name, dtype, shape and unit.
`EpisodeRecorder.record(row)` takes one tick's values (a mapping with exactly the per-tick
fields' names) and `EpisodeRecorder.arrays(...)` stacks them with the table's dtypes, then
adds the derived fields (computed from the others once the episode is over). N is the
number of ticks, dof the robot's joints.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

from proact.human.body import PARTS, BodyModel
from proact.human.estimate import HumanEstimate
from proact.sim.distances import body_segments_batch, part_distances_batch

__all__ = [
    "ARRAY_FIELDS",
    "LOG_FIELDS",
    "EpisodeRecorder",
    "LogField",
    "RecorderError",
    "estimate_parts",
    "insertion_counts",
]


@dataclass(frozen=True)
class LogField:
    """One array of the log: `name`, `dtype`, `shape` (N first) with its unit, and whether it
    is `derived` from other fields after the episode instead of recorded each tick."""

    name: str
    dtype: DTypeLike
    shape: str
    doc: str
    derived: bool = False


LOG_FIELDS: tuple[LogField, ...] = (
    LogField("t", np.float64, "(N,) [s]", "time at the start of each tick"),
    LogField("q", np.float64, "(N, dof) [rad]", "joint positions"),
    LogField("dq", np.float64, "(N, dof) [rad/s]", "joint velocities"),
    LogField("u_nominal", np.float64, "(N, dof) [rad/s^2]", "PD output"),
    LogField("u", np.float64, "(N, dof) [rad/s^2]", "after the safety filter"),
    LogField("keypoints", np.float64, "(N, 9, 3) [m]", "the worker's true keypoints"),
    LogField(
        "robot_capsules",
        np.float64,
        "(N, n_caps, 2, 3) [m]",
        "robot capsule axis end points (a, b)",
    ),
    LogField(
        "part_distance",
        np.float64,
        "(N, 8) [m]",
        "min robot distance to each part in PARTS (NaN: absent)",
        derived=True,
    ),
    LogField("phi", np.float64, "(N,) [m^2]", "safety index reported by the filter (NaN: none)"),
    LogField("filter_status", np.int8, "(N,)", "index in meta['filter_statuses']"),
    LogField("filter_modified", np.bool_, "(N,)", "the filter changed the command"),
    LogField("probs", np.float64, "(N, 13)", "intention probabilities held by the system"),
    LogField("true_intention", np.int16, "(N,)", "0 other, i reaching block i"),
    LogField(
        "goal_surface", np.int8, "(N,)", "surface the robot is heading to / showing (0: none)"
    ),
    LogField("facing_surface", np.int8, "(N,)", "surface facing the worker (0: none)"),
    LogField("settled", np.bool_, "(N,)", "the container is still"),
    LogField("alert", np.bool_, "(N,)", "an alert is up"),
    LogField("phase", np.int16, "(N,)", "the worker's phase, index in meta['phases']"),
    LogField("n_inserted", np.int16, "(N,)", "blocks inserted so far"),
    LogField(
        "estimate_lost",
        np.bool_,
        "(N,)",
        "the worker is lost (no data for lost_after, or never seen)",
    ),
    LogField("failsafe", np.int8, "(N,)", "fail-safe mode, index in meta['failsafe_modes']"),
    LogField("filter_hazards", np.int16, "(N,)", "safety-filter rows reported as hazards"),
    LogField("n_people", np.int8, "(N,)", "people in the human estimate"),
    LogField(
        "estimate_axes",
        np.float64,
        "(N, 8, 2, 3) [m]",
        "the estimate's safety-ball centres (safe_a, safe_b) per part in PARTS, for t + "
        "control_dt (the time the command applies); NaN: no estimate of the part",
    ),
    LogField(
        "estimate_bound",
        np.float64,
        "(N, 8) [m]",
        "the estimate's position bound per part around estimate_axes (NaN: none)",
    ),
    LogField("n_tracked", np.int16, "(N,)", "operations done in the tracked task state"),
)

ARRAY_FIELDS: tuple[str, ...] = tuple(f.name for f in LOG_FIELDS)
_RECORDED: tuple[LogField, ...] = tuple(f for f in LOG_FIELDS if not f.derived)
_RECORDED_NAMES = frozenset(f.name for f in _RECORDED)


def estimate_parts(est: HumanEstimate) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The tracked worker's (person 0) parts of `est` in `PARTS` order: (axes (8, 2, 3) [m]
    the safety-ball centres safe_a, safe_b; bound (8,) [m] pos_bound), NaN for a part the
    estimate does not hold (or an invalid estimate)."""
    axes = np.full((len(PARTS), 2, 3), np.nan)
    bound = np.full(len(PARTS), np.nan)
    names = est.capsules.names
    if not est.valid or names is None or est.safe_a is None or est.safe_b is None:
        return axes, bound
    if names == PARTS and (est.person is None or not np.count_nonzero(est.person)):
        # the worker alone, in `PARTS` order (every tick of a one-person episode): the rows as
        # they are, the values the loop below would copy one by one
        axes[:, 0], axes[:, 1] = est.safe_a, est.safe_b
        bound[:] = est.pos_bound
        return axes, bound
    person = est.person if est.person is not None else np.zeros(len(names), np.intp)
    for i, (name, who) in enumerate(zip(names, person, strict=True)):
        if who == 0 and name in PARTS:
            j = PARTS.index(name)
            axes[j, 0], axes[j, 1] = est.safe_a[i], est.safe_b[i]
            bound[j] = est.pos_bound[i]
    return axes, bound


class RecorderError(ValueError):
    """A tick's row does not match the table of fields (a programming error)."""


class EpisodeRecorder:
    """Collects one row per tick and turns them into the log's arrays (`LOG_FIELDS`)."""

    def __init__(self) -> None:
        self._rows: dict[str, list[Any]] = {f.name: [] for f in _RECORDED}

    def __len__(self) -> int:
        return len(self._rows["t"])

    def record(self, row: Mapping[str, Any]) -> None:
        """One tick's values, keyed by exactly the recorded (non-derived) field names."""
        if row.keys() != _RECORDED_NAMES:
            missing = sorted(_RECORDED_NAMES - row.keys())
            extra = sorted(row.keys() - _RECORDED_NAMES)
            raise RecorderError(f"log row: missing {missing}, unknown {extra}")
        for name, value in row.items():
            self._rows[name].append(value)

    def arrays(self, body: BodyModel, robot_radii: NDArray[np.float64]) -> dict[str, NDArray[Any]]:
        """The recorded fields stacked with their dtypes (in table order), then the derived
        ones: `part_distance` from the keypoints (with `body`) and the robot capsules (radii
        `robot_radii` (n_caps,) [m])."""
        out: dict[str, NDArray[Any]] = {
            f.name: np.asarray(self._rows[f.name], dtype=f.dtype) for f in _RECORDED
        }
        seg_a, seg_b, seg_r = body_segments_batch(body, out["keypoints"])
        out["part_distance"] = part_distances_batch(
            out["robot_capsules"], robot_radii, seg_a, seg_b, seg_r
        )
        return out


def insertion_counts(
    true_inserted: Iterable[int],
    reports_truth: Sequence[bool] | None,
    insert_log: Sequence[tuple[int, str, bool]],
    retracted: Sequence[int],
    tracked_done: Iterable[int],
    pending: Iterable[int] = (),
) -> dict[str, int]:
    """What the insertion detector and the progress tracker got right and wrong in one episode.

    `true_inserted`: the blocks that went in; `reports_truth`: per insertion report delivered
    to the system, in order, whether it was a true one (None: exact insertions, every one
    reported); `insert_log`: the system's observations in order, (block, "reported" or
    "inferred", accepted by the tracker), the "reported" ones in the order of
    `reports_truth`; `retracted`: blocks whose report the system took back; `tracked_done`:
    the blocks done in the tracked state at the end; `pending`: true insertions whose report
    was still on its way when the episode ended (not counted as missed).

    Counts: `reports_true` / `reports_false` (false alarms delivered), `reports_missed` (true
    insertions never reported; `reports_pending` apart), `false_accepted` (false alarms the
    tracker believed, before any retraction), `false_rejected`, `retracted`, `inferred`
    (insertions recovered from the held block), `tracker_missing` (inserted but not done in the
    final tracked state) and `tracker_extra` (done in the tracked state but not inserted).
    """
    true_set = set(true_inserted)
    reported = [(b, acc) for b, src, acc in insert_log if src == "reported"]
    truth = [True] * len(reported) if reports_truth is None else list(reports_truth)
    if len(truth) != len(reported):
        raise RecorderError(
            f"insertion_counts: {len(truth)} report truths for {len(reported)} reports"
        )
    n_true = sum(truth)
    false_acc = sum(1 for (_, acc), ok in zip(reported, truth, strict=True) if acc and not ok)
    done = set(tracked_done)
    on_time = {b for (b, _), ok in zip(reported, truth, strict=True) if ok}
    late = (set(pending) & true_set) - on_time
    return {
        "reports_true": n_true,
        "reports_false": len(truth) - n_true,
        "reports_missed": len(true_set - on_time - late),
        "reports_pending": len(late),
        "false_accepted": false_acc,
        "false_rejected": len(truth) - n_true - false_acc,
        "retracted": len(retracted),
        "inferred": sum(1 for _, src, _ in insert_log if src == "inferred"),
        "tracker_missing": len(true_set - done),
        "tracker_extra": len(done - true_set),
    }
