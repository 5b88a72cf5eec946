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
frame's distances. When `../shared` is absent the study writes a note and returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.experiments.common import (
    StudyOptions,
    describe,
    fixed_study_main,
    markdown_table,
    run_logged,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.geometry import Capsules
from proact.human.body import PARTS, BodyModel
from proact.human.recorded import RecordedPlacement, read_recording
from proact.sim import EpisodeLog, Scenario, run_episode
from proact.sim.scenario import vary
from proact.sim.system import part_distances

__all__ = ["DATA_DIR", "analyse", "find_recordings", "jobs", "open_loop", "run"]

FloatArray = NDArray[np.float64]

# src/proact/experiments/recorded.py -> repo root is parents[3]; the shared folder sits beside it.
DATA_DIR = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "human_assembly_data"
CONTROLLERS: tuple[str, ...] = ("ssa", "robust_ssa")
REFERENCE_TIME = 90.0  # [s] of reference robot motion replayed (looped) in the open loop


def find_recordings(data_dir: Path = DATA_DIR) -> list[Path]:
    """Every TaskN/HumanM/trialK.txt under `data_dir`, sorted; [] if the folder is absent."""
    if not data_dir.is_dir():
        return []
    return sorted(data_dir.glob("Task*/Human*/trial*.txt"))


def _label(path: Path) -> str:
    return f"{path.parent.parent.name}/{path.parent.name}/{path.stem}"


@dataclass(frozen=True)
class _Design:
    recordings: int | None  # None: all
    controllers: tuple[str, ...]
    max_time: float | None  # [s] cut each replay (quick mode)


def _design(quick: bool) -> _Design:
    if quick:
        return _Design(1, ("ssa",), 8.0)
    return _Design(None, CONTROLLERS, None)


def jobs(quick: bool, data_dir: Path = DATA_DIR) -> list[Job]:
    """Closed-loop replays: one proactive episode per recording and controller."""
    d = _design(quick)
    recs = find_recordings(data_dir)[: d.recordings]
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
            out.append(Job(sc, 0, tags={"recording": _label(path), "ctrl": ctrl}))
    return out


def open_loop(
    recording: Path, reference: EpisodeLog, *, max_time: float | None = None
) -> dict[str, Any]:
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
    return {
        "recording": _label(recording),
        "frames": len(kp),
        "frames_missing_avoided": int(np.count_nonzero(~np.isfinite(d_av))),
        "min_distance_avoided": float(np.nanmin(d_av)) if np.isfinite(d_av).any() else float("inf"),
        "min_distance_allowed": float(np.nanmin(d_al)) if np.isfinite(d_al).any() else float("inf"),
        "contacts_avoided": onsets,
        "frames_within_d_min": int(
            np.count_nonzero(
                np.nan_to_num(d_av, nan=np.inf) < min(reference.meta["d_min"].values())
            )
        ),
    }


def analyse(
    results: list[EpisodeResult], open_rows: list[dict[str, Any]], out: Path, *, quick: bool = False
) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for r in results:
        rec = r.record
        rows.append(
            {
                "recording": rec["recording"],
                "controller": rec["ctrl"],
                "duration": rec["duration"],
                "min_distance_avoided": rec["min_distance_avoided"],
                "min_distance_allowed": rec["min_distance_allowed"],
                "contacts_avoided": rec["contacts_avoided"],
                "contacts_allowed": rec["contacts_allowed"],
                "filter_modified_fraction": rec["filter_modified_fraction"],
                "infeasible_ticks": rec["filter_infeasible_ticks"],
            }
        )
    write_csv(out / "closed_loop.csv", rows)
    write_csv(out / "open_loop.csv", open_rows)
    per_ctrl = {}
    for ctrl in sorted({x["controller"] for x in rows}):
        sel = [x for x in rows if x["controller"] == ctrl]
        st = describe([x["min_distance_avoided"] for x in sel])
        per_ctrl[ctrl] = {
            "replays": len(sel),
            "min_distance_avoided": st.min,
            "min_distance_avoided_mean": st.mean,
            "min_distance_allowed": float(np.min([x["min_distance_allowed"] for x in sel])),
            "contacts_avoided": sum(int(x["contacts_avoided"]) for x in sel),
            "contacts_allowed": sum(int(x["contacts_allowed"]) for x in sel),
            "simulated_s": float(sum(x["duration"] for x in sel)),
        }
    ol = {
        "replays": len(open_rows),
        "min_distance_avoided": float(
            min((x["min_distance_avoided"] for x in open_rows), default=float("nan"))
        ),
        "contacts_avoided": sum(int(x["contacts_avoided"]) for x in open_rows),
        "frames_within_d_min": sum(int(x["frames_within_d_min"]) for x in open_rows),
        "frames": sum(int(x["frames"]) for x in open_rows),
    }
    doc = study_doc("recorded", results, quick, closed_loop=per_ctrl, open_loop=ol)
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
            v["replays"],
            v["simulated_s"],
            v["min_distance_avoided"],
            v["min_distance_avoided_mean"],
            v["min_distance_allowed"],
            v["contacts_avoided"],
            v["contacts_allowed"],
        ]
        for c, v in per_ctrl.items()
    ]
    md = [
        f"# Recorded-motion replay ({'quick' if quick else 'full'}), {doc['when']}",
        "",
        "## closed loop (recording = the worker; proactive system)",
        "",
        markdown_table(header, body, digits=3),
        "",
        "## open loop (reference robot trajectory replayed, nothing reacts)",
        "",
        f"{ol['replays']} recordings, {ol['frames']} frames: min distance to avoided parts "
        f"{ol['min_distance_avoided']:.3f} m, {ol['contacts_avoided']} contacts, "
        f"{ol['frames_within_d_min']} frames inside d_min",
    ]
    write_summary(out, md, doc["standins"])
    return doc


def run(opts: StudyOptions, data_dir: Path = DATA_DIR) -> Path:
    out = opts.folder()
    recs = find_recordings(data_dir)
    if not recs:
        msg = f"recorded-motion study skipped: no recordings under {data_dir.resolve()}"
        print(msg, flush=True)
        (out / "summary.md").write_text(f"# Recorded-motion replay\n\n{msg}\n", encoding="utf-8")
        write_json(out / "summary.json", {"study": "recorded", "skipped": msg})
        return out
    d = _design(opts.quick)
    results = run_logged(jobs(opts.quick, data_dir), opts, "recorded")
    # The reference robot motion: the first REFERENCE_TIME seconds of a demo episode.
    ref_sc = vary(Scenario.preset("demo"), {"time_limit": REFERENCE_TIME})
    if opts.quick:
        ref_sc = vary(ref_sc, {"blocks": [1], "time_limit": 10.0})
    reference = run_episode(scenario=ref_sc, seed=0)
    open_rows = [open_loop(p, reference, max_time=d.max_time) for p in recs[: d.recordings]]
    analyse(results, open_rows, out, quick=opts.quick)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m proact.experiments.recorded [--out DIR] [--quick] [--jobs N] [--dask ADDR]`."""
    return fixed_study_main("recorded", argv, run)


if __name__ == "__main__":
    raise SystemExit(main())
