"""Training configuration of the intention classifier: every hyper-parameter in one place.

    cfg = TrainConfig(epochs=40, stride=2, iada=IADAConfig(iterations=4))
    cfg = load_config("train.yaml", TrainConfig)          # unknown keys are a ConfigError
    fine_tune = cfg.with_changes({"epochs": 20})           # validated again

`TrainConfig` holds what every method uses (network size, optimiser, window stride) plus the
method-specific knobs (`noise_*`, `pgd_*`, `adv_weight`) and, nested, the `IADAConfig` of the
IADA loop (`proact.intention.iada`). Lengths are metres of the raw window (wrist positions),
see `proact.intention.features`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from proact.config import Config
from proact.intention.features import FeatureSpec
from proact.intention.verify import BoundMethod

__all__ = ["BaseMethod", "FitMethod", "IADAConfig", "Method", "TrainConfig"]

Method = Literal["plain", "noise", "pgd", "iada"]
"""A training method: plain supervised, Gaussian noise, PGD adversarial training, IADA."""

FitMethod = Literal["plain", "noise", "pgd"]
"""The methods one supervised pass (`proact.intention.fit.fit`) runs."""

BaseMethod = Literal["plain", "noise"]
"""How IADA trains on D0 and retrains on the augmented set ("plain": the paper's IADA)."""


class IADAConfig(Config):
    """Every IADA hyper-parameter (units in the comments)."""

    iterations: int = Field(4, ge=0)  # at most this many augment-and-retrain rounds
    points_per_iteration: int = Field(300, ge=1)  # roots verified and attacked per round
    eps_max: float = Field(0.06, gt=0)  # [m] upper end of the radius bisection
    bisection_steps: int = Field(6, ge=1)
    bound: BoundMethod = "best"  # "ibp", "crown" or "best" (max of both)
    attack_factor: float = Field(1.5, ge=1.0)  # attack radius = factor * r + step
    attack_step: float = Field(0.005, gt=0)  # [m]
    attack_steps: int = Field(10, ge=1)  # PGD steps of the boundary attack
    pseudo_per_point: int = Field(2, ge=0)  # pseudo-labelled points per accepted adversary
    expert_weight: float = Field(1.0, gt=0)  # loss weight of expert-verified points
    pseudo_weight: float = Field(0.5, gt=0)  # loss weight of pseudo-labelled points
    retrain_epochs: int = Field(20, ge=1)  # fine-tuning epochs after each augmentation
    min_accepted: int = Field(5, ge=0)  # stop when the expert accepts fewer points
    min_radius_gain: float = Field(0.0005, ge=0)  # [m] a round "helps" if the radius grows this
    patience: int = Field(2, ge=1)  # rounds without help before stopping
    base_method: BaseMethod = "plain"  # training of D0 and every retraining


class TrainConfig(Config):
    """Every training hyper-parameter (units in the comments)."""

    features: FeatureSpec | None = None  # None: derived from the data (see `fit.default_spec`)
    hidden: tuple[int, ...] = (32, 32)  # hidden ReLU layer sizes (the paper: 32, 32)
    epochs: int = Field(60, ge=1)
    batch_size: int = Field(256, ge=1)
    lr: float = Field(3e-3, gt=0)  # Adam step size
    weight_decay: float = Field(1e-4, ge=0)
    stride: int = Field(1, ge=1)  # take a training window every `stride` frames
    class_balance: float = Field(0.5, ge=0, le=1)  # loss weight ~ (class frequency)^-balance
    noise_std: float = Field(0.01, ge=0)  # [m] "noise": Gaussian perturbation of the window
    noise_copies: int = Field(1, ge=1)  # "noise": perturbed copies per window per epoch
    pgd_eps: float = Field(0.015, gt=0)  # [m] "pgd": L-inf radius of the attack
    pgd_steps: int = Field(5, ge=1)
    adv_weight: float = Field(0.5, ge=0, le=1)  # "pgd": weight of the adversarial loss
    # Early prediction: a reach window's loss weight is 1 + early_weight * (1 - phase), phase
    # in [0, 1] how far into the reach it ends (`IntentionDataset.reach_phase`): the start of
    # a reach, where a prediction buys the most lead, counts up to 1 + early_weight times.
    early_weight: float = Field(0.0, ge=0)
    iada: IADAConfig = Field(default_factory=IADAConfig)
