"""proact.report: plots (PNG), the episode animation and the HTML report of a run."""

from proact.report.animation import animation_frames, animation_html
from proact.report.html import build_report, summary_rows
from proact.report.plots import plot_distance, plot_intention, plot_task_graph, plot_timeline

__all__ = [
    "animation_frames",
    "animation_html",
    "build_report",
    "plot_distance",
    "plot_intention",
    "plot_task_graph",
    "plot_timeline",
    "summary_rows",
]
