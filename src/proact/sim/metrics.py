"""Metrics of an episode: pure functions of an `EpisodeLog` (no simulation, no state).

Definitions (times in seconds; the episode starts at t = 0 with the worker at rest):

- task time: time of the last accepted insertion of the task; NaN if the episode did not
  complete (`log.completed` is False).
- surface time: for each surface in the order it was finished, the time from the previous
  surface's last insertion (or the start) to this surface's last insertion. The surface times
  add up to the task time (the paper's "single surface" row).
- block time, **between insertions** (`block_times`): for each block in the order inserted,
  the time from the previous accepted insertion (or the start) to this block's insertion; they
  add up to the task time (12 per task).
- block time, **the paper's per-block operation time** as best inferred (`first_block_times`):
  for each surface in the order started, the time from the end of the previous surface (its
  last insertion, or the start) to this surface's first insertion: "1 block on 1 surface",
  the block for which the robot must first turn the container (baseline: the command, the
  robot's 2-3 s move, then reach, grasp and insert; proactive: the reach with the robot
  turning on the predicted intention). 4 per task, they do not add up to the task time. The
  paper's Table I row "Single Block (i.e. 1 block on 1 surface)" has 8.64 s (baseline) and
  6.36 s (proactive), more than its task time / 12 (77.8 / 12 = 6.5 s), so it cannot be a
  partition of the task into blocks; its text explains it by the robot's move ("the human
  first controls the robot to move; after the robot finishes the motion, the human then grabs
  the block and inserts it", "shorter by approximately 2 seconds"), which only the first
  block of a surface waits for. The workers' timing was calibrated to it this way
  (`proact.experiments.realism`, `TaskTimes.first_blocks`).
- robot idle time: time before the task ends during which the robot is still (every joint
  slower than `STILL_SPEED`).
- worker waiting time: time before the task ends that the worker spends in a phase whose name
  starts with "wait" (waiting for the robot).
- distance profile: per tick, the smallest robot-to-part distance over a set of parts;
  minimum distance: its minimum over the episode.
- unknown distances: a part's true distance is unknown (NaN in the log) when one of its
  keypoints is missing or not finite (e.g. a gap in a recording). Unknown is never far: a
  tick where any part of a set is unknown is counted (`unknown_distances`: ticks and fraction
  per part set, and per part); there the profile is only an upper bound of the true smallest
  distance (the minimum over the known parts), NaN where no part is known, and a minimum
  distance over an episode with such ticks is an upper bound too (NaN if nothing is known).
- contacts: a contact is a maximal run of ticks with distance <= 0; counted separately for the
  avoided and the contact-allowed parts. A tick with no known contact but an unknown distance
  may hide one: such ticks are counted apart (`Contacts.avoided_unknown`, `allowed_unknown`),
  never as free of contact.
- filter activity: ticks whose filter status is not "idle" (fraction, number of onsets,
  counts per status) and ticks where the filter changed the command.
- prediction accuracy: argmax of the logged probabilities equals the true intention (over all
  ticks, and over the ticks of reaches only).
- lead time of a reach (a maximal run of ticks with true intention i > 0): the time from the
  moment the prediction becomes i and stays i to the end of the reach (the grasp); a reach
  whose prediction is not i at its end has no lead time (it is counted as not recognised).
- alerts: an alert is needed for a reach toward a block whose surface the task does not allow
  at that moment (another surface is in progress); it is missed when no alert is up during that
  reach. Raised alerts are counted by onsets; false alerts are onsets outside any such reach.

`task_times(steps)` times a worker-only rollout (`proact.sim.ideal.standalone_rollout`: a list
of `WorkerStep`s, no log) the same way from its insert events (`TaskTimes`, the paper's Table I).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.container import surface_of_block
from proact.errors import ConfigError
from proact.human.scene import WorkerStep
from proact.sim.episode import EpisodeLog

__all__ = [
    "STILL_SPEED",
    "Alerts",
    "Contacts",
    "FilterActivity",
    "TaskTimes",
    "UnknownDistances",
    "alerts",
    "block_times",
    "contacts",
    "distance_profile",
    "filter_activity",
    "first_block_times",
    "insert_times",
    "lead_times",
    "min_distance",
    "prediction_accuracy",
    "reaches",
    "robot_idle_time",
    "summarize",
    "surface_times",
    "task_time",
    "task_times",
    "unknown_distance_mask",
    "unknown_distances",
    "worker_wait_time",
]

STILL_SPEED = 0.02  # [rad/s]
FloatArray = NDArray[np.float64]


def insert_times(log: EpisodeLog) -> dict[int, float]:
    """Block -> time [s] of its accepted insertion, in insertion order."""
    out: dict[int, float] = {}
    for e in log.events:
        if e["kind"] == "insert" and e.get("accepted", True) and e["block"] not in out:
            out[int(e["block"])] = float(e["t"])
    return out


def task_time(log: EpisodeLog) -> float:
    """Time of the last insertion of a completed task; NaN when incomplete."""
    ins = insert_times(log)
    if not log.completed or not ins:
        return float("nan")
    return max(ins.values())


def block_times(log: EpisodeLog) -> dict[int, float]:
    """Block -> time since the previous insertion (or the start), in insertion order."""
    out: dict[int, float] = {}
    prev = 0.0
    for b, t in sorted(insert_times(log).items(), key=lambda kv: kv[1]):
        out[b] = t - prev
        prev = t
    return out


def first_block_times(log: EpisodeLog) -> dict[int, float]:
    """Surface -> [s] the paper's per-block operation time as best inferred (module
    docstring): from the end of the surface finished before this surface's first insertion
    (its last insertion; the start for the first surface) to this surface's first insertion.

    Surfaces with at least one task block inserted, in the order of their first insertions.
    """
    task = [int(b) for b in log.meta["task_blocks"]]
    ins = insert_times(log)
    firsts: dict[int, float] = {}
    ends: list[float] = []
    for s in sorted({surface_of_block(b) for b in task}):
        times = [ins[b] for b in task if surface_of_block(b) == s and b in ins]
        if times:
            firsts[s] = min(times)
        if len(times) == sum(1 for b in task if surface_of_block(b) == s):
            ends.append(max(times))
    out: dict[int, float] = {}
    for s, t in sorted(firsts.items(), key=lambda kv: kv[1]):
        prev = max((e for e in ends if e < t), default=0.0)
        out[s] = t - prev
    return out


def surface_times(log: EpisodeLog) -> dict[int, float]:
    """Surface -> time from the previous surface's end (or the start) to its last insertion.

    Only surfaces whose task blocks were all inserted are listed, in the order finished.
    """
    task = [int(b) for b in log.meta["task_blocks"]]
    ins = insert_times(log)
    ends: dict[int, float] = {}
    for s in sorted({surface_of_block(b) for b in task}):
        blocks = [b for b in task if surface_of_block(b) == s]
        if all(b in ins for b in blocks):
            ends[s] = max(ins[b] for b in blocks)
    out: dict[int, float] = {}
    prev = 0.0
    for s, t in sorted(ends.items(), key=lambda kv: kv[1]):
        out[s] = t - prev
        prev = t
    return out


def _end_index(log: EpisodeLog) -> int:
    """Ticks [0, end) before the task ended (all ticks if incomplete)."""
    t = log["t"]
    tt = task_time(log)
    return len(t) if not np.isfinite(tt) else int(np.searchsorted(t, tt, side="left"))


def _dt(log: EpisodeLog) -> float:
    return float(log.meta["control_dt"])


def robot_idle_time(log: EpisodeLog) -> float:
    """[s] the robot stood still before the task ended."""
    n = _end_index(log)
    still = np.max(np.abs(log["dq"][:n]), axis=1) < STILL_SPEED
    return float(np.count_nonzero(still)) * _dt(log)


def worker_wait_time(log: EpisodeLog) -> float:
    """[s] the worker spent in a 'wait*' phase before the task ended."""
    n = _end_index(log)
    waiting = [i for i, p in enumerate(log.meta["phases"]) if str(p).startswith("wait")]
    return float(np.count_nonzero(np.isin(log["phase"][:n], waiting))) * _dt(log)


def _part_columns(log: EpisodeLog, parts: list[str] | tuple[str, ...] | None) -> list[int]:
    names = list(log.meta["parts"])
    chosen = log.meta["avoided_parts"] if parts is None else parts
    return [names.index(p) for p in chosen]


def distance_profile(
    log: EpisodeLog, parts: list[str] | tuple[str, ...] | None = None
) -> FloatArray:
    """(N,) [m] per tick, the smallest distance to `parts` (default: the avoided parts).

    Where a part's distance is unknown (`unknown_distance_mask`) the value is the minimum over
    the known parts, an upper bound of the true one; NaN on ticks where no part is known.
    """
    cols = _part_columns(log, parts)
    d = log["part_distance"][:, cols]
    out = np.full(d.shape[0], np.nan)
    ok = np.isfinite(d).any(axis=1)
    out[ok] = np.nanmin(d[ok], axis=1)
    return out


def min_distance(log: EpisodeLog, parts: list[str] | tuple[str, ...] | None = None) -> float:
    """[m] the minimum over the episode of `distance_profile`; NaN if no distance is ever known
    (unknown is not far). With unknown ticks (`unknown_distances`) it is an upper bound."""
    prof = distance_profile(log, parts)
    return float(np.nanmin(prof)) if np.isfinite(prof).any() else float("nan")


def unknown_distance_mask(
    log: EpisodeLog, parts: list[str] | tuple[str, ...] | None = None
) -> NDArray[np.bool_]:
    """(N,) True on ticks where the distance of any of `parts` (default: avoided) is unknown."""
    d = log["part_distance"][:, _part_columns(log, parts)]
    return np.asarray(np.isnan(d).any(axis=1))


@dataclass(frozen=True)
class UnknownDistances:
    """Ticks on which a part set's smallest distance is not known (module docstring)."""

    ticks: int  # ticks with at least one part's distance unknown
    fraction: float  # of all ticks (0 for an empty log)
    per_part: dict[str, int]  # unknown ticks per part


