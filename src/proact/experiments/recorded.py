"""Recorded motion: real human arm motion replayed against the robot doing its task.

The recordings of `../shared/data/human_assembly_data` (Human_Assembly_Data, MIT licence:
5 assembly tasks x 2 people x 2 trials, wrists, elbows and shoulders from a RealSense camera
and OpenPose) are placed at the worker's position by `proact.human.recorded`
(`RecordedPlacement`, defaults) and replayed in two ways:

- closed loop: the recording is the worker of a proactive episode (scenario worker model
  `recorded`) with SSA and with robust SSA; the robot sees the recorded motion through the
  same perception and safety filter as a simulated worker's. Minimum distances to the avoided
  and the allowed parts and contacts are reported per recording.
- open loop (no reaction): the robot trajectory of a reference proactive episode (the default
  worker, the `demo` preset, seed 0, its first `REFERENCE_TIME` s) is played back, looped,
  while the recorded human moves;
  the distances tell how close the robot's task motion comes to real arm motion when nothing
  reacts to it (a reference for what the safety filter has to do).

Recordings carry NaN frames (OpenPose misses); a part missing in a frame is left out of that
frame's distances. When the data folder is absent (`proact.experiments.common.data_dir`) the
study writes a note and returns.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.experiments.common import (
    DATA_FOLDER,
    data_dir,
    describe,
    markdown_table,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.experiments.study import Sizes, Study
from proact.geometry import Capsules
from proact.human.body import PARTS, BodyModel
from proact.human.recorded import RecordedPlacement, read_recording
from proact.sim import EpisodeLog, Scenario, run_episode
from proact.sim.scenario import vary
from proact.sim.system import part_distances

log = logging.getLogger("proact.experiments.recorded")

__all__ = [
    "STUDY",
    "ClosedLoopRow",
    "ClosedLoopSummary",
    "OpenLoopRow",
    "OpenLoopSummary",
    "RecordedDesign",
    "Replay",
    "analyse",
    "find_recordings",
    "jobs",
    "open_loop",
]

FloatArray = NDArray[np.float64]

CONTROLLERS: tuple[str, ...] = ("ssa", "robust_ssa")
REFERENCE_TIME = 90.0  # [s] of reference robot motion replayed (looped) in the open loop


@dataclass(frozen=True)
class RecordedDesign:
    """Sizes of the study: which recordings, controllers, how long."""

    recordings: int | None  # the first N recordings; None: all
    controllers: tuple[str, ...]
    max_time: float | None  # [s] cut each replay (quick mode); None: the whole recording
    reference_time: float = REFERENCE_TIME  # [s] of the reference episode (open loop)
    reference_blocks: tuple[int, ...] | None = None  # the reference's blocks; None: all 12
    data: Path | None = None  # the data folder; None: `data_dir()`
    quick: bool = False


SIZES = Sizes(
    full=RecordedDesign(None, CONTROLLERS, None),
    quick=RecordedDesign(1, ("ssa",), 8.0, reference_time=10.0, reference_blocks=(1,), quick=True),
)


@dataclass(frozen=True)
class Replay:
    """The tags of an episode: the recording replayed and the controller."""

    recording: str  # "TaskN/HumanM/trialK"
    ctrl: str


@dataclass(frozen=True)
class ClosedLoopRow:
    """One closed-loop replay: distances [m], contacts and filter activity."""

    recording: str
    controller: str
    duration: float  # [s] simulated
    min_distance_avoided: float
    min_distance_allowed: float
    contacts_avoided: int
    contacts_allowed: int
    filter_modified_fraction: float
    infeasible_ticks: int


@dataclass(frozen=True)
class ClosedLoopSummary:
    """The closed-loop replays of one controller."""

    replays: int
    min_distance_avoided: float  # [m] over all replays
    min_distance_avoided_mean: float  # [m] mean of the replays' minima
    min_distance_allowed: float  # [m]
    contacts_avoided: int
    contacts_allowed: int
    simulated_s: float  # [s]


@dataclass(frozen=True)
class OpenLoopRow:
    """One recording against the replayed reference robot motion (nothing reacts)."""

    recording: str
    frames: int
    frames_missing_avoided: int  # frames with no avoided part seen
    min_distance_avoided: float  # [m] inf: never seen
    min_distance_allowed: float  # [m] inf: never seen
    contacts_avoided: int  # onsets of distance <= 0
    frames_within_d_min: int


@dataclass(frozen=True)
class OpenLoopSummary:
    """All open-loop replays."""

    replays: int
    min_distance_avoided: float  # [m]
    contacts_avoided: int
    frames_within_d_min: int
    frames: int


def _folder(d: RecordedDesign) -> Path | None:
    return d.data if d.data is not None else data_dir()


def find_recordings(folder: Path | None) -> list[Path]:
    """Every TaskN/HumanM/trialK.txt under `folder`, sorted; [] if it is None or absent."""
    if folder is None or not folder.is_dir():
        return []
    return sorted(folder.glob("Task*/Human*/trial*.txt"))


def _label(path: Path) -> str:
    return f"{path.parent.parent.name}/{path.parent.name}/{path.stem}"


def jobs(d: RecordedDesign) -> list[Job[Replay]]:
    """Closed-loop replays: one proactive episode per recording and controller."""
    recs = find_recordings(_folder(d))[: d.recordings]
    base = Scenario.preset("demo")
    placement = RecordedPlacement()
    out = []
    for path in recs:
        n_frames = len(read_recording(path))
        duration = n_frames / placement.fps + 1.0
        if d.max_time is not None:
            duration = min(duration, d.max_time)
        worker = {"model": "recorded", "file": str(path.resolve())}
        for ctrl in d.controllers:
            sc = vary(
                base,
                {
                    "name": f"recorded-{_label(path)}-{ctrl}",
                    "worker": worker,
                    "time_limit": duration,
                    "safety": {"controller": ctrl},
                },
            )
            out.append(Job(sc, 0, tags=Replay(_label(path), ctrl)))
    return out


def open_loop(
    recording: Path, reference: EpisodeLog, *, max_time: float | None = None
) -> OpenLoopRow:
    """Distances between a recorded human and a replayed (non-reacting) robot trajectory."""
    placement = RecordedPlacement()
    kp = read_recording(recording).to_world(placement)  # (T, 9, 3)
    if max_time is not None:
        kp = kp[: max(1, int(max_time * placement.fps))]
    caps = reference["robot_capsules"]  # (N, n, 2, 3)
    radii = np.asarray(reference.meta["robot_capsule_radii"], dtype=np.float64)
    t_ref = reference["t"]
    period = float(t_ref[-1] + reference.meta["control_dt"]) if len(t_ref) else 1.0
    body = BodyModel()
    avoided = [PARTS.index(p) for p in reference.meta["avoided_parts"]]
    allowed = [PARTS.index(p) for p in reference.meta["allowed_parts"]]
    d_av = np.full(len(kp), np.nan)
    d_al = np.full(len(kp), np.nan)
    for i in range(len(kp)):
        t = (i / placement.fps) % period
        k = min(int(np.searchsorted(t_ref, t, side="right")) - 1, len(t_ref) - 1)
        robot = Capsules(caps[k, :, 0], caps[k, :, 1], radii)
        human = body.capsules(kp[i])
        d = part_distances(robot, human, PARTS)
        if np.isfinite(d[avoided]).any():
            d_av[i] = np.nanmin(d[avoided])
        if allowed and np.isfinite(d[allowed]).any():
            d_al[i] = np.nanmin(d[allowed])
    touch = np.nan_to_num(d_av, nan=np.inf) <= 0.0
    onsets = int(np.count_nonzero(np.diff(np.concatenate([[0], touch.astype(np.int8)])) == 1))
    return OpenLoopRow(
        recording=_label(recording),
        frames=len(kp),
        frames_missing_avoided=int(np.count_nonzero(~np.isfinite(d_av))),
        min_distance_avoided=float(np.nanmin(d_av)) if np.isfinite(d_av).any() else float("inf"),
        min_distance_allowed=float(np.nanmin(d_al)) if np.isfinite(d_al).any() else float("inf"),
        contacts_avoided=onsets,
        frames_within_d_min=int(
            np.count_nonzero(
                np.nan_to_num(d_av, nan=np.inf) < min(reference.meta["d_min"].values())
            )
        ),
    )


def _closed_row(r: EpisodeResult[Replay]) -> ClosedLoopRow:
    rec = r.record
    return ClosedLoopRow(
        recording=r.tags.recording,
        controller=r.tags.ctrl,
        duration=rec.duration,
        min_distance_avoided=rec.min_distance_avoided,
        min_distance_allowed=rec.min_distance_allowed,
        contacts_avoided=rec.contacts_avoided,
        contacts_allowed=rec.contacts_allowed,
        filter_modified_fraction=rec.filter_modified_fraction,
        infeasible_ticks=rec.filter_infeasible_ticks,
    )


def _reference(d: RecordedDesign) -> EpisodeLog:
    """The reference robot motion: the first `reference_time` seconds of a demo episode."""
    changes: dict[str, Any] = {"time_limit": d.reference_time}
    if d.reference_blocks is not None:
        changes["blocks"] = list(d.reference_blocks)
    return run_episode(scenario=vary(Scenario.preset("demo"), changes), seed=0)


def analyse(results: list[EpisodeResult[Replay]], d: RecordedDesign, out: Path) -> dict[str, Any]:
    """The closed-loop table from `results`, the open-loop replays (run here, against one
    reference episode), the summary; a note instead when there are no recordings."""
    out.mkdir(parents=True, exist_ok=True)
    folder = _folder(d)
    recs = find_recordings(folder)[: d.recordings]
    if not recs:
        where = folder.resolve() if folder is not None else f"../{DATA_FOLDER} (not found)"
        msg = f"recorded-motion study skipped: no recordings under {where}"
        log.warning("%s", msg)
        (out / "summary.md").write_text(f"# Recorded-motion replay\n\n{msg}\n", encoding="utf-8")
        skipped: dict[str, Any] = {"study": "recorded", "skipped": msg}
        write_json(out / "summary.json", skipped)
        return skipped
    reference = _reference(d)
    open_rows = [open_loop(p, reference, max_time=d.max_time) for p in recs]
    rows = [_closed_row(r) for r in results]
    write_csv(out / "closed_loop.csv", rows)
    write_csv(out / "open_loop.csv", open_rows)
    per_ctrl = {}
    for ctrl in sorted({x.controller for x in rows}):
        sel = [x for x in rows if x.controller == ctrl]
        st = describe([x.min_distance_avoided for x in sel])
        per_ctrl[ctrl] = ClosedLoopSummary(
            replays=len(sel),
            min_distance_avoided=st.min,
            min_distance_avoided_mean=st.mean,
            min_distance_allowed=float(np.min([x.min_distance_allowed for x in sel])),
            contacts_avoided=sum(int(x.contacts_avoided) for x in sel),
            contacts_allowed=sum(int(x.contacts_allowed) for x in sel),
            simulated_s=float(sum(x.duration for x in sel)),
        )
    ol = OpenLoopSummary(
        replays=len(open_rows),
        min_distance_avoided=float(
            min((x.min_distance_avoided for x in open_rows), default=float("nan"))
        ),
        contacts_avoided=sum(int(x.contacts_avoided) for x in open_rows),
        frames_within_d_min=sum(int(x.frames_within_d_min) for x in open_rows),
        frames=sum(int(x.frames) for x in open_rows),
    )
    doc = study_doc("recorded", d.quick, closed_loop=per_ctrl, open_loop=ol)
    write_json(out / "summary.json", doc)
    header = [
        "controller",
        "replays",
        "sim time [s]",
        "min d avoided [m]",
        "mean of min d [m]",
        "min d allowed [m]",
        "contacts avoided",
        "contacts allowed",
    ]
    body = [
        [
            c,
            v.replays,
            v.simulated_s,
            v.min_distance_avoided,
            v.min_distance_avoided_mean,
            v.min_distance_allowed,
            v.contacts_avoided,
            v.contacts_allowed,
        ]
        for c, v in per_ctrl.items()
    ]
    md = [
        f"# Recorded-motion replay ({'quick' if d.quick else 'full'}), {doc['when']}",
        "",
        "## closed loop (recording = the worker; proactive system)",
        "",
        markdown_table(header, body, digits=3),
        "",
        "## open loop (reference robot trajectory replayed, nothing reacts)",
        "",
        f"{ol.replays} recordings, {ol.frames} frames: min distance to avoided parts "
        f"{ol.min_distance_avoided:.3f} m, {ol.contacts_avoided} contacts, "
        f"{ol.frames_within_d_min} frames inside d_min",
    ]
    write_summary(out, md)
    return doc


STUDY = Study("recorded", SIZES, jobs, analyse)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("recorded"))
