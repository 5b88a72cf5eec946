"""Pictures of task graphs: states by level (operations done), left to right.

The layout is computed here (no graph library): level k holds the states with k operations
done; within a level, states are ordered by the mean position of their predecessors (a few
barycentre sweeps), which untangles the lattice of one-at-a-time groups well enough.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from proact.task.graph import StateRef, TaskGraph

__all__ = ["layout_levels", "render_task_graph"]

FloatArray = NDArray[np.float64]


def layout_levels(graph: TaskGraph, *, sweeps: int = 4) -> FloatArray:
    """(N, 2) positions of the states: x = level, y in [-1, 1] within the level."""
    levels = graph.levels()
    pos = np.zeros((graph.n_states, 2))
    order: list[list[int]] = [[s.index for s in lvl] for lvl in levels]
    preds: list[list[int]] = [[] for _ in range(graph.n_states)]
    succs: list[list[int]] = [[] for _ in range(graph.n_states)]
    for s, _, t in graph.transitions:
        preds[int(t)].append(int(s))
        succs[int(s)].append(int(t))

    def place() -> None:
        for k, lvl in enumerate(order):
            m = len(lvl)
            ys = np.linspace(-1.0, 1.0, m) if m > 1 else np.zeros(1)
            for y, s in zip(ys, lvl, strict=True):
                pos[s] = (k, y)

    place()
    for sweep in range(sweeps):
        forward = sweep % 2 == 0
        rng = range(1, len(order)) if forward else range(len(order) - 2, -1, -1)
        for k in rng:
            nbrs = preds if forward else succs
            key = {s: float(np.mean([pos[p, 1] for p in nbrs[s]])) if nbrs[s] else 0.0
                   for s in order[k]}  # fmt: skip
            order[k] = sorted(order[k], key=lambda s: (key[s], s))
            m = len(order[k])
            ys = np.linspace(-1.0, 1.0, m) if m > 1 else np.zeros(1)
            for y, s in zip(ys, order[k], strict=True):
                pos[s] = (k, y)
    return pos


def render_task_graph(
    graph: TaskGraph,
    path: Sequence[StateRef] | None = None,
    out: str | Path = "task_graph.png",
    *,
    title: str | None = None,
    labels: bool | None = None,
    dpi: int = 150,
) -> Path:
    """Draw the state graph of `graph` to a PNG at `out`; highlight `path` (states in order).

    Nodes are coloured by the one-at-a-time group in progress (grey: none in progress, the
    f1 level of the paper's policy); labels (the operations done) are drawn when the graph has
    at most 40 states unless `labels` says otherwise. Returns the path of the file written.
    """
    import matplotlib
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure  # no pyplot: no global figure state, any backend

    pos = layout_levels(graph)
    n = graph.n_states
    show_labels = n <= 40 if labels is None else labels
    groups = [gid for s in graph.exclusive_sets for gid in s]
    cmap = matplotlib.colormaps["tab10"]
    colours = []
    for st in graph.states:
        g = graph.group_in_progress(st)
        colours.append(cmap(groups.index(g) % 10) if g is not None else (0.6, 0.6, 0.6, 1.0))

    n_levels = graph.n_operations + 1
    width = min(max(6.0, 0.9 * n_levels), 18.0)
    height = min(max(3.5, 0.12 * max(len(lvl) for lvl in graph.levels())), 12.0)
    fig = Figure(figsize=(width, height))
    ax = fig.subplots()
    segs = [(pos[int(s)], pos[int(t)]) for s, _, t in graph.transitions]
    ax.add_collection(LineCollection(segs, colors=(0.75, 0.75, 0.75), linewidths=0.5, zorder=1))
    size = 160 if show_labels else max(8.0, 2400.0 / max(n, 1))
    ax.scatter(pos[:, 0], pos[:, 1], s=size, c=colours, zorder=2, edgecolors="k", linewidths=0.3)
    if path:
        idx = [graph.state(p).index for p in path]
        pts = pos[idx]
        ax.plot(pts[:, 0], pts[:, 1], "-", color="crimson", lw=2.2, zorder=3)
        ax.scatter(pts[:, 0], pts[:, 1], s=size * 1.6, facecolors="none",
                   edgecolors="crimson", linewidths=1.5, zorder=4)  # fmt: skip
    if show_labels:
        short = {op.id: op.label for op in graph.operations}
        for st in graph.states:
            txt = ",".join(sorted((short[o] for o in st.done), key=_natural)) or "∅"
            ax.annotate(txt, pos[st.index], xytext=(0, 7), textcoords="offset points",
                        ha="center", fontsize=6)  # fmt: skip
    for gid in groups:
        ax.scatter([], [], c=[cmap(groups.index(gid) % 10)], label=f"{gid} in progress")
    ax.scatter([], [], c=[(0.6, 0.6, 0.6)], label="no group in progress")
    if groups:
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax.set_xlabel("operations done")
    ax.set_xticks(range(n_levels))
    ax.set_yticks([])
    ax.set_xlim(-0.5, n_levels - 0.5)
    ax.set_ylim(-1.15, 1.25)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.set_title(
        title or f"task '{graph.name}': {n} states, {len(graph.transitions)} transitions",
        fontsize=10,
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    return out


def _natural(label: str) -> tuple[int, str]:
    return (int(label), "") if label.isdigit() else (1 << 30, label)