def unknown_distances(
    log: EpisodeLog, parts: list[str] | tuple[str, ...] | None = None
) -> UnknownDistances:
    """How often the distance to `parts` (default: the avoided parts) is unknown."""
    chosen = list(log.meta["avoided_parts"] if parts is None else parts)
    d = log["part_distance"][:, _part_columns(log, chosen)]
    unknown = np.isnan(d)
    n = int(np.count_nonzero(unknown.any(axis=1)))
    per_part = {p: int(np.count_nonzero(unknown[:, k])) for k, p in enumerate(chosen)}
    return UnknownDistances(n, n / len(d) if len(d) else 0.0, per_part)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Maximal runs [start, stop) of True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


@dataclass(frozen=True)
class Contacts:
    """Contacts (runs of distance <= 0) with avoided and with allowed parts.

    `avoided_unknown` / `allowed_unknown`: ticks without a known contact on which some part's
    distance is unknown, so a contact cannot be ruled out (not counted as contacts, never as
    free of contact).
    """

    avoided: int
    avoided_time: float  # [s]
    allowed: int
    allowed_time: float  # [s]
    avoided_unknown: int = 0  # ticks
    allowed_unknown: int = 0  # ticks


def contacts(log: EpisodeLog) -> Contacts:
    """Count contacts with the avoided and, separately, the contact-allowed parts."""
    dt = _dt(log)
    res: list[float] = []
    unknown: list[int] = []
    n = len(log["t"])
    for parts in (log.meta["avoided_parts"], log.meta["allowed_parts"]):
        prof = distance_profile(log, parts) if parts else np.full(n, np.nan)
        # A known part at <= 0 is a contact whatever the unknown ones do.
        touch = np.isfinite(prof) & (prof <= 0.0)
        res += [len(_runs(touch)), float(np.count_nonzero(touch)) * dt]
        maybe = unknown_distance_mask(log, parts) & ~touch if parts else np.zeros(n, bool)
        unknown.append(int(np.count_nonzero(maybe)))
    return Contacts(int(res[0]), res[1], int(res[2]), res[3], unknown[0], unknown[1])


