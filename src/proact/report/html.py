"""The HTML report of an episode: summary table, plots and the animation, in one folder.

`build_report(log, folder)` writes `folder/index.html`, the PNG plots next to it and (unless
the log is already there) the log itself, so that `proact report folder` can rebuild it.
The page has no external resources (no CDN, no network).
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

from proact.report.animation import animation_frames, animation_html
from proact.report.plots import plot_distance, plot_intention, plot_task_graph, plot_timeline
from proact.sim import metrics
from proact.sim.episode import EpisodeLog

__all__ = ["SUMMARY_LABELS", "build_report", "summary_rows"]

SUMMARY_LABELS: dict[str, str] = {
    "completed": "completed",
    "task_time": "task time [s]",
    "surface_time_mean": "mean surface time [s]",
    "block_time_mean": "mean block time [s]",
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


_CSS = """
body { font-family: sans-serif; margin: 1.5em; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em 0; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: left; font-size: 14px; }
img { max-width: 100%; border: 1px solid #eee; margin-bottom: 1em; }
.note { color: #666; font-size: 13px; }
"""


def build_report(log: EpisodeLog, folder: str | Path, *, title: str | None = None) -> Path:
    """Write the report of `log` into `folder`; returns the path of `index.html`."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "episode.npz").is_file():
        log.save(folder)
    images = {
        "Task timeline": plot_timeline(log, folder / "timeline.png").name,
        "Distance profile": plot_distance(log, folder / "distance.png").name,
        "Intention": plot_intention(log, folder / "intention.png").name,
        "Task graph": plot_task_graph(log, folder / "task_graph.png").name,
    }
    meta = log.meta
    name = title or f"proact episode: {meta['scenario'].get('name', 'scenario')}"
    rows = "".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in summary_rows(log)
    )
    info = [
        ("system", meta["system"]),
        ("safety controller", meta["controller"]),
        ("seed", str(meta["seed"])),
        ("simulated time [s]", f"{log.duration:.2f}"),
        ("task blocks", ", ".join(str(b) for b in meta["task_blocks"])),
    ]
    info_rows = "".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in info
    )
    figs = "".join(
        f'<h2>{html.escape(cap)}</h2><img src="{html.escape(src)}" alt="{html.escape(cap)}">'
        for cap, src in images.items()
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
<table>{info_rows}</table>
<h2>Summary</h2>
<table id="summary">{rows}</table>
<p class="note">Block times [s] (from the previous insertion): {html.escape(bt)}<br>
Surface times [s] (from the previous surface's end): {html.escape(stt)}</p>
<h2>Animation</h2>
<p class="note">Robot links grey, container brown, worker: red = avoided parts,
green = contact allowed. Left: top view (robot at the top, worker below); right: side view.</p>
{animation_html(animation_frames(log))}
{figs}
</body></html>
"""
    index = folder / "index.html"
    index.write_text(page, encoding="utf-8")
    return index
