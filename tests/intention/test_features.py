"""Features: the affine maps, windows, active-point selection, dataset validation."""

from __future__ import annotations

import numpy as np
import pytest

from proact.config import config_from_mapping
from proact.errors import ConfigError, ModelError
from proact.intention.dataset import IntentionDataset, Sequence
from proact.intention.features import (
    FeatureSpec,
    make_inputs,
    object_feature_matrices,
    sample_windows,
)


def test_object_features_are_the_window_relative_to_the_object_and_its_velocities() -> None:
    spec = FeatureSpec(arch="per_object", n_points=1, n_objects=2, n_samples=4, spacing=0.1)
    rng = np.random.default_rng(0)
    W = rng.normal(size=(4, 1, 3))
    o = rng.normal(size=3)
    A, B = object_feature_matrices(spec)
    f = A @ W.reshape(-1) + B @ o
    rel = (W[:, 0] - o).reshape(-1)
    vel = (np.diff(W[:, 0], axis=0) / 0.1).reshape(-1)
    np.testing.assert_allclose(f, np.concatenate([rel, vel]))


def test_windows_interpolate_and_clamp_at_the_start() -> None:
    spec = FeatureSpec(arch="global", n_points=1, n_samples=3, spacing=0.05)
    t = np.array([0.0, 0.1, 0.2])
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])[:, None, :]
    w = sample_windows(spec, t, p, np.array([0.2, 0.05]))
    np.testing.assert_allclose(w[0, :, 0, 0], [1.0, 1.5, 2.0])
    np.testing.assert_allclose(w[1, :, 0, 0], [0.0, 0.0, 0.5])


def test_most_moving_point_is_selected_and_mirrored() -> None:
    spec = FeatureSpec(
        arch="per_object",
        n_points=2,
        n_objects=1,
        n_samples=3,
        spacing=0.1,
        select="most_moving",
        mirror_y=(True, False),
    )
    t = np.arange(20) * 0.05
    still = np.tile([0.5, 0.3, 0.0], (20, 1))
    moving = np.stack([0.5 + 0.1 * t, 0.2 + 0 * t, 0 * t], axis=1)
    ctx = np.array([[[0.4, 0.25, 0.0]]])
    X, O, _ = make_inputs(spec, t, np.stack([moving, still], 1), t[-1:], ctx)
    assert X[0, -3:] == pytest.approx(moving[-1] * [1, -1, 1])  # point 0, mirrored
    assert O[0, 0] == pytest.approx([0.4, -0.25, 0.0])
    X, O, _ = make_inputs(spec, t, np.stack([still, moving], 1), t[-1:], ctx)
    assert X[0, -3:] == pytest.approx(moving[-1]) and O[0, 0] == pytest.approx(ctx[0, 0])


def test_bad_specs_and_data_fail_clearly() -> None:
    with pytest.raises(ConfigError, match="n_objects"):
        config_from_mapping({"arch": "per_object", "n_objects": 0}, FeatureSpec)
    with pytest.raises(ConfigError, match="unknown key"):
        config_from_mapping({"n_sample": 3}, FeatureSpec)
    with pytest.raises(ModelError, match="increasing"):
        Sequence(np.array([0.0, 0.0]), np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ModelError, match="labels"):
        Sequence(np.array([0.0, 1.0]), np.zeros((2, 3)), np.zeros(3))
    with pytest.raises(ModelError, match="labels outside"):
        IntentionDataset.from_arrays(
            [np.arange(3.0)], [np.zeros((3, 3))], [[0, 5, 0]], classes=("a", "b")
        )


def test_per_sequence_labels_and_static_context_are_broadcast() -> None:
    s = Sequence(np.arange(4.0), np.zeros((4, 3)), np.array(2), np.zeros((3, 3)))
    assert s.labels.tolist() == [2, 2, 2, 2] and s.context is not None
    assert s.context.shape == (4, 3, 3)