@dataclass(frozen=True)
class FilterActivity:
    """How much the safety filter acted."""

    active_fraction: float  # of ticks with status != idle
    activations: int  # onsets of non-idle runs
    modified_fraction: float  # of ticks where u != u_nominal
    counts: dict[str, int]  # ticks per status name


def filter_activity(log: EpisodeLog) -> FilterActivity:
    status = log["filter_status"]
    names = list(log.meta["filter_statuses"])
    n = max(len(status), 1)
    active = status != names.index("idle")
    counts = {name: int(np.count_nonzero(status == i)) for i, name in enumerate(names)}
    return FilterActivity(
        float(np.count_nonzero(active)) / n,
        len(_runs(active)),
        float(np.count_nonzero(log["filter_modified"])) / n,
        counts,
    )


def prediction_accuracy(log: EpisodeLog) -> tuple[float, float]:
    """(accuracy over all ticks, accuracy over reach ticks); NaN where there are none."""
    pred = np.argmax(log["probs"], axis=1)
    true = log["true_intention"]
    if len(true) == 0:
        return float("nan"), float("nan")
    reach = true > 0
    acc_all = float(np.mean(pred == true))
    acc_reach = float(np.mean(pred[reach] == true[reach])) if reach.any() else float("nan")
    return acc_all, acc_reach


