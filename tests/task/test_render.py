"""Pictures of task graphs: a PNG is written, the layout puts states on their levels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.errors import TaskGraphError
from proact.task import TaskGraph, container_task, render_task_graph
from proact.task.render import layout_levels

from .plans import mini_container


def test_layout_puts_each_state_at_its_level_without_overlaps() -> None:
    """x = number of operations done; within a level no two states share a position."""
    g = container_task()
    pos = layout_levels(g)
    assert pos.shape == (g.n_states, 2)
    for s in g.states:
        assert pos[s.index, 0] == len(s.done)
    assert len({(float(x), float(y)) for x, y in pos}) == g.n_states
    assert np.all(np.abs(pos[:, 1]) <= 1.0)


def test_render_writes_a_png_with_a_highlighted_path(tmp_path: Path) -> None:
    """The container graph with a path of states taken is written as a PNG file."""
    g = container_task()
    out = render_task_graph(g, path=g.run([5, 4, 6, 1]), out=tmp_path / "sub" / "container.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_render_small_graph_with_labels(tmp_path: Path) -> None:
    """A small graph gets labels; a path with a foreign state is an error."""
    g = TaskGraph.from_mapping(mini_container().to_mapping())
    out = render_task_graph(g, path=[0, 1], out=tmp_path / "mini.png", title="mini")
    assert out.is_file()
    with pytest.raises(TaskGraphError):
        render_task_graph(g, path=[0, 999], out=tmp_path / "bad.png")
