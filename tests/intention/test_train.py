"""Training: determinism, every method learns, bad arguments fail at once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.config import load_config
from proact.errors import ConfigError
from proact.intention.config import IADAConfig, TrainConfig
from proact.intention.dataset import IntentionDataset
from proact.intention.evaluate import evaluate
from proact.intention.experts import SimulatedExpert
from proact.intention.model import IntentionClassifier
from proact.intention.train import train

from .conftest import FAST


def weights(clf: IntentionClassifier) -> list[np.ndarray]:
    return [v.detach().numpy().copy() for v in clf.net.state_dict().values()]


@pytest.mark.parametrize("method", ["plain", "noise", "pgd"])
def test_same_seed_gives_the_same_weights_bit_for_bit(
    syn_train: IntentionDataset, method: str
) -> None:
    cfg = TrainConfig(epochs=2, stride=4)
    a = weights(train(syn_train, method, seed=3, config=cfg))  # type: ignore[arg-type]
    b = weights(train(syn_train, method, seed=3, config=cfg))  # type: ignore[arg-type]
    c = weights(train(syn_train, method, seed=4, config=cfg))  # type: ignore[arg-type]
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_iada_is_deterministic_too(syn_train: IntentionDataset) -> None:
    cfg = TrainConfig(
        epochs=2, stride=4, iada=IADAConfig(iterations=1, points_per_iteration=20, retrain_epochs=1)
    )
    ex = SimulatedExpert(4)
    a = weights(train(syn_train, "iada", expert=ex, seed=1, config=cfg))
    b = weights(train(syn_train, "iada", expert=ex, seed=1, config=cfg))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_training_learns_the_synthetic_task(
    per_object_model: IntentionClassifier, syn_test: IntentionDataset
) -> None:
    """On new layouts the decision late in the reach is right far above chance (1/3).

    (With 9 training reaches the last frame or two before the grasp still flip to "other"
    now and then; the container study measures the final decision on real amounts of data.)
    """
    r = evaluate(per_object_model, syn_test)
    assert r.accuracy_vs_fraction[0.8] >= 0.8
    assert r.frame_accuracy >= 0.8


def test_unknown_method_and_missing_expert_fail(syn_train: IntentionDataset) -> None:
    with pytest.raises(ConfigError, match="method"):
        train(syn_train, "magic", config=FAST)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="expert"):
        train(syn_train, "iada", config=FAST)


def test_training_config_from_yaml_rejects_unknown_keys(tmp_path: Path) -> None:
    p = tmp_path / "t.yaml"
    p.write_text("epochs: 3\niada:\n  iterations: 2\n  eps_maxx: 0.1\n")
    with pytest.raises(ConfigError, match=r"iada\.eps_maxx"):
        load_config(p, TrainConfig)
    p.write_text("epochs: 3\niada:\n  iterations: 2\n")
    cfg = load_config(p, TrainConfig)
    assert cfg.epochs == 3 and cfg.iada.iterations == 2


def test_own_adam_matches_the_adam_formula() -> None:
    """The trainer's Adam (no torch.optim import) follows Kingma & Ba's update exactly."""
    import torch

    from proact.intention.fit import _Adam

    p = torch.nn.Parameter(torch.tensor([1.0, -2.0], dtype=torch.float64))
    opt = _Adam([p], lr=0.1, weight_decay=0.01, total_steps=10)
    x = np.array([1.0, -2.0])
    m = np.zeros(2)
    v = np.zeros(2)
    for k in range(1, 11):
        opt.zero_grad()
        (p**2 * torch.tensor([1.0, 3.0], dtype=torch.float64)).sum().backward()
        opt.step()
        g = 2 * x * np.array([1.0, 3.0]) + 0.01 * x
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        lr = 0.1 * 0.5 * (1 + np.cos(np.pi * (k - 1) / 10))
        x = x - lr * (m / (1 - 0.9**k)) / (np.sqrt(v / (1 - 0.999**k)) + 1e-8)
    np.testing.assert_allclose(p.detach().numpy(), x, rtol=1e-12)
