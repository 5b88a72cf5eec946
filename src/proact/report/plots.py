"""Plots of one episode (PNG, matplotlib's Agg backend): pure functions of an `EpisodeLog`.

- `plot_timeline`: the worker's phases, the robot's goal and shown surface, insertions, alerts.
- `plot_distance`: the minimum distance to the avoided (and allowed) parts over time, with the
  d_min line and the safety filter's activity shaded (as the paper's Fig. small_dist).
- `plot_safety`: the safety index phi, the nominal against the filtered command, and the
  filter's status over time.
- `plot_joints`: joint positions and velocities against the robot's limits.
- `plot_estimate`: the perception estimate's error against the truth, with its bound, per part.
- `plot_intention`: the 13 intention classes' probabilities over time, with the true intention.
- `plot_task_graph`: the task's state graph with the path taken (`proact.task.render_task_graph`).
- `plot_time_bars`: per-surface and per-block times of one or more episodes (e.g. the same
  seed run by the proactive, baseline and oracle systems).
- `plot_progress`: blocks inserted over time, one line per episode.

Colours come from `proact.report.style` (one colour per surface in every figure). Legends sit
outside the axes so they cover no data. Figures are `matplotlib.figure.Figure` objects saved
with `fig.savefig` (no pyplot: no global figure state, no window).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from proact.container import N_SURFACES, robot_with_container, surface_of_block
from proact.human.body import BodyModel
from proact.report.style import (
    ACTIVE_COLOR,
    SURFACE_COLORS,
    intention_label,
    intention_style,
)
from proact.sim import metrics
from proact.sim.distances import body_segments_batch
from proact.sim.episode import EpisodeLog
from proact.task import container_task, render_task_graph

__all__ = [
    "estimate_error",
    "plot_distance",
    "plot_estimate",
    "plot_intention",
    "plot_joints",
    "plot_progress",
    "plot_safety",
    "plot_task_graph",
    "plot_time_bars",
    "plot_timeline",
]

_HATCHES = ("", "//", "..", "xx", "\\\\")  # one per compared episode, in the given order


def _spans(mask: np.ndarray, t: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """[(start, end)] [s] of the runs of True in `mask` (N,) over ticks `t` (N,) [s]."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(t[a]), float(t[b - 1]) + dt) for a, b in zip(starts, stops, strict=True)]


def _shade_active(ax: Axes, log: EpisodeLog, *, label: bool) -> None:
    """Shade (full height, one artist) the ticks where the safety filter changed the command."""
    t, dt = log["t"], float(log.meta["control_dt"])
    spans = _spans(log["filter_modified"], t, dt)
    if spans:
        ax.broken_barh(
            [(a, b - a) for a, b in spans],
            (0.0, 1.0),
            transform=ax.get_xaxis_transform(),
            color=ACTIVE_COLOR,
            alpha=0.3,
            lw=0,
            label="filter modified u" if label else None,
        )


def _xlim(ax: Axes, log: EpisodeLog) -> None:
    t, dt = log["t"], float(log.meta["control_dt"])
    ax.set_xlim(0, max(float(t[-1]) + dt, dt) if len(t) else 1.0)


def _outside_legend(ax: Axes, **kw: object) -> None:
    """A legend right of the axes (it covers no data)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False, **kw)


def _surface_handles() -> list[Patch]:
    return [Patch(color=c, label=f"surface {j + 1}") for j, c in enumerate(SURFACE_COLORS)]


def plot_timeline(log: EpisodeLog, out: str | Path) -> Path:
    """Task timeline: worker phases, robot goal and facing surface, insertions, alerts."""
    t, dt = log["t"], float(log.meta["control_dt"])
    phases = list(log.meta["phases"])
    fig = Figure(figsize=(10, 3.2))
    ax = fig.subplots()
    cmap = colormaps["Set2"]
    handles: list[Patch | Line2D] = []
    for i, name in enumerate(phases):
        for a, b in _spans(log["phase"] == i, t, dt):
            ax.broken_barh([(a, b - a)], (2.6, 0.8), color=cmap(i % 8))
        handles.append(Patch(color=cmap(i % 8), label=f"worker: {name}"))
    for row, key in ((1.4, "goal_surface"), (0.2, "facing_surface")):
        for s in range(1, N_SURFACES + 1):
            for a, b in _spans(log[key] == s, t, dt):
                ax.broken_barh([(a, b - a)], (row, 0.8), color=SURFACE_COLORS[s - 1])
    for b, ti in metrics.insert_times(log).items():
        ax.axvline(ti, color=SURFACE_COLORS[surface_of_block(b) - 1], lw=1.0)
        ax.text(ti, 3.55, str(b), ha="center", va="bottom", fontsize=7)
    first = True
    for a, b in _spans(log["alert"], t, dt):
        ax.axvspan(a, b, color="red", alpha=0.15, label="alert" if first else None)
        first = False
    handles += _surface_handles()
    handles.append(Line2D([], [], color="k", lw=1.0, label="insertion (block number)"))
    if not first:
        handles.append(Patch(color="red", alpha=0.15, label="alert up"))
    ax.set_yticks([0.6, 1.8, 3.0], ["surface shown", "robot goal", "worker phase"])
    ax.set_ylim(0, 4.0)
    _xlim(ax, log)
    ax.set_xlabel("time [s]")
    ax.set_title("Task timeline")
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False
    )
    fig.tight_layout()
    return _save(fig, out)


def plot_distance(log: EpisodeLog, out: str | Path) -> Path:
    """Minimum distance profile with d_min and the filter's activity (paper Fig. small_dist)."""
    t = log["t"]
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
    _shade_active(ax, log, label=True)
    ax.axhline(0.0, color="k", lw=0.5)
    _xlim(ax, log)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("min distance [m]")
    ax.set_title("Minimum robot-human distance (surface to surface)")
    _outside_legend(ax)
    fig.tight_layout()
    return _save(fig, out)


