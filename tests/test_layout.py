"""The scene layout (`proact.layout`): slots, block layouts, the nominal worker, one source."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.container import surface_of_block
from proact.errors import ConfigError, ScenarioError
from proact.human.worker import WorkerParams
from proact.layout import (
    BLOCK_HEIGHT,
    BLOCK_OFFSETS,
    NOMINAL_HIP_HEIGHT,
    NOMINAL_SHOULDER_HEIGHT,
    PRESENTATION_CENTRE,
    SLOT_X,
    SLOT_Y,
    STAND_X,
    STAND_Y,
    WORKER_VIEWPOINT,
    block_positions,
    cluster_centres,
    sample_block_layout,
)
from proact.planning.goals import GoalConfig
from proact.sim.ideal import IdealRobot
from proact.sim.scenario import LayoutConfig


def test_sampled_layout_has_four_clusters_of_three_blocks_per_seed() -> None:
    """Four clusters of three blocks (one per surface) on the table, seed-deterministic."""
    lay = sample_block_layout(np.random.default_rng(3))
    assert np.array_equal(lay, sample_block_layout(np.random.default_rng(3)))
    assert not np.array_equal(lay, sample_block_layout(np.random.default_rng(4)))
    assert lay.shape == (12, 3)
    np.testing.assert_array_equal(lay[:, 2], BLOCK_HEIGHT)  # centres half a block up
    centres = lay.reshape(4, 3, 3).mean(axis=1)
    spread = np.linalg.norm(lay.reshape(4, 3, 3) - centres[:, None], axis=2).max()
    gaps = [np.linalg.norm(centres[i] - centres[j]) for i in range(4) for j in range(i)]
    assert spread < 0.06 and min(gaps) > 0.12
    # Each cluster sits at one of the slots (jittered by ~1.5 cm), each slot used once.
    slot = [int(np.argmin(np.abs(np.array(SLOT_Y) - c[1]))) for c in centres]
    assert sorted(slot) == [0, 1, 2, 3]
    np.testing.assert_allclose(centres[:, 0], SLOT_X, atol=0.06)


def test_default_layout_puts_cluster_j_in_slot_j_with_the_block_offsets() -> None:
    """No source: block i lies at slot ceil(i / 3) plus its offset, BLOCK_HEIGHT up."""
    pos = block_positions(LayoutConfig())
    for i in range(1, 13):
        j = surface_of_block(i)
        want = np.array([SLOT_X, SLOT_Y[j - 1], BLOCK_HEIGHT]) + BLOCK_OFFSETS[(i - 1) % 3]
        np.testing.assert_array_equal(pos[i - 1], want)


def test_seeded_source_is_the_sampled_layout_and_its_cluster_centres() -> None:
    """`seed`: the blocks of `sample_block_layout(default_rng(seed))`, centres their means."""
    want = sample_block_layout(np.random.default_rng(5))
    np.testing.assert_array_equal(block_positions(LayoutConfig(seed=5)), want)
    c = cluster_centres(LayoutConfig(seed=5))
    np.testing.assert_allclose(c, want[:, :2].reshape(4, 3, 2).mean(axis=1))


def test_clusters_and_files_give_the_same_blocks(tmp_path: Path) -> None:
    """Given clusters and a file holding them lay the blocks out identically."""
    clusters = [(0.6, -0.4), (0.6, -0.1), (0.6, 0.2), (0.7, 0.4)]
    f = tmp_path / "layout.yaml"
    f.write_text("clusters: [[0.6, -0.4], [0.6, -0.1], [0.6, 0.2], [0.7, 0.4]]\n")
    a = block_positions(LayoutConfig(clusters=clusters))
    b = block_positions(LayoutConfig(file=f))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a[9], [0.7, 0.4 - 0.03, BLOCK_HEIGHT])


def test_a_bad_layout_file_names_the_file_and_the_key(tmp_path: Path) -> None:
    """A file without clusters, with 3 of them or with another key fails, naming file and key."""
    f = tmp_path / "bad.yaml"
    for text, err, key in (
        ("{}\n", ScenarioError, "clusters"),
        ("clusters: [[0.6, 0.0], [0.6, 0.1], [0.6, 0.2]]\n", ConfigError, "clusters"),
        ("cluster: [[0.6, 0.0]]\n", ConfigError, "cluster"),
    ):
        f.write_text(text)
        with pytest.raises(err, match=rf"bad.yaml: key '{key}'"):
            cluster_centres(LayoutConfig(file=f))


def test_every_module_reads_the_one_layout() -> None:
    """The worker's stance, the goal solver's nominal worker, the idealised robot's
    presentation and the facing viewpoint come from proact.layout."""
    p = WorkerParams()
    assert (p.stand_x, p.stand_y) == (STAND_X, STAND_Y)
    g = GoalConfig()
    assert g.nominal_hip == (STAND_X, STAND_Y, NOMINAL_HIP_HEIGHT)
    assert g.nominal_shoulder_height == NOMINAL_SHOULDER_HEIGHT
    assert IdealRobot().center == PRESENTATION_CENTRE
    np.testing.assert_array_equal(WORKER_VIEWPOINT[:2], [STAND_X, STAND_Y])


def test_shared_arrays_are_read_only() -> None:
    """The module's arrays cannot be changed by a caller by accident."""
    for a in (WORKER_VIEWPOINT, BLOCK_OFFSETS):
        with pytest.raises(ValueError):
            a[0] = 0.0
