"""Plots of one episode (PNG, matplotlib's Agg backend): pure functions of an `EpisodeLog`.

- `plot_timeline`: the worker's phases, the robot's goal and shown surface, insertions, alerts.
- `plot_distance`: the minimum distance to the avoided (and allowed) parts over time, with the
  d_min line and the safety filter's activity shaded (as the paper's Fig. small_dist).
- `plot_intention`: the intention probabilities over time, with the true intention.
- `plot_task_graph`: the task's state graph with the path taken (`proact.task.render_task_graph`).

Figures are `matplotlib.figure.Figure` objects saved with `fig.savefig` (no pyplot: no global
figure state, no window, PNG through the Agg renderer whatever the configured backend).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from proact.sim import metrics
from proact.sim.episode import EpisodeLog
from proact.task import container_task, render_task_graph

__all__ = ["plot_distance", "plot_intention", "plot_task_graph", "plot_timeline"]

_SURFACE_COLORS = ("#4477aa", "#ee6677", "#228833", "#ccbb44")


def _spans(mask: np.ndarray, t: np.ndarray, dt: float) -> list[tuple[float, float]]:
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(t[a]), float(t[b - 1]) + dt) for a, b in zip(starts, stops, strict=True)]


def plot_timeline(log: EpisodeLog, out: str | Path) -> Path:
    """Task timeline: worker phases, robot goal and facing surface, insertions, alerts."""
    t, dt = log["t"], float(log.meta["control_dt"])
    phases = list(log.meta["phases"])
    fig = Figure(figsize=(10, 3.2))
    ax = fig.subplots()
    cmap = colormaps["tab10"]
    for i, name in enumerate(phases):
        for a, b in _spans(log["phase"] == i, t, dt):
            ax.broken_barh([(a, b - a)], (2.6, 0.8), color=cmap(i % 10))
        ax.bar(0, 0, color=cmap(i % 10), label=name)
    for row, key in ((1.4, "goal_surface"), (0.2, "facing_surface")):
        for s in range(1, 5):
            for a, b in _spans(log[key] == s, t, dt):
                ax.broken_barh([(a, b - a)], (row, 0.8), color=_SURFACE_COLORS[s - 1])
    for b, ti in metrics.insert_times(log).items():
        ax.axvline(ti, color="k", lw=0.6, alpha=0.5)
        ax.text(ti, 3.55, str(b), ha="center", va="bottom", fontsize=7)
    for a, b in _spans(log["alert"], t, dt):
        ax.axvspan(a, b, color="red", alpha=0.15)
    ax.set_yticks([0.6, 1.8, 3.0], ["shown", "robot goal", "worker"])
    ax.set_ylim(0, 4.0)
    ax.set_xlim(0, max(float(t[-1]) + dt, dt) if len(t) else 1.0)
    ax.set_xlabel("time [s]")
    ax.set_title(
        "Task timeline (surface colours: 1 blue, 2 red, 3 green, 4 yellow; numbers: inserts)"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    fig.tight_layout()
    return _save(fig, out)


def plot_distance(log: EpisodeLog, out: str | Path) -> Path:
    """Minimum distance profile with d_min and the filter's activity (paper Fig. small_dist)."""
    t, dt = log["t"], float(log.meta["control_dt"])
    avoided = metrics.distance_profile(log)
    d_mins = [log.meta["d_min"][p] for p in log.meta["avoided_parts"]]
    fig = Figure(figsize=(10, 3.2))
    ax = fig.subplots()
    ax.plot(t, avoided, color="C0", lw=1.4, label="avoided parts")
    if log.meta["allowed_parts"]:
        allowed = metrics.distance_profile(log, log.meta["allowed_parts"])
        ax.plot(t, allowed, color="C2", lw=0.9, alpha=0.7, label="contact-allowed parts")
    if d_mins:
        ax.axhline(min(d_mins), color="red", ls=":", lw=1.5, label=f"d_min = {min(d_mins):.2f} m")
    idle = list(log.meta["filter_statuses"]).index("idle")
    first = True
    for a, b in _spans(log["filter_status"] != idle, t, dt):
        ax.axvspan(a, b, color="orange", alpha=0.25, lw=0, label="filter active" if first else None)
        first = False
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("min distance [m]")
    ax.set_title("Minimum robot-human distance")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def plot_intention(log: EpisodeLog, out: str | Path) -> Path:
    """Intention probabilities over time: one line per class, the true class as a band."""
    t = log["t"]
    probs = log["probs"]
    true = log["true_intention"]
    fig = Figure(figsize=(10, 4))
    ax, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    cmap = colormaps["tab20"]
    for k in range(probs.shape[1]):
        if np.nanmax(probs[:, k]) < 0.05:
            continue
        label = "other" if k == 0 else f"block {k}"
        ax.plot(t, probs[:, k], lw=1.0, color="0.5" if k == 0 else cmap(k % 20), label=label)
    ax.set_ylabel("probability")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("Predicted intention")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax2.step(t, true, where="post", color="k", lw=1.0, label="true")
    ax2.step(t, np.argmax(probs, axis=1), where="post", color="C1", lw=0.8, label="predicted")
    ax2.set_ylabel("class")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    fig.tight_layout()
    return _save(fig, out)


def plot_task_graph(log: EpisodeLog, out: str | Path) -> Path:
    """The container task's state graph with the path the episode took."""
    graph = container_task()
    order = list(metrics.insert_times(log))
    path = graph.run(order)
    return render_task_graph(graph, path, out, title="Task graph and the path taken")


def _save(fig: Figure, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
