"""The HTML report of an episode: provenance, summary, 3-D view and plots, in one folder.

`build_report(log, folder, compare=...)` writes `folder/index.html`, the PNG plots next to it
and (unless the log is already there) the log itself, so that `proact report folder` can
rebuild it. `compare` maps a name ("baseline", "oracle") to the same seed's episode run by
another system: their metrics stand in columns beside this episode's, and the time bars and
the progress plot show them side by side; each is saved in `folder/<name>/` so a rebuild finds
it again (`load_comparisons`). The page has no external resources (no CDN, no network).
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import proact
from proact.provenance import git_commit
from proact.report.animation import animation_frames, animation_html
from proact.report.plots import (
    plot_distance,
    plot_estimate,
    plot_intention,
    plot_joints,
    plot_progress,
    plot_safety,
    plot_task_graph,
    plot_time_bars,
    plot_timeline,
)
from proact.report.style import ALLOWED_COLOR, AVOIDED_COLOR, SURFACE_COLORS
from proact.sim import metrics
from proact.sim.episode import EpisodeLog

__all__ = [
    "COMPARE_SYSTEMS",
    "SUMMARY_LABELS",
    "build_report",
    "git_commit",
    "load_comparisons",
    "planner_rows",
    "provenance",
    "summary_rows",
]

COMPARE_SYSTEMS: tuple[str, ...] = ("proactive", "baseline", "oracle")  # subfolders a rebuild reads

SUMMARY_LABELS: dict[str, str] = {
    "completed": "completed",
    "task_time": "task time [s]",
    "surface_time_mean": "mean surface time [s]",
    "block_time_mean": "mean block time, between insertions [s]",
    "first_block_time_mean": "mean first-block time of a surface (the paper's block time) [s]",
    "robot_idle_time": "robot idle [s]",
    "worker_wait_time": "worker waiting [s]",
    "min_distance_avoided": "min distance, avoided parts [m]",
    "min_distance_allowed": "min distance, allowed parts [m]",
    "contacts_avoided": "contacts with avoided parts",
    "contacts_allowed": "contacts with allowed parts",
    "filter_active_fraction": "filter active (fraction of ticks)",
    "filter_activations": "filter activations",
    "filter_infeasible_ticks": "filter infeasible ticks",
    "prediction_accuracy": "prediction accuracy (all ticks)",
    "prediction_accuracy_reach": "prediction accuracy (reaches)",
    "lead_time_mean": "mean lead time [s]",
    "alerts_raised": "alerts raised",
    "alerts_missed": "alerts missed",
}


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "inf"
        return f"{v:.3f}"
    return str(v)


def summary_rows(log: EpisodeLog) -> list[tuple[str, str]]:
    """(label, formatted value) rows of the episode's main metrics."""
    s = metrics.summarize(log)
    return [(label, _fmt(s[key])) for key, label in SUMMARY_LABELS.items()]


def provenance(log: EpisodeLog) -> list[tuple[str, str]]:
    """(label, value) rows saying what produced the episode and this page."""
    meta = log.meta
    return [
        ("scenario", str(meta["scenario"].get("name", "-"))),
        ("system", str(meta["system"])),
        ("safety controller", str(meta["controller"])),
        ("seed", str(meta["seed"])),
        ("simulated time [s]", f"{log.duration:.2f} ({meta.get('end_reason', '-')})"),
        ("task blocks", ", ".join(str(b) for b in meta["task_blocks"])),
        ("proact version", proact.__version__),
        ("proact commit (writing this page)", git_commit()),
        ("report written (UTC)", time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())),
    ]


def load_comparisons(folder: str | Path) -> dict[str, EpisodeLog]:
    """The comparison episodes saved beside a report: `folder/<system>/episode.npz` for the
    systems in `COMPARE_SYSTEMS` that are there (a broken one raises `LogError`)."""
    folder = Path(folder)
    return {
        name: EpisodeLog.load(folder / name)
        for name in COMPARE_SYSTEMS
        if (folder / name / "episode.npz").is_file()
    }