def reaches(log: EpisodeLog) -> list[tuple[int, int, int]]:
    """Reaches as (block, start tick, stop tick): maximal runs of one true intention i > 0."""
    true = np.asarray(log["true_intention"])
    out = []
    for b in np.unique(true[true > 0]).tolist():
        for s, e in _runs(true == b):
            out.append((int(b), s, e))
    return sorted(out, key=lambda r: r[1])


def lead_times(log: EpisodeLog) -> list[float | None]:
    """Per reach (in order), the lead time [s] of the prediction; None if not recognised."""
    pred = np.argmax(log["probs"], axis=1)
    dt = _dt(log)
    out: list[float | None] = []
    for b, s, e in reaches(log):
        ok = pred[s:e] == b
        if not ok[-1]:
            out.append(None)
            continue
        wrong = np.flatnonzero(~ok)
        first = 0 if len(wrong) == 0 else int(wrong[-1]) + 1
        out.append((e - s - first) * dt)
    return out


@dataclass(frozen=True)
class Alerts:
    raised: int  # alert onsets
    needed: int  # reaches that break the one-surface rule
    missed: int  # needed but no alert during the reach
    false: int  # onsets outside any needed reach


def _in_progress(log: EpisodeLog, t: float) -> int | None:
    task = [int(b) for b in log.meta["task_blocks"]]
    done = [b for b, ti in insert_times(log).items() if ti < t]
    for s in sorted({surface_of_block(b) for b in task}):
        n_task = sum(1 for b in task if surface_of_block(b) == s)
        n_done = sum(1 for b in done if surface_of_block(b) == s)
        if 0 < n_done < n_task:
            return s
    return None


def alerts(log: EpisodeLog) -> Alerts:
    alert = np.asarray(log["alert"], dtype=bool)
    t = log["t"]
    onsets = [s for s, _ in _runs(alert)]
    needed = []
    for b, s, e in reaches(log):
        cur = _in_progress(log, float(t[s]))
        if cur is not None and surface_of_block(b) != cur:
            needed.append((s, e))
    missed = sum(1 for s, e in needed if not alert[s:e].any())
    false = sum(1 for o in onsets if not any(s <= o < e for s, e in needed))
    return Alerts(len(onsets), len(needed), missed, false)


