"""Safety controllers compared: task time against minimum distance and contacts.

Every controller of `proact.control` (none, stop-in-zone, ISO/TS 15066 speed and separation
monitoring, SSA, robust SSA) under the baseline and the proactive system, with the worker of
the `controllers` preset (one who leans in, so that the controllers have something to do),
over several episode seeds. Per (controller, system): completion, task time, the minimum
distance to the avoided parts (the smallest over the episodes and the mean of the episode
minima), contacts with avoided and with allowed parts, and how often the filter acted.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    describe,
    markdown_table,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeRecord, EpisodeResult, Job
from proact.experiments.study import Sizes, Study, seeds_option, time_limit_option
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "CONTROLLERS",
    "STUDY",
    "SYSTEMS",
    "ControllerRow",
    "ControllersDesign",
    "Ctrl",
    "analyse",
    "jobs",
    "summary_rows",
]

CONTROLLERS: tuple[str, ...] = ("none", "stop_in_zone", "iso_ssm", "ssa", "robust_ssa")
SYSTEMS: tuple[str, ...] = ("baseline", "proactive")


@dataclass(frozen=True)
class ControllersDesign:
    """Sizes of the study: episode seeds per (controller, system)."""

    seeds: tuple[int, ...]  # episode seed 700 + s for each
    blocks: tuple[int, ...] | None  # None: the scenario's
    time_limit: float | None  # [s] None: the scenario's
    quick: bool = False


SIZES = Sizes(
    full=ControllersDesign((0, 1, 2), None, None),
    quick=ControllersDesign((0,), (1,), 25.0, quick=True),
)


@dataclass(frozen=True)
class Ctrl:
    """The tags of an episode: the safety controller."""

    ctrl: str  # one of CONTROLLERS


@dataclass(frozen=True)
class ControllerRow:
    """One (controller, system) row: times [s], distances [m], contacts, filter activity."""

    controller: str
    system: str
    episodes: int
    completed: int
    task_time_mean: float
    task_time_std: float
    min_distance_avoided: float  # the smallest over the episodes
    min_distance_avoided_mean: float  # the mean of the episode minima
    contacts_avoided: int
    contact_time_avoided: float
    contacts_allowed: int
    filter_modified_fraction: float  # mean over the episodes
    infeasible_ticks: int


def jobs(d: ControllersDesign) -> list[Job[Ctrl]]:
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
                out.append(Job(sc, 700 + seed, tags=Ctrl(ctrl)))
    return out


def _cells(results: list[EpisodeResult[Ctrl]]) -> Iterator[tuple[str, str, list[EpisodeRecord]]]:
    """(controller, system, episode records) in `CONTROLLERS` x `SYSTEMS` order, non-empty."""
    for ctrl in CONTROLLERS:
        for system in SYSTEMS:
            sel = [r.record for r in results if r.tags.ctrl == ctrl and r.record.system == system]
            if sel:
                yield ctrl, system, sel


def summary_rows(results: list[EpisodeResult[Ctrl]]) -> list[ControllerRow]:
    """One row per (controller, system) in `CONTROLLERS` x `SYSTEMS` order."""
    rows = []
    for ctrl, system, sel in _cells(results):
        tt = describe([x.task_time for x in sel])
        dmin = np.array([x.min_distance_avoided for x in sel], dtype=float)
        rows.append(
            ControllerRow(
                controller=ctrl,
                system=system,
                episodes=len(sel),
                completed=sum(bool(x.completed) for x in sel),
                task_time_mean=tt.mean,
                task_time_std=tt.std,
                min_distance_avoided=float(np.min(dmin)),
                min_distance_avoided_mean=float(np.mean(dmin)),
                contacts_avoided=sum(int(x.contacts_avoided) for x in sel),
                contact_time_avoided=sum(float(x.contacts_avoided_time) for x in sel),
                contacts_allowed=sum(int(x.contacts_allowed) for x in sel),
                filter_modified_fraction=float(np.mean([x.filter_modified_fraction for x in sel])),
                infeasible_ticks=sum(int(x.filter_infeasible_ticks) for x in sel),
            )
        )
    return rows


def analyse(results: list[EpisodeResult[Ctrl]], d: ControllersDesign, out: Path) -> dict[str, Any]:
    """Write the episodes, the table, the scatter plot and the summary; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.row() for r in results])
    rows = summary_rows(results)
    write_csv(out / "controllers.csv", rows)
    _scatter(results, out / "controllers.png")
    doc = study_doc(
        "controllers",
        d.quick,
        rows=rows,
        contacts_avoided=sum(int(r.record.contacts_avoided) for r in results),
        contacts_avoided_with_ssa=sum(
            int(r.record.contacts_avoided) for r in results if r.tags.ctrl in ("ssa", "robust_ssa")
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
            r.controller,
            r.system,
            f"{r.completed}/{r.episodes}",
            f"{r.task_time_mean:.1f} ± {r.task_time_std:.1f}"
            if np.isfinite(r.task_time_std)
            else r.task_time_mean,
            r.min_distance_avoided,
            r.min_distance_avoided_mean,
            r.contacts_avoided,
            r.contacts_allowed,
            f"{100 * r.filter_modified_fraction:.1f}%",
        ]
        for r in rows
    ]
    md = [
        f"# Controller comparison ({'quick' if d.quick else 'full'}), {doc['when']}",
        "",
        markdown_table(header, body, digits=3),
        "",
        f"contacts with avoided parts: {doc['contacts_avoided']} in all, "
        f"{doc['contacts_avoided_with_ssa']} with SSA or robust SSA",
    ]
    write_summary(out, md)
    return doc


def _scatter(results: list[EpisodeResult[Ctrl]], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.5, 4.2))
    ax = fig.subplots()
    # "X" (filled), not "x": an unfilled marker ignores edgecolors and matplotlib warns.
    markers = dict(zip(CONTROLLERS, ("X", "s", "^", "o", "D"), strict=True))
    colors = {"baseline": "#888888", "proactive": "#1f77b4"}
    for ctrl, system, sel in _cells(results):
        # Incomplete episodes are drawn at their duration (the time limit), hollow.
        tt = [x.task_time if np.isfinite(x.task_time) else x.duration for x in sel]
        dd = [x.min_distance_avoided for x in sel]
        done = [bool(x.completed) for x in sel]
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
    ax.axhline(d_min, color="k", ls=":", lw=1.0, label=f"d_min = {d_min:.2f} m")
    ax.axhline(0.0, color="#d62728", lw=0.8, label="contact (distance 0)")
    ax.set_xlabel("task time [s] (hollow: incomplete, at the time limit)")
    ax.set_ylabel("min distance to avoided parts [m]")
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


STUDY = Study(
    "controllers",
    SIZES,
    jobs,
    analyse,
    options=(
        seeds_option(3, "episode seeds per controller and system"),
        time_limit_option(),
    ),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("controllers"))