def plot_safety(log: EpisodeLog, out: str | Path) -> Path:
    """The safety filter over time: phi [m^2] (NaN: no index reported), the nominal command
    against the filtered one (2-norm over the joints [rad/s^2], and their difference), and
    the filter's status per tick."""
    t, dt = log["t"], float(log.meta["control_dt"])
    fig = Figure(figsize=(10, 7))
    ax_phi, ax_u, ax_du, ax_st = fig.subplots(
        4, 1, sharex=True, gridspec_kw={"height_ratios": [3, 3, 2, 1.4]}
    )
    ax_phi.plot(t, log["phi"], color="k", lw=1.0, label="phi (safety index)")
    ax_phi.axhline(0.0, color="red", ls=":", lw=1.2, label="phi = 0 (boundary)")
    _shade_active(ax_phi, log, label=True)
    ax_phi.set_ylabel("phi [m^2]")
    ax_phi.set_title("Safety filter: index, command, status")
    _outside_legend(ax_phi)
    un = np.linalg.norm(log["u_nominal"], axis=1)
    uf = np.linalg.norm(log["u"], axis=1)
    ax_u.plot(t, un, color="C0", lw=1.0, label="nominal |u_nom| (PD)")
    ax_u.plot(t, uf, color="C3", lw=1.0, ls="--", label="filtered |u| (applied)")
    _shade_active(ax_u, log, label=False)
    ax_u.set_ylabel("|u| [rad/s^2]")
    _outside_legend(ax_u)
    du = np.linalg.norm(log["u"] - log["u_nominal"], axis=1)
    ax_du.fill_between(t, 0.0, du, color=ACTIVE_COLOR, step="post", label="|u - u_nom|")
    ax_du.set_ylabel("|u - u_nom|\n[rad/s^2]")
    _outside_legend(ax_du)
    names = list(log.meta["filter_statuses"])
    cmap = colormaps["tab10"]
    handles = []
    for i, name in enumerate(names):
        spans = _spans(log["filter_status"] == i, t, dt)
        if not spans:
            continue
        color = "0.85" if name == "idle" else cmap(i % 10)
        ax_st.broken_barh([(a, b - a) for a, b in spans], (0, 1), color=color)
        handles.append(Patch(color=color, label=f"status: {name}"))
    ax_st.set_yticks([])
    ax_st.set_xlabel("time [s]")
    ax_st.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False
    )
    _xlim(ax_st, log)
    fig.tight_layout()
    return _save(fig, out)