def summarize(log: EpisodeLog) -> dict[str, Any]:
    """A flat record of the main metrics (for tables and CSV)."""
    bt = list(block_times(log).values())
    fb = list(first_block_times(log).values())
    st = list(surface_times(log).values())
    c = contacts(log)
    f = filter_activity(log)
    acc_all, acc_reach = prediction_accuracy(log)
    lt = [x for x in lead_times(log) if x is not None]
    al = alerts(log)
    allowed = log.meta["allowed_parts"]
    unk_av = unknown_distances(log)
    unk_al = unknown_distances(log, allowed) if allowed else UnknownDistances(0, 0.0, {})
    return {
        "system": log.meta["system"],
        "controller": log.meta["controller"],
        "seed": log.meta["seed"],
        "completed": log.completed,
        "task_time": task_time(log),
        "surface_time_mean": float(np.mean(st)) if st else float("nan"),
        "block_time_mean": float(np.mean(bt)) if bt else float("nan"),  # between insertions
        # the paper's per-block operation time (first block of a surface)
        "first_block_time_mean": float(np.mean(fb)) if fb else float("nan"),
        "robot_idle_time": robot_idle_time(log),
        "worker_wait_time": worker_wait_time(log),
        "min_distance_avoided": min_distance(log),
        "min_distance_allowed": min_distance(log, allowed) if allowed else float("inf"),
        "unknown_distance_ticks_avoided": unk_av.ticks,
        "unknown_distance_fraction_avoided": unk_av.fraction,
        "unknown_distance_ticks_allowed": unk_al.ticks,
        "unknown_distance_fraction_allowed": unk_al.fraction,
        **{f"contacts_{k}": v for k, v in asdict(c).items()},
        "filter_active_fraction": f.active_fraction,
        "filter_activations": f.activations,
        "filter_modified_fraction": f.modified_fraction,
        "filter_infeasible_ticks": f.counts.get("infeasible", 0),
        "filter_degenerate_ticks": f.counts.get("degenerate", 0),  # hazard rows: degraded mode
        "prediction_accuracy": acc_all,
        "prediction_accuracy_reach": acc_reach,
        "lead_time_mean": float(np.mean(lt)) if lt else float("nan"),
        "reaches_recognised": len(lt),
        "reaches": len(reaches(log)),
        "alerts_raised": al.raised,
        "alerts_needed": al.needed,
        "alerts_missed": al.missed,
        "alerts_false": al.false,
    }


# ---------------------------------------------------------------------- worker rollouts
@dataclass(frozen=True)
class TaskTimes:
    """Timing of one episode [s], defined from its insert events (the paper's Table I).

    - `task`: episode start to the last insertion (12 blocks on 4 surfaces).
    - `surfaces`: per surface, from the previous surface's last insertion (or the start) to
      this surface's last insertion (3 blocks on 1 surface; they sum to `task`).
    - `first_blocks`: per surface, from the previous surface's last insertion (or the start) to
      this surface's first insertion: "1 block on 1 surface", which includes commanding and
      waiting for the robot in the baseline.
    - `next_blocks`: the other insertions, each from the previous insertion (no robot move).
    """

    task: float
    surfaces: tuple[float, ...]
    first_blocks: tuple[float, ...]
    next_blocks: tuple[float, ...]


def task_times(steps: list[WorkerStep]) -> TaskTimes:
    """`TaskTimes` of an episode from its steps' insert events (blocks in surface order)."""
    inserts = [(e.t, e.block) for s in steps for e in s.events if e.kind == "insert" and e.block]
    if not inserts:
        raise ConfigError("task_times: the episode has no insert events")
    surfaces: list[float] = []
    first: list[float] = []
    nxt: list[float] = []
    t_prev_surface = 0.0
    t_prev = 0.0
    cur: int | None = None
    for i, (t, b) in enumerate(inserts):
        s = surface_of_block(b)
        if s != cur:
            first.append(t - t_prev_surface)
            cur = s
        else:
            nxt.append(t - t_prev)
        last_of_surface = i + 1 == len(inserts) or surface_of_block(inserts[i + 1][1]) != s
        if last_of_surface:
            surfaces.append(t - t_prev_surface)
            t_prev_surface = t
        t_prev = t
    return TaskTimes(inserts[-1][0], tuple(surfaces), tuple(first), tuple(nxt))
