"""Safety (paper Figs. safe_collab and small_dist): distances to the worker over time.

Four workers, each a shipped scenario preset: the conservative, upright worker
(`safety_upright`), the worker who leans in (`safety_lean`), the worker who touches toward
the robot with the free hand (`safety_touch`) and the worker who starts early while the robot
still moves (`safety_early`); each with SSA and with robust SSA, proactive system.

For every episode: the minimum distance to the avoided body parts and to the contact-allowed
ones (the right forearm and hand), contacts with each, the filter's activity and the task time.
Plots, as in the paper: the minimum distance to the avoided parts over time with d_min, the
ticks where the filter acted shaded, the distance to the allowed parts dashed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    markdown_table,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job, Profile
from proact.experiments.study import Sizes, Study, seeds_option, time_limit_option
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "CASES",
    "CONTROLLERS",
    "STUDY",
    "Case",
    "SafetyDesign",
    "SafetyRow",
    "analyse",
    "jobs",
    "plot_profile",
]

CASES: tuple[str, ...] = ("safety_upright", "safety_lean", "safety_touch", "safety_early")
CONTROLLERS: tuple[str, ...] = ("ssa", "robust_ssa")


@dataclass(frozen=True)
class SafetyDesign:
    """Sizes of the study: episode seeds and controllers per case."""

    seeds: tuple[int, ...]
    controllers: tuple[str, ...]
    blocks: tuple[int, ...] | None  # None: the scenario's
    time_limit: float | None  # [s] None: the scenario's
    quick: bool = False


SIZES = Sizes(
    full=SafetyDesign((0, 1), CONTROLLERS, None, None),
    quick=SafetyDesign((0,), ("ssa",), (1,), 25.0, quick=True),
)


@dataclass(frozen=True)
class Case:
    """The tags of an episode: the worker case (a preset) and the controller."""

    case: str  # one of CASES
    ctrl: str  # one of CONTROLLERS


@dataclass(frozen=True)
class SafetyRow:
    """One episode's distances [m], contacts and filter activity."""

    case: str
    controller: str
    seed: int
    completed: bool
    task_time: float  # [s]
    min_distance_avoided: float
    min_distance_allowed: float
    contacts_avoided: int
    contacts_allowed: int
    filter_active_fraction: float
    filter_modified_fraction: float
    filter_activations: int
    infeasible_ticks: int


def jobs(d: SafetyDesign) -> list[Job[Case]]:
    out = []
    for case in CASES:
        base = Scenario.preset(case)
        for ctrl in d.controllers:
            upd: dict[str, Any] = {
                "safety": {"controller": ctrl},
                "name": f"{case}-{ctrl}",
            }
            if d.blocks is not None:
                upd["blocks"] = list(d.blocks)
            if d.time_limit is not None:
                upd["time_limit"] = d.time_limit
            sc = vary(base, upd)
            for seed in d.seeds:
                out.append(Job(sc, seed, tags=Case(case, ctrl), keep_profile=True))
    return out


def plot_profile(profile: Profile, title: str, path: Path) -> None:
    """Distance to the avoided parts over time with d_min; filter activity shaded."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.5, 3.0))
    ax = fig.subplots()
    _draw(ax, profile, title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _draw(ax: Any, p: Profile, title: str) -> None:
    t = p.t
    ax.plot(t, p.d_avoided, color="#d62728", lw=1.2, label="min distance, avoided parts")
    if np.isfinite(p.d_allowed).any():
        ax.plot(t, p.d_allowed, color="#2ca02c", lw=1.0, ls="--", label="allowed parts")
    ax.axhline(p.d_min, color="k", ls=":", lw=1.0, label=f"d_min = {p.d_min:.2f} m")
    ax.axhline(0.0, color="k", lw=0.5)
    top = float(np.nanmax(p.d_avoided)) if np.isfinite(p.d_avoided).any() else 1.0
    ax.fill_between(
        t,
        0,
        min(top, 1.5),
        where=p.filter_modified,
        color="#1f77b4",
        alpha=0.18,
        step="post",
        label="filter changed the command",
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance [m]")
    ax.set_ylim(-0.05, min(top, 1.5) + 0.05)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def _row(r: EpisodeResult[Case]) -> SafetyRow:
    rec = r.record
    return SafetyRow(
        case=r.tags.case,
        controller=r.tags.ctrl,
        seed=rec.seed,
        completed=rec.completed,
        task_time=rec.task_time,
        min_distance_avoided=rec.min_distance_avoided,
        min_distance_allowed=rec.min_distance_allowed,
        contacts_avoided=rec.contacts_avoided,
        contacts_allowed=rec.contacts_allowed,
        filter_active_fraction=rec.filter_active_fraction,
        filter_modified_fraction=rec.filter_modified_fraction,
        filter_activations=rec.filter_activations,
        infeasible_ticks=rec.filter_infeasible_ticks,
    )


def analyse(results: list[EpisodeResult[Case]], d: SafetyDesign, out: Path) -> dict[str, Any]:
    """Write the table, the profile plots and the summary; return the summary doc."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [_row(r) for r in results]
    write_csv(out / "safety.csv", rows)
    # One figure per case x controller (first seed), and the paper-style overview.
    first: dict[tuple[str, str], EpisodeResult[Case]] = {}
    for r in results:
        first.setdefault((r.tags.case, r.tags.ctrl), r)
    for (case, ctrl), r in first.items():
        if r.profile is not None:
            plot_profile(
                r.profile, f"{case}, {ctrl}, seed {r.record.seed}", out / f"{case}-{ctrl}.png"
            )
    _overview(first, out / "safety_overview.png")
    doc = study_doc(
        "safety",
        d.quick,
        rows=rows,
        contacts_avoided=sum(int(x.contacts_avoided) for x in rows),
    )
    write_json(out / "summary.json", doc)
    header = [
        "case",
        "controller",
        "seed",
        "done",
        "task [s]",
        "min d avoided [m]",
        "min d allowed [m]",
        "contacts avoided",
        "contacts allowed",
        "filter changed u",
    ]
    body = [
        [
            x.case,
            x.controller,
            x.seed,
            x.completed,
            x.task_time,
            x.min_distance_avoided,
            x.min_distance_allowed,
            x.contacts_avoided,
            x.contacts_allowed,
            f"{100 * x.filter_modified_fraction:.1f}%",
        ]
        for x in rows
    ]
    md = [
        f"# Safety study ({'quick' if d.quick else 'full'}), {doc['when']}",
        "",
        markdown_table(header, body, digits=3),
        "",
        f"contacts with avoided parts (all episodes): {doc['contacts_avoided']}",
    ]
    write_summary(out, md)
    return doc


def _overview(first: dict[tuple[str, str], EpisodeResult[Case]], path: Path) -> None:
    from matplotlib.figure import Figure

    cases = [c for c in CASES if any(k[0] == c for k in first)]
    ctrls = [c for c in CONTROLLERS if any(k[1] == c for k in first)]
    if not cases or not ctrls:
        return
    fig = Figure(figsize=(6.5 * len(ctrls), 2.6 * len(cases)))
    axes = fig.subplots(len(cases), len(ctrls), squeeze=False)
    for i, case in enumerate(cases):
        for j, ctrl in enumerate(ctrls):
            r = first.get((case, ctrl))
            if r is not None and r.profile is not None:
                _draw(axes[i][j], r.profile, f"{case}, {ctrl}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


STUDY = Study(
    "safety",
    SIZES,
    jobs,
    analyse,
    options=(
        seeds_option(2, "episode seeds 0..N-1 per case and controller"),
        time_limit_option(),
    ),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("safety"))
