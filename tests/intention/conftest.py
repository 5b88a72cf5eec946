"""Small synthetic data and trained models shared by the intention tests (built once)."""

from __future__ import annotations

import numpy as np
import pytest

from proact.intention.config import TrainConfig
from proact.intention.dataset import IntentionDataset
from proact.intention.features import FeatureSpec
from proact.intention.model import IntentionClassifier
from proact.intention.synthetic import SyntheticConfig, synthetic_dataset
from proact.intention.train import train

SYN = SyntheticConfig(n_objects=3)
FAST = TrainConfig(epochs=40, stride=2, batch_size=64)


@pytest.fixture(scope="session")
def syn_train() -> IntentionDataset:
    return synthetic_dataset(np.random.default_rng(0), SYN, 3)


@pytest.fixture(scope="session")
def syn_test() -> IntentionDataset:
    return synthetic_dataset(np.random.default_rng(1), SYN, 3)


@pytest.fixture(scope="session")
def per_object_model(syn_train: IntentionDataset) -> IntentionClassifier:
    return train(syn_train, "plain", seed=0, config=FAST)


@pytest.fixture(scope="session")
def two_hand_data() -> IntentionDataset:
    """Synthetic reaches with a second, resting 'hand' (for active-hand selection)."""
    ds = synthetic_dataset(np.random.default_rng(5), SYN, 2)
    seqs = []
    from proact.intention.dataset import Sequence

    rng = np.random.default_rng(6)
    for k, s in enumerate(ds.sequences):
        rest = np.array([0.8, -0.3, 0.05]) + rng.normal(0, 0.002, (len(s), 3))
        pts = np.stack([rest, s.points[:, 0]], axis=1)  # the active hand is point 1
        if k % 2:  # mirror: a "left-handed" sequence
            pts = pts * np.array([1.0, -1.0, 1.0])
            ctx = s.context * np.array([1.0, -1.0, 1.0])
        else:
            ctx = s.context
        seqs.append(Sequence(s.times, pts, s.labels, ctx, group=s.group))
    return IntentionDataset(tuple(seqs), ds.classes)


@pytest.fixture(scope="session")
def two_hand_spec() -> FeatureSpec:
    return FeatureSpec(
        arch="per_object", n_points=2, n_objects=3, select="most_moving", mirror_y=(True, False)
    )
