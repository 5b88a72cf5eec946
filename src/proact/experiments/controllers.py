"""Safety controllers compared: task time against minimum distance and contacts.

Every controller of `proact.control` (none, stop-in-zone, ISO/TS 15066 speed and separation
monitoring, SSA, robust SSA) under the baseline and the proactive system, with the worker of
the `controllers` preset (one who leans in, so that the controllers have something to do),
over several episode seeds. Per (controller, system): completion, task time, the minimum
distance to the avoided parts (the smallest over the episodes and the mean of the episode
minima), contacts with avoided and with allowed parts, and how often the filter acted.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    StudyOptions,
    describe,
    markdown_table,
    run_logged,
    seeded_study_main,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = ["CONTROLLERS", "SYSTEMS", "analyse", "jobs", "run"]

CONTROLLERS: tuple[str, ...] = ("none", "stop_in_zone", "iso_ssm", "ssa", "robust_ssa")
SYSTEMS: tuple[str, ...] = ("baseline", "proactive")


@dataclass(frozen=True)
class _Design:
    seeds: tuple[int, ...]
    blocks: tuple[int, ...] | None
    time_limit: float | None


def _design(quick: bool) -> _Design:
    if quick:
        return _Design((0,), (1,), 25.0)
    return _Design((0, 1, 2), None, None)


def jobs(quick: bool, d: _Design | None = None) -> list[Job]:
    d = d or _design(quick)
    base = Scenario.preset("controllers")
    out = []
    for ctrl in CONTROLLERS:
        for system in SYSTEMS:
            upd: dict[str, Any] = {
                "system": system,
                "safety": {"controller": ctrl},
                "name": f"controllers-{ctrl}-{system}",
            }
            if d.blocks is not None:
                upd["blocks"] = list(d.blocks)
            if d.time_limit is not None:
                upd["time_limit"] = d.time_limit
            sc = vary(base, upd)
            for seed in d.seeds:
                out.append(Job(sc, 700 + seed, tags={"ctrl": ctrl}))
    return out


def _cells(results: list[EpisodeResult]) -> Iterator[tuple[str, str, list[dict[str, Any]]]]:
    """(controller, system, episode records) in `CONTROLLERS` x `SYSTEMS` order, non-empty."""
    for ctrl in CONTROLLERS:
        for system in SYSTEMS:
            sel = [
                r.record
                for r in results
                if r.record["ctrl"] == ctrl and r.record["system"] == system
            ]
            if sel:
                yield ctrl, system, sel


def summary_rows(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    """One row per (controller, system) in `CONTROLLERS` x `SYSTEMS` order."""
    rows = []
    for ctrl, system, sel in _cells(results):
        tt = describe([x["task_time"] for x in sel])
        dmin = np.array([x["min_distance_avoided"] for x in sel], dtype=float)
        rows.append(
            {
                "controller": ctrl,
                "system": system,
                "episodes": len(sel),
                "completed": sum(bool(x["completed"]) for x in sel),
                "task_time_mean": tt.mean,
                "task_time_std": tt.std,
                "min_distance_avoided": float(np.min(dmin)),
                "min_distance_avoided_mean": float(np.mean(dmin)),
                "contacts_avoided": sum(int(x["contacts_avoided"]) for x in sel),
                "contact_time_avoided": sum(float(x["contacts_avoided_time"]) for x in sel),
                "contacts_allowed": sum(int(x["contacts_allowed"]) for x in sel),
                "filter_modified_fraction": float(
                    np.mean([x["filter_modified_fraction"] for x in sel])
                ),
                "infeasible_ticks": sum(int(x["filter_infeasible_ticks"]) for x in sel),
            }
        )
    return rows


def analyse(results: list[EpisodeResult], out: Path, *, quick: bool = False) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.record for r in results])
    rows = summary_rows(results)
    write_csv(out / "controllers.csv", rows)
    _scatter(results, out / "controllers.png")
    doc = study_doc(
        "controllers",
        results,
        quick,
        rows=rows,
        contacts_avoided=sum(int(r.record["contacts_avoided"]) for r in results),
        contacts_avoided_with_ssa=sum(
            int(r.record["contacts_avoided"])
            for r in results
            if r.record["ctrl"] in ("ssa", "robust_ssa")
        ),
    )
    write_json(out / "summary.json", doc)
    header = [
        "controller",
        "system",
        "done",
        "task time [s]",
        "min d avoided [m]",
        "mean of episode min d [m]",
        "contacts avoided",
        "contacts allowed",
        "filter changed u",
    ]
    body = [
        [
            r["controller"],
            r["system"],
            f"{r['completed']}/{r['episodes']}",
            f"{r['task_time_mean']:.1f} ± {r['task_time_std']:.1f}"
            if np.isfinite(r["task_time_std"])
            else r["task_time_mean"],
            r["min_distance_avoided"],
            r["min_distance_avoided_mean"],
            r["contacts_avoided"],
            r["contacts_allowed"],
            f"{100 * r['filter_modified_fraction']:.1f}%",
        ]
        for r in rows
    ]
    md = [
        f"# Controller comparison ({'quick' if quick else 'full'}), {doc['when']}",
        "",
        markdown_table(header, body, digits=3),
        "",
        f"contacts with avoided parts: {doc['contacts_avoided']} in all, "
        f"{doc['contacts_avoided_with_ssa']} with SSA or robust SSA",
    ]
    write_summary(out, md, doc["standins"])
    return doc


def _scatter(results: list[EpisodeResult], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.2))
    ax = fig.subplots()
    markers = dict(zip(CONTROLLERS, ("x", "s", "^", "o", "D"), strict=True))
    colors = {"baseline": "#888888", "proactive": "#1f77b4"}
    for ctrl, system, sel in _cells(results):
        # Incomplete episodes are drawn at their duration (the time limit), hollow.
        tt = [x["task_time"] if np.isfinite(x["task_time"]) else x["duration"] for x in sel]
        dd = [x["min_distance_avoided"] for x in sel]
        done = [bool(x["completed"]) for x in sel]
        face = [colors[system] if d else "none" for d in done]
        ax.scatter(
            tt,
            dd,
            marker=markers[ctrl],
            facecolors=face,
            edgecolors=colors[system],
            label=f"{ctrl} / {system}",
            s=36,
        )
    d_min = Scenario.preset("controllers").safety.d_min
    ax.axhline(d_min, color="k", ls=":", lw=1.0)
    ax.axhline(0.0, color="#d62728", lw=0.8)
    ax.set_xlabel("task time [s] (hollow: incomplete, at the time limit)")
    ax.set_ylabel("min distance to avoided parts [m]")
    ax.legend(fontsize=6, ncol=2, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run(opts: StudyOptions, d: _Design | None = None) -> Path:
    out = opts.folder()
    results = run_logged(jobs(opts.quick, d), opts, "controllers")
    analyse(results, out, quick=opts.quick)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m proact.experiments.controllers [--seeds N] [--time-limit T] ...`."""
    return seeded_study_main("controllers", argv, _design, run, default_seeds=3)


if __name__ == "__main__":
    raise SystemExit(main())