def plot_joints(log: EpisodeLog, out: str | Path) -> Path:
    """Joint positions [rad] and velocities [rad/s] against the robot's limits (Gen3: the
    position limits where a joint has them, +-v_max), the filter's activity shaded."""
    robot = robot_with_container()
    t = log["t"]
    q, dq = log["q"], log["dq"]
    dof = q.shape[1]
    fig = Figure(figsize=(10, 1.35 * dof + 0.8))
    axes = fig.subplots(dof, 2, sharex=True, squeeze=False)
    for j in range(dof):
        ax_q, ax_v = axes[j]
        ax_q.plot(t, q[:, j], color="C0", lw=1.0)
        if np.isfinite(robot.q_min[j]):
            ax_q.axhline(robot.q_min[j], color="red", ls="--", lw=0.9)
            ax_q.axhline(robot.q_max[j], color="red", ls="--", lw=0.9)
        ax_q.set_ylabel(f"q{j + 1} [rad]", fontsize=8)
        ax_v.plot(t, dq[:, j], color="C1", lw=1.0)
        ax_v.axhline(robot.v_max[j], color="red", ls="--", lw=0.9)
        ax_v.axhline(-robot.v_max[j], color="red", ls="--", lw=0.9)
        ax_v.set_ylabel(f"dq{j + 1} [rad/s]", fontsize=8)
        for ax in (ax_q, ax_v):
            _shade_active(ax, log, label=False)
            ax.tick_params(labelsize=7)
    axes[0, 0].set_title("joint positions (red dashed: limits; continuous joints have none)")
    axes[0, 1].set_title("joint velocities (red dashed: +-v_max)")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    _xlim(axes[-1, 0], log)
    fig.legend(
        handles=[
            Line2D([], [], color="red", ls="--", label="limit"),
            Patch(color=ACTIVE_COLOR, alpha=0.3, label="filter modified u"),
        ],
        loc="lower center",
        ncol=2,
        fontsize=8,
        frameon=False,
    )
    # fixed margins: tight_layout over 2 * dof axes costs seconds and gains nothing here
    fig.subplots_adjust(left=0.08, right=0.98, top=0.96, bottom=0.07, hspace=0.18, wspace=0.22)
    return _save(fig, out)


def estimate_error(log: EpisodeLog) -> tuple[np.ndarray, np.ndarray]:
    """(error (N, 8) [m], bound (N, 8) [m]) of the logged human estimate, per part in PARTS.

    The estimate logged at tick k is for t_k + control_dt = t_{k+1}; its error is the larger
    distance of the two safety-ball centres (`estimate_axes`) from the true capsule axis ends
    at tick k + 1 (from the logged true keypoints). NaN on the last tick, where the estimate
    holds no part, and where the true part is absent.
    """
    axes = log["estimate_axes"]  # (N, 8, 2, 3)
    a, b, _ = body_segments_batch(BodyModel(), log["keypoints"])  # (N, 8, 3) each
    err = np.full(axes.shape[:2], np.nan)
    if len(axes) > 1:
        ea = np.linalg.norm(axes[:-1, :, 0] - a[1:], axis=2)
        eb = np.linalg.norm(axes[:-1, :, 1] - b[1:], axis=2)
        err[:-1] = np.maximum(ea, eb)
    return err, np.asarray(log["estimate_bound"], dtype=np.float64)


def plot_estimate(log: EpisodeLog, out: str | Path) -> Path:
    """Per body part: the estimate's error against the truth and its stated bound [m] over
    time (`estimate_error`), the fraction of ticks where the bound covers the error in the
    title; parts the safety spec avoids are marked."""
    t = log["t"]
    err, bound = estimate_error(log)
    parts = list(log.meta["parts"])
    avoided = set(log.meta["avoided_parts"])
    fig = Figure(figsize=(10, 6.4))
    axes = fig.subplots(4, 2, sharex=True, squeeze=False).ravel()
    for j, (ax, part) in enumerate(zip(axes, parts, strict=True)):
        ax.plot(t, bound[:, j], color="C3", lw=1.0, ls="--", label="stated bound")
        ax.plot(t, err[:, j], color="C0", lw=0.9, label="|estimate - truth|")
        ok = np.isfinite(err[:, j]) & np.isfinite(bound[:, j])
        cover = float(np.mean(err[ok, j] <= bound[ok, j])) if ok.any() else float("nan")
        kind = "avoided" if part in avoided else "contact allowed"
        ax.set_title(f"{part} ({kind}): bound covers {100 * cover:.1f} % of ticks", fontsize=8)
        ax.set_ylabel("[m]", fontsize=8)
        ax.tick_params(labelsize=7)
        if ok.any():
            ax.set_ylim(0, 1.1 * float(np.nanmax(np.where(ok, bound[:, j], np.nan))))
    axes[-1].set_xlabel("time [s]")
    axes[-2].set_xlabel("time [s]")
    _xlim(axes[-1], log)
    fig.legend(
        handles=[
            Line2D(
                [],
                [],
                color="C0",
                lw=0.9,
                label="error: larger end-point distance of the "
                "safety-ball centres from the true capsule axis",
            ),
            Line2D([], [], color="C3", lw=1.0, ls="--", label="stated position bound"),
        ],
        loc="lower center",
        ncol=2,
        fontsize=8,
        frameon=False,
    )
    fig.suptitle("Perception: the estimate (for t + control_dt) against the truth", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.91, bottom=0.12, hspace=0.45, wspace=0.18)
    return _save(fig, out)