_CSS = """
body { font-family: sans-serif; margin: 1.5em; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em 0; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: left; font-size: 14px; }
td.num { text-align: right; }
img { max-width: 100%; border: 1px solid #eee; margin-bottom: 1em; }
.note { color: #555; font-size: 13px; }
.mono { font-family: monospace; font-size: 13px; margin: 4px 0; }
.controls { margin: 4px 0; }
.legend span.sw { display: inline-block; width: 14px; height: 14px; vertical-align: middle;
  border: 1px solid #333; margin: 0 4px 0 12px; }
pre { background: #f6f6f6; padding: 8px; font-size: 12px; max-height: 28em; overflow: auto; }
"""


def _legend() -> str:
    items = [(c, f"surface {j + 1}") for j, c in enumerate(SURFACE_COLORS)]
    items += [
        (AVOIDED_COLOR, "worker: avoided part"),
        (ALLOWED_COLOR, "worker: contact allowed"),
        ("#f4c7c7", "d_min shell (robot surface must stay outside)"),
        ("#696c7d", "robot link"),
        ("#a08060", "container end faces"),
    ]
    return (
        '<p class="legend note">'
        + "".join(
            f'<span class="sw" style="background:{c}"></span>{html.escape(label)}'
            for c, label in items
        )
        + " &nbsp; black dots: holes; small squares: blocks on the table (surface colour)</p>"
    )


def _rows(rows: list[tuple[str, str]]) -> str:
    return "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)


def _summary_table(logs: Mapping[str, EpisodeLog]) -> str:
    return _columns_table("summary", {n: summary_rows(lg) for n, lg in logs.items()})


def planner_rows(log: EpisodeLog) -> list[tuple[str, str]]:
    """(label, value) rows of the planner's statistics (meta "planner", timing
    "planner_solve_times"); "-" where the log has none (a planner without statistics)."""
    p = log.meta.get("planner", {"kind": "none"})
    if p.get("kind") != "cfs":
        return [(label, "-") for label in PLANNER_LABELS]
    it = np.asarray(p["iterations"], dtype=np.float64)
    times = 1e3 * np.asarray(log.timing.get("planner_solve_times", []), dtype=np.float64)

    def stat(x: np.ndarray) -> str:
        return f"{np.median(x):.1f} / {np.max(x):.1f}" if x.size else "-"

    def counts(d: dict[str, int]) -> str:
        return ", ".join(f"{k} {v}" for k, v in d.items()) or "-"

    values = [
        str(p["requests"]),
        str(p["plans"]),
        str(p["failures"]),
        str(p["infeasible_goals"]),
        counts(p["statuses"]),
        stat(it),
        stat(times),
        counts(p["triggers"]),
    ]
    return list(zip(PLANNER_LABELS, values, strict=True))


PLANNER_LABELS: tuple[str, ...] = (
    "plan requests",
    "plans adopted",
    "failed plans",
    "infeasible goals",
    "solves by status",
    "CFS iterations per solve (median / max)",
    "solve time [ms] (median / max; wall clock, this machine)",
    "replanning triggers",
)


def _columns_table(table_id: str, columns: Mapping[str, list[tuple[str, str]]]) -> str:
    names = list(columns)
    labels = [label for label, _ in columns[names[0]]]
    cols = {n: dict(rows) for n, rows in columns.items()}
    head = "".join(f"<th>{html.escape(n)}</th>" for n in names)
    body = "".join(
        f"<tr><th>{html.escape(label)}</th>"
        + "".join(f'<td class="num">{html.escape(cols[n][label])}</td>' for n in names)
        + "</tr>"
        for label in labels
    )
    return f'<table id="{table_id}"><tr><th>metric</th>{head}</tr>{body}</table>'


