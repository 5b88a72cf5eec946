"""Robustness (paper Fig. robust_collab): preferences, layouts and different workers.

Three groups of episodes, each under the proactive and the baseline system:

- `preferences`: the default worker with different surface orders;
- `layouts`: the default worker on random block layouts (layout seeds);
- `workers`: different workers of the population (default layout).

Per group and system: the completion rate and the task time (mean, std, min, max, 95% CI),
and the proactive/baseline ratio of the mean task times; a strip plot of all episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    describe,
    fmt,
    markdown_table,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.experiments.study import Sizes, Study
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "GROUPS",
    "STUDY",
    "SURFACE_ORDERS",
    "RobustnessDesign",
    "RobustnessRow",
    "Variant",
    "analyse",
    "jobs",
    "summary_rows",
]

GROUPS: tuple[str, ...] = ("preferences", "layouts", "workers")
SYSTEMS: tuple[str, ...] = ("baseline", "proactive")
SURFACE_ORDERS: tuple[tuple[int, ...], ...] = (
    (1, 2, 3, 4),
    (4, 3, 2, 1),
    (2, 4, 1, 3),
    (3, 1, 4, 2),
    (1, 3, 2, 4),
    (4, 2, 3, 1),
)


@dataclass(frozen=True)
class RobustnessDesign:
    """Sizes of the study: how many surface orders, layouts and workers."""

    orders: int  # the first of SURFACE_ORDERS
    layouts: int
    workers: int
    blocks: tuple[int, ...] | None  # None: the scenario's
    time_limit: float | None  # [s] None: the scenario's
    quick: bool = False


SIZES = Sizes(
    full=RobustnessDesign(4, 6, 8, None, None),
    quick=RobustnessDesign(1, 1, 1, (1,), 25.0, quick=True),
)


@dataclass(frozen=True)
class Variant:
    """The tags of an episode: its group and the variant within it."""

    group: str  # one of GROUPS
    variant: str  # e.g. "4321", "layout 2", "worker 5"


@dataclass(frozen=True)
class RobustnessRow:
    """One (group, system) row: completion and task time statistics [s]."""

    group: str
    system: str
    episodes: int
    completed: int
    completion_rate: float
    task_time_n: int
    task_time_mean: float
    task_time_std: float
    task_time_min: float
    task_time_max: float
    task_time_ci95_lo: float
    task_time_ci95_hi: float
    ratio_to_baseline: float  # mean task time / the baseline's (NaN: no baseline)


def jobs(d: RobustnessDesign) -> list[Job[Variant]]:
    base = Scenario.preset("robustness")
    default: dict[str, Any] = {"model": "default"}
    variants: list[tuple[str, str, dict[str, Any]]] = []
    for order in SURFACE_ORDERS[: d.orders]:
        worker = {**default, "params": {"surface_order": tuple(order)}}
        variants.append(
            ("preferences", "".join(map(str, order)), {"worker": worker, "layout": {"seed": None}})
        )
    for k in range(d.layouts):
        variants.append(
            ("layouts", f"layout {k}", {"worker": default, "layout": {"seed": 2000 + k}})
        )
    for i in range(d.workers):
        worker = {"model": "population", "index": i}
        variants.append(("workers", f"worker {i}", {"worker": worker, "layout": {"seed": None}}))
    out = []
    for n, (group, label, changes) in enumerate(variants):
        for system in SYSTEMS:
            upd = {**changes, "system": system, "name": f"robustness-{group}"}
            if d.blocks is not None:
                upd["blocks"] = list(d.blocks)
            if d.time_limit is not None:
                upd["time_limit"] = d.time_limit
            out.append(Job(vary(base, upd), 3000 + n, tags=Variant(group, label)))
    return out


def _cell(
    results: list[EpisodeResult[Variant]], group: str, system: str
) -> list[EpisodeResult[Variant]]:
    return [r for r in results if r.tags.group == group and r.record.system == system]


def summary_rows(results: list[EpisodeResult[Variant]]) -> list[RobustnessRow]:
    """One row per (group, system) in `GROUPS` x `SYSTEMS` order, non-empty cells only."""
    rows = []
    for group in GROUPS:
        cells = {s: sel for s in SYSTEMS if (sel := _cell(results, group, s))}
        stats = {s: describe([r.record.task_time for r in sel]) for s, sel in cells.items()}
        base = stats["baseline"].mean if "baseline" in stats else None
        for system, sel in cells.items():
            st = stats[system]
            completed = sum(bool(r.record.completed) for r in sel)
            ratio = st.mean / base if base else float("nan")
            rows.append(
                RobustnessRow(
                    group,
                    system,
                    episodes=len(sel),
                    completed=completed,
                    completion_rate=completed / len(sel),
                    task_time_n=st.n,
                    task_time_mean=st.mean,
                    task_time_std=st.std,
                    task_time_min=st.min,
                    task_time_max=st.max,
                    task_time_ci95_lo=st.ci_lo,
                    task_time_ci95_hi=st.ci_hi,
                    ratio_to_baseline=ratio,
                )
            )
    return rows


def analyse(
    results: list[EpisodeResult[Variant]], d: RobustnessDesign, out: Path
) -> dict[str, Any]:
    """Write the episodes, the table, the plot and the summary; return the summary doc."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.row() for r in results])
    rows = summary_rows(results)
    write_csv(out / "robustness.csv", rows)
    _plot(results, out / "robustness.png")
    doc = study_doc(
        "robustness",
        d.quick,
        rows=rows,
        contacts_avoided=sum(int(r.record.contacts_avoided) for r in results),
    )
    write_json(out / "summary.json", doc)
    header = [
        "group",
        "system",
        "completed",
        "task time mean ± std [s]",
        "min",
        "max",
        "95% CI",
        "vs baseline",
    ]
    body = [
        [
            r.group,
            r.system,
            f"{r.completed}/{r.episodes}",
            f"{fmt(r.task_time_mean, 1)} ± {fmt(r.task_time_std, 1)}",
            r.task_time_min,
            r.task_time_max,
            f"[{fmt(r.task_time_ci95_lo, 1)}, {fmt(r.task_time_ci95_hi, 1)}]",
            fmt(r.ratio_to_baseline, 3),
        ]
        for r in rows
    ]
    md = [
        f"# Robustness ({'quick' if d.quick else 'full'}), {doc['when']}",
        "",
        markdown_table(header, body, digits=1),
        "",
        f"contacts with avoided parts (all episodes): {doc['contacts_avoided']}",
    ]
    write_summary(out, md)
    return doc


