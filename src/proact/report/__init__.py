"""proact.report: plots (PNG), the episode's 3-D view, its video and the HTML report of a run."""

from proact.report.animation import animation_frames, animation_html, container_poses
from proact.report.html import (
    COMPARE_SYSTEMS,
    build_report,
    git_commit,
    load_comparisons,
    provenance,
    summary_rows,
)
from proact.report.plots import (
    estimate_error,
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
from proact.report.video import VIDEO_FORMATS, write_video

__all__ = [
    "COMPARE_SYSTEMS",
    "VIDEO_FORMATS",
    "animation_frames",
    "animation_html",
    "build_report",
    "container_poses",
    "estimate_error",
    "git_commit",
    "load_comparisons",
    "plot_distance",
    "plot_estimate",
    "plot_intention",
    "plot_joints",
    "plot_progress",
    "plot_safety",
    "plot_task_graph",
    "plot_time_bars",
    "plot_timeline",
    "provenance",
    "summary_rows",
    "write_video",
]