def plot_intention(log: EpisodeLog, out: str | Path) -> Path:
    """Intention probabilities over time, one line per class (13: other and blocks 1..12;
    a block's colour is its surface's, the blocks of a surface differ by line style and
    marker), and the true against the predicted class."""
    t = log["t"]
    probs = log["probs"]
    true = log["true_intention"]
    fig = Figure(figsize=(10, 4.6))
    ax, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    every = max(1, len(t) // 12)
    for k in range(probs.shape[1]):
        color, ls, marker = intention_style(k)
        ax.plot(
            t,
            probs[:, k],
            lw=1.1,
            color=color,
            ls=ls,
            marker=marker,
            markevery=(k * every // 13, every),
            ms=3.5,
            label=intention_label(k),
        )
    ax.set_ylabel("probability")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("Predicted intention (13 classes)")
    _outside_legend(ax, ncol=1)
    ax2.step(t, true, where="post", color="k", lw=1.2, label="true")
    ax2.step(
        t,
        np.argmax(probs, axis=1),
        where="post",
        color="C1",
        lw=0.9,
        ls="--",
        label="predicted (argmax)",
    )
    ax2.set_ylabel("class")
    ax2.set_yticks([0, 3, 6, 9, 12])
    ax2.set_xlabel("time [s]")
    _outside_legend(ax2)
    _xlim(ax2, log)
    fig.tight_layout()
    return _save(fig, out)


def plot_task_graph(log: EpisodeLog, out: str | Path) -> Path:
    """The container task's state graph with the path the episode took."""
    graph = container_task()
    order = list(metrics.insert_times(log))
    path = graph.run(order)
    return render_task_graph(graph, path, out, title="Task graph and the path taken")


def plot_time_bars(logs: Mapping[str, EpisodeLog], out: str | Path) -> Path:
    """Per-surface and per-block times [s] (`metrics.surface_times`, `metrics.block_times`) of
    each episode in `logs` (name -> log, e.g. "proactive", "baseline"), grouped side by side:
    bar colour = surface, hatch = episode. A missing bar: that surface/block was not done."""
    if not logs:
        raise ValueError("plot_time_bars needs at least one episode")
    names = list(logs)
    n = len(names)
    width = 0.8 / n
    fig = Figure(figsize=(10, 5.4))
    ax_s, ax_b = fig.subplots(2, 1, gridspec_kw={"height_ratios": [1, 1.6]})
    surfaces = sorted(
        {surface_of_block(int(b)) for lg in logs.values() for b in lg.meta["task_blocks"]}
    )
    blocks = sorted({int(b) for lg in logs.values() for b in lg.meta["task_blocks"]})
    for i, name in enumerate(names):
        lg = logs[name]
        st = metrics.surface_times(lg)
        bt = metrics.block_times(lg)
        off = (i - (n - 1) / 2) * width
        hatch = _HATCHES[i % len(_HATCHES)]
        for x, s in enumerate(surfaces):
            if s in st:
                ax_s.bar(
                    x + off,
                    st[s],
                    width,
                    color=SURFACE_COLORS[s - 1],
                    hatch=hatch,
                    edgecolor="k",
                    lw=0.5,
                )
        for x, b in enumerate(blocks):
            if b in bt:
                ax_b.bar(
                    x + off,
                    bt[b],
                    width,
                    color=SURFACE_COLORS[surface_of_block(b) - 1],
                    hatch=hatch,
                    edgecolor="k",
                    lw=0.5,
                )
    ax_s.set_xticks(range(len(surfaces)), [f"surface {s}" for s in surfaces])
    ax_s.set_ylabel("surface time [s]")
    ax_s.set_title(
        "Time per surface (from the previous surface's end) and per block "
        "(from the previous insertion)"
    )
    ax_b.set_xticks(range(len(blocks)), [str(b) for b in blocks])
    ax_b.set_xlabel("block")
    ax_b.set_ylabel("block time [s]")
    handles = _surface_handles() + [
        Patch(facecolor="white", edgecolor="k", hatch=_HATCHES[i % len(_HATCHES)], label=name)
        for i, name in enumerate(names)
    ]
    ax_s.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False
    )
    fig.tight_layout()
    return _save(fig, out)


def plot_progress(logs: Mapping[str, EpisodeLog], out: str | Path) -> Path:
    """Blocks inserted over time [s], one step line per episode in `logs` (name -> log)."""
    if not logs:
        raise ValueError("plot_progress needs at least one episode")
    fig = Figure(figsize=(10, 3.2))
    ax = fig.subplots()
    for i, (name, lg) in enumerate(logs.items()):
        ax.step(
            lg["t"],
            lg["n_inserted"],
            where="post",
            lw=1.4,
            color=f"C{i}",
            label=f"{name} ({lg.duration:.1f} s)",
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("blocks inserted")
    ax.set_title("Task progress of the same seed, system by system")
    _outside_legend(ax)
    fig.tight_layout()
    return _save(fig, out)


def _save(fig: Figure, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