def _plot(results: list[EpisodeResult[Variant]], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.6))
    ax = fig.subplots()
    colors = {"baseline": "#888888", "proactive": "#1f77b4"}
    for gi, group in enumerate(GROUPS):
        for si, system in enumerate(SYSTEMS):
            sel = [r.record for r in _cell(results, group, system)]
            if not sel:
                continue
            x0 = gi + (si - 0.5) * 0.3
            tt = np.array([x.task_time if x.completed else x.duration for x in sel])
            done = np.array([bool(x.completed) for x in sel])
            xs = x0 + np.linspace(-0.06, 0.06, len(sel))
            ax.scatter(
                xs[done], tt[done], color=colors[system], s=18, label=system if gi == 0 else None
            )
            ax.scatter(xs[~done], tt[~done], facecolors="none", edgecolors=colors[system], s=18)
            if done.any():
                ax.hlines(
                    tt[done].mean(),
                    x0 - 0.1,
                    x0 + 0.1,
                    color=colors[system],
                    lw=2,
                    label=f"{system}: mean of completed" if gi == 0 else "_nolegend_",
                )
    ax.set_xticks(range(len(GROUPS)), list(GROUPS))
    ax.set_ylabel("task time [s] (hollow: incomplete)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


STUDY = Study("robustness", SIZES, jobs, analyse)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("robustness"))
