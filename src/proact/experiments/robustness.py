"""Robustness (paper Fig. robust_collab): preferences, layouts and different workers.

Three groups of episodes, each under the proactive and the baseline system:

- `preferences`: the default worker with different surface orders;
- `layouts`: the default worker on random block layouts (layout seeds);
- `workers`: different workers of the population (default layout).

Per group and system: the completion rate and the task time (mean, std, min, max, 95% CI),
and the proactive/baseline ratio of the mean task times; a strip plot of all episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    StudyOptions,
    describe,
    fixed_study_main,
    fmt,
    markdown_table,
    run_logged,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = ["GROUPS", "SURFACE_ORDERS", "analyse", "jobs", "run"]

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
class _Design:
    orders: int
    layouts: int
    workers: int
    blocks: tuple[int, ...] | None
    time_limit: float | None


def _design(quick: bool) -> _Design:
    if quick:
        return _Design(1, 1, 1, (1,), 25.0)
    return _Design(4, 6, 8, None, None)


def jobs(quick: bool) -> list[Job]:
    d = _design(quick)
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
            out.append(Job(vary(base, upd), 3000 + n, tags={"group": group, "variant": label}))
    return out


def summary_rows(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    rows = []
    for group in GROUPS:
        means: dict[str, float] = {}
        for system in SYSTEMS:
            sel = [
                r.record
                for r in results
                if r.record["group"] == group and r.record["system"] == system
            ]
            if not sel:
                continue
            st = describe([x["task_time"] for x in sel])
            means[system] = st.mean
            row: dict[str, Any] = {"group": group, "system": system, "episodes": len(sel)}
            row["completed"] = sum(bool(x["completed"]) for x in sel)
            row["completion_rate"] = row["completed"] / len(sel)
            row.update({f"task_time_{k}": v for k, v in st.row().items() if k != "n_missing"})
            rows.append(row)
        for row in rows:
            if row["group"] == group and "baseline" in means:
                row["ratio_to_baseline"] = (
                    row["task_time_mean"] / means["baseline"] if means["baseline"] else float("nan")
                )
    return rows


def analyse(results: list[EpisodeResult], out: Path, *, quick: bool = False) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.record for r in results])
    rows = summary_rows(results)
    write_csv(out / "robustness.csv", rows)
    _plot(results, out / "robustness.png")
    doc = study_doc(
        "robustness",
        results,
        quick,
        rows=rows,
        contacts_avoided=sum(int(r.record["contacts_avoided"]) for r in results),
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
            r["group"],
            r["system"],
            f"{r['completed']}/{r['episodes']}",
            f"{fmt(r['task_time_mean'], 1)} ± {fmt(r['task_time_std'], 1)}",
            r["task_time_min"],
            r["task_time_max"],
            f"[{fmt(r['task_time_ci95_lo'], 1)}, {fmt(r['task_time_ci95_hi'], 1)}]",
            fmt(r.get("ratio_to_baseline", float("nan")), 3),
        ]
        for r in rows
    ]
    md = [
        f"# Robustness ({'quick' if quick else 'full'}), {doc['when']}",
        "",
        markdown_table(header, body, digits=1),
        "",
        f"contacts with avoided parts (all episodes): {doc['contacts_avoided']}",
    ]
    write_summary(out, md, doc["standins"])
    return doc


def _plot(results: list[EpisodeResult], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 3.6))
    ax = fig.subplots()
    colors = {"baseline": "#888888", "proactive": "#1f77b4"}
    for gi, group in enumerate(GROUPS):
        for si, system in enumerate(SYSTEMS):
            sel = [
                r.record
                for r in results
                if r.record["group"] == group and r.record["system"] == system
            ]
            if not sel:
                continue
            x0 = gi + (si - 0.5) * 0.3
            tt = np.array([x["task_time"] if x["completed"] else x["duration"] for x in sel])
            done = np.array([bool(x["completed"]) for x in sel])
            xs = x0 + np.linspace(-0.06, 0.06, len(sel))
            ax.scatter(
                xs[done], tt[done], color=colors[system], s=18, label=system if gi == 0 else None
            )
            ax.scatter(xs[~done], tt[~done], facecolors="none", edgecolors=colors[system], s=18)
            if done.any():
                ax.hlines(tt[done].mean(), x0 - 0.1, x0 + 0.1, color=colors[system], lw=2)
    ax.set_xticks(range(len(GROUPS)), list(GROUPS))
    ax.set_ylabel("task time [s] (hollow: incomplete)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run(opts: StudyOptions) -> Path:
    out = opts.folder()
    results = run_logged(jobs(opts.quick), opts, "robustness")
    analyse(results, out, quick=opts.quick)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m proact.experiments.robustness [--out DIR] [--quick] [--jobs N] [--dask ADDR]`."""
    return fixed_study_main("robustness", argv, run)


if __name__ == "__main__":
    raise SystemExit(main())
