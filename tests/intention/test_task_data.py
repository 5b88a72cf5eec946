"""Perceived training data (sensor + filter, as in closed loop) and the early-prediction weights."""

from __future__ import annotations

import numpy as np
import pytest

from proact.errors import ModelError
from proact.intention.dataset import IntentionDataset, Sequence
from proact.intention.features import FeatureSpec
from proact.intention.task_data import perceive_sequence
from proact.intention.train import early_weights
from proact.perception.sources import SensorConfig
from proact.perception.synthetic import synthetic_motion


@pytest.fixture(scope="module")
def motion() -> Sequence:
    t, kp = synthetic_motion(np.random.default_rng(0), duration=6.0, dt=0.03)
    lab = np.zeros(len(t), dtype=np.int64)
    lab[40:90] = 2
    ctx = np.tile(np.array([[0.5, 0.1, 0.0], [0.5, -0.1, 0.0]]), (len(t), 1, 1))
    return Sequence(t, kp, lab, ctx, group="w/trial0", layout="w/layout0")


def test_perceived_keeps_times_labels_context_and_tracks_the_truth(motion: Sequence) -> None:
    p = perceive_sequence(motion, np.random.default_rng(1), SensorConfig.perfect())
    assert np.array_equal(p.times, motion.times)
    assert np.array_equal(p.labels, motion.labels)
    assert motion.context is not None and p.context is not None
    assert np.array_equal(p.context, motion.context)
    assert (p.group, p.layout) == (motion.group, motion.layout)
    err = np.linalg.norm(p.points - motion.points, axis=2)[10:]  # after the track is confirmed
    assert np.median(err) < 1e-3  # a perfect sensor: the filter follows the truth


def test_perceived_has_the_sensor_noise_and_is_reproducible(motion: Sequence) -> None:
    a = perceive_sequence(motion, np.random.default_rng(1))
    b = perceive_sequence(motion, np.random.default_rng(1))
    c = perceive_sequence(motion, np.random.default_rng(2))
    assert np.array_equal(a.points, b.points, equal_nan=True)
    assert not np.array_equal(a.points, c.points, equal_nan=True)
    err = np.linalg.norm(a.points - motion.points, axis=2)[10:]
    # default sensor: 1 cm per axis (1.7 cm in 3-D), 50 ms latency; the filter smooths it
    assert 0.005 < np.nanmedian(err) < 0.04


def test_perceive_needs_every_keypoint(motion: Sequence) -> None:
    wrist = Sequence(motion.times, motion.points[:, :1], motion.labels, group="g")
    with pytest.raises(ModelError, match=r"'g'.*9 keypoints"):
        perceive_sequence(wrist, np.random.default_rng(0))


def test_reach_phase_and_early_weights_closed_form() -> None:
    """Labels 0 0 3 3 3 3 3 0 1 1 (0.1 s frames): phases 0, 1/4 .. 1 on the first reach and
    0, 1 on the second; weights 1 + w (1 - phase), 1 off the reaches."""
    t = np.arange(10) * 0.1
    lab = np.array([0, 0, 3, 3, 3, 3, 3, 0, 1, 1])
    pts = np.cumsum(np.full((10, 1, 3), 0.01), axis=0)
    ds = IntentionDataset((Sequence(t, pts, lab, np.zeros((3, 3))),))
    spec = FeatureSpec(arch="per_object", n_points=1, n_objects=3)
    w = ds.windows(spec)
    ph = ds.reach_phase(w)
    want = np.array([np.nan, np.nan, 0, 0.25, 0.5, 0.75, 1, np.nan, 0, 1])
    np.testing.assert_allclose(ph, want)
    sw = early_weights(ds, w, 2.0)
    assert sw is not None
    np.testing.assert_allclose(sw, [1, 1, 3, 2.5, 2, 1.5, 1, 1, 3, 1])
    assert early_weights(ds, w, 0.0) is None
    odd = ds.windows(spec, stride=3)  # a stride keeps each window's own phase
    np.testing.assert_allclose(ds.reach_phase(odd), want[::3])
    shifted = type(w)(w.X, w.objects, w.present, w.y, w.seq, w.t + 0.05)
    with pytest.raises(ModelError, match="not at its frames"):
        ds.reach_phase(shifted)