def build_report(
    log: EpisodeLog,
    folder: str | Path,
    *,
    title: str | None = None,
    compare: Mapping[str, EpisodeLog] | None = None,
) -> Path:
    """Write the report of `log` into `folder`; returns the path of `index.html`.

    `compare`: name -> the same seed's episode run by another system (see the module
    docstring); each is saved in `folder/<name>/` unless already there.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "episode.npz").is_file():
        log.save(folder)
    compare = dict(compare or {})
    for name, other in compare.items():
        if not (folder / name / "episode.npz").is_file():
            other.save(folder / name)
    logs: dict[str, EpisodeLog] = {f"{log.meta['system']} (this episode)": log}
    logs.update({name: other for name, other in compare.items()})
    images: list[tuple[str, str, str]] = [
        (
            "Safety filter",
            plot_safety(log, folder / "safety.png").name,
            "The safety index phi (the filter keeps phi <= 0 on the next tick once it is near "
            "or past 0), the nominal PD command against the filtered one, and the filter's "
            "status per tick. Orange: ticks where the filter changed the command.",
        ),
        (
            "Distance profile",
            plot_distance(log, folder / "distance.png").name,
            "Smallest surface-to-surface distance between the robot and the worker's avoided "
            "(blue) and contact-allowed (green) parts, from the true keypoints.",
        ),
        (
            "Perception estimate against the truth",
            plot_estimate(log, folder / "estimate.png").name,
            "The human estimate the safety filter acted on (predicted to the time the "
            "command applies) against the true body, with the bound it stated.",
        ),
        (
            "Joints against their limits",
            plot_joints(log, folder / "joints.png").name,
            "Logged joint positions and velocities of the Gen3 with the container.",
        ),
        (
            "Intention",
            plot_intention(log, folder / "intention.png").name,
            "The classifier's 13 class probabilities as the system held them; a block's "
            "colour is its surface's.",
        ),
        ("Task timeline", plot_timeline(log, folder / "timeline.png").name, ""),
        (
            "Time per surface and per block",
            plot_time_bars(logs, folder / "time_bars.png").name,
            "The same seed, system by system (hatch)." if compare else "",
        ),
    ]
    if compare:
        images.append(
            (
                "Task progress, system by system",
                plot_progress(logs, folder / "progress.png").name,
                "",
            )
        )
    images.append(("Task graph", plot_task_graph(log, folder / "task_graph.png").name, ""))
    meta = log.meta
    name = title or f"proact episode: {meta['scenario'].get('name', 'scenario')}"
    scenario_yaml = yaml.safe_dump(meta["scenario"], sort_keys=False, default_flow_style=None)
    figs = "".join(
        f"<h2>{html.escape(cap)}</h2>"
        + (f'<p class="note">{html.escape(note)}</p>' if note else "")
        + f'<img src="{html.escape(src)}" alt="{html.escape(cap)}">'
        for cap, src, note in images
    )
    block_times = metrics.block_times(log)
    bt = ", ".join(f"{b}: {v:.2f}" for b, v in block_times.items()) or "-"
    surface_times = metrics.surface_times(log)
    stt = ", ".join(f"{s}: {v:.2f}" for s, v in surface_times.items()) or "-"
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(name)}</title>
<style>{_CSS}</style>
<script>
window.addEventListener("error", function (e) {{
  document.documentElement.setAttribute("data-script-error", String(e.message));
}});
</script></head>
<body>
<h1>{html.escape(name)}</h1>
<table id="provenance">{_rows(provenance(log))}</table>
<details><summary>scenario (YAML, as run; <code>proact demo --scenario FILE</code> runs it
again with the seed above)</summary><pre id="scenario-yaml">{html.escape(scenario_yaml)}</pre>
</details>
<h2>Summary</h2>
{_summary_table(logs)}
<p class="note">Block times [s] (from the previous insertion): {html.escape(bt)}<br>
Surface times [s] (from the previous surface's end): {html.escape(stt)}</p>
<h2>Planner</h2>
{_columns_table("planner", {n: planner_rows(lg) for n, lg in logs.items()})}
<h2>The episode in 3-D</h2>
{_legend()}
{animation_html(animation_frames(log))}
{figs}
</body></html>
"""
    index = folder / "index.html"
    index.write_text(page, encoding="utf-8")
    return index
