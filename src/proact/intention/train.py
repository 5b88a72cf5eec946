"""Training entry point: `train(dataset, method=...)` picks the method and runs it.

    clf = train(dataset, method="iada", expert=SimulatedExpert(13), seed=0, config=TrainConfig())

The methods: "plain" supervised, "noise" (Gaussian augmentation), "pgd" (adversarial
training) - one pass of `proact.intention.fit.fit` each - and "iada" (the paper's
iterative adversarial data augmentation, `proact.intention.iada.run_iada`), which needs an
expert. Hyper-parameters are in `proact.intention.config.TrainConfig`.

All randomness comes from `seed` (one `torch.Generator` for initialisation, shuffling, noise
and attacks): same seed, same data -> the same weights, bit for bit.

Perturbations (noise, PGD, IADA) act on the *raw window* (wrist positions [m]), see
`proact.intention.features`: that is the space in which a person could say "this is still
the same motion".
"""

from __future__ import annotations

from typing import TYPE_CHECKING, get_args

import numpy as np

from proact.errors import ConfigError
from proact.intention.config import Method, TrainConfig
from proact.intention.dataset import IntentionDataset, WindowSet
from proact.intention.model import IntentionClassifier

if TYPE_CHECKING:
    from proact.intention.experts import Expert
    from proact.intention.iada import IADALog

__all__ = ["early_weights", "train"]


def train(
    dataset: IntentionDataset,
    method: Method = "plain",
    expert: Expert | None = None,
    seed: int = 0,
    config: TrainConfig | None = None,
    validation: IntentionDataset | None = None,
    log: IADALog | None = None,
) -> IntentionClassifier:
    """Train an `IntentionClassifier` on `dataset` with `method`.

    method "iada" needs an `expert` (see `proact.intention.experts`); its per-iteration
    record is appended to `log` when given, and `validation` (optional) is only used to
    report accuracy in that log, never to train.
    """
    import torch  # here, not at import: the simulation imports this package without training

    from proact.intention.fit import default_spec, fit, new_model
    from proact.intention.iada import run_iada

    cfg = config or TrainConfig()
    if method not in get_args(Method):
        raise ConfigError(f"train: method must be plain, noise, pgd or iada, got {method!r}")
    if method == "iada" and expert is None:
        raise ConfigError("train: method 'iada' needs an expert (proact.intention.experts)")
    spec = cfg.features or default_spec(dataset)
    windows = dataset.windows(spec, cfg.stride)
    weight = early_weights(dataset, windows, cfg.early_weight)
    gen = torch.Generator().manual_seed(int(seed))
    model = new_model(dataset, cfg, windows, gen)
    model.training["method"] = method
    model.training["seed"] = int(seed)
    if method == "iada":
        assert expert is not None
        val = None if validation is None else validation.windows(spec, cfg.stride)
        return run_iada(
            model, windows, expert, cfg, gen, validation=val, log=log, sample_weight=weight
        )
    return fit(model, windows, method, cfg, gen, sample_weight=weight)


def early_weights(
    dataset: IntentionDataset, windows: WindowSet, early_weight: float
) -> np.ndarray | None:
    """Per-window loss weights (m,) of the early-prediction objective (`TrainConfig.
    early_weight`): 1 + early_weight * (1 - phase) for reach windows, 1 otherwise; None when
    early_weight is 0 (every weight 1)."""
    if early_weight == 0:
        return None
    phase = dataset.reach_phase(windows)
    return np.where(np.isnan(phase), 1.0, 1.0 + early_weight * (1.0 - np.nan_to_num(phase)))
