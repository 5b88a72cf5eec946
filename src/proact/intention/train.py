"""Training: plain supervised, Gaussian-noise augmentation, PGD adversarial training, IADA.

    clf = train(dataset, method="iada", expert=SimulatedExpert(...), seed=0, config=TrainConfig())

All randomness comes from `seed` (a `torch.Generator` for initialisation, shuffling, noise
and attacks): same seed, same data -> the same weights, bit for bit. Training runs on one
thread (`torch.set_num_threads(1)`, restored afterwards) to be a good neighbour.

Perturbations (noise, PGD, IADA) act on the *raw window* (wrist positions [m]), see
`proact.intention.features`: that is the space in which a person could say "this is still
the same motion".
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Literal

import numpy as np
import torch
from pydantic import Field

from proact.config import Config
from proact.errors import ConfigError
from proact.intention.dataset import IntentionDataset, WindowSet
from proact.intention.features import FeatureSpec
from proact.intention.iada import IADAConfig
from proact.intention.model import IntentionClassifier

if TYPE_CHECKING:
    from proact.intention.experts import Expert
    from proact.intention.iada import IADALog

__all__ = ["Method", "TrainConfig", "fit", "pgd_attack", "train"]

Method = Literal["plain", "noise", "pgd", "iada"]


class TrainConfig(Config):
    """Every training hyper-parameter (units in the comments)."""

    features: FeatureSpec | None = None  # None: derived from the data (see `default_spec`)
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
    iada: IADAConfig = Field(default_factory=IADAConfig)


def default_spec(dataset: IntentionDataset) -> FeatureSpec:
    """Per-object design when the data carries objects, else the global design."""
    if dataset.n_objects:
        return FeatureSpec(
            arch="per_object", n_points=dataset.n_points, n_objects=dataset.n_objects
        )
    return FeatureSpec(arch="global", n_points=dataset.n_points)


@contextmanager
def _one_thread() -> Iterator[None]:
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _init(model: IntentionClassifier, gen: torch.Generator) -> None:
    """Uniform(+-1/sqrt(fan_in)) initialisation drawn from `gen` (no global RNG)."""
    with torch.no_grad():
        for m in model.net.modules():
            if isinstance(m, torch.nn.Linear):
                bound = 1.0 / np.sqrt(m.in_features)
                m.weight.uniform_(-bound, bound, generator=gen)
                m.bias.uniform_(-bound, bound, generator=gen)
    model.invalidate()


def _tensors(w: WindowSet) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    return (
        torch.tensor(w.X, dtype=torch.float32),
        torch.tensor(w.objects, dtype=torch.float32),
        torch.tensor(w.present, dtype=torch.bool),
        torch.tensor(w.y, dtype=torch.long),
    )


def pgd_attack(
    model: IntentionClassifier,
    X: torch.Tensor,
    O: torch.Tensor,
    P: torch.Tensor,
    y: torch.Tensor,
    eps: torch.Tensor | float,
    steps: int,
    gen: torch.Generator,
) -> torch.Tensor:
    """L-inf PGD on the raw window: points in the eps-ball [m] that maximise the loss.

    eps is a scalar or a per-sample (m,) tensor. Returns X_adv (m, raw_dim).
    """
    e = torch.as_tensor(eps, dtype=torch.float32)
    if e.ndim == 1:
        e = e[:, None]
    alpha = 2.5 * e / steps
    delta = (torch.rand(X.shape, generator=gen) * 2 - 1) * e
    was_training = model.net.training
    model.net.eval()
    for _ in range(steps):
        delta.requires_grad_(True)
        loss = torch.nn.functional.cross_entropy(model.net(X + delta, O, P), y)
        (grad,) = torch.autograd.grad(loss, delta)
        with torch.no_grad():
            delta = torch.clamp(delta + alpha * grad.sign(), -e, e)
    model.net.train(was_training)
    return (X + delta).detach()


class _Adam:
    """Adam (Kingma & Ba) with L2 weight decay and a cosine step-size schedule.

    Written out here because `torch.optim` imports torch._dynamo on first use, which costs
    seconds per process (a lot for a 30 Hz classifier retrained in tests and CLIs).
    Matches torch.optim.Adam(weight_decay=...) with CosineAnnealingLR(T_max=total_steps).
    """

    def __init__(
        self, params: list[torch.nn.Parameter], lr: float, weight_decay: float, total_steps: int
    ) -> None:
        self.params = params
        self.lr0 = lr
        self.wd = weight_decay
        self.total = max(1, total_steps)
        self.b1, self.b2, self.eps = 0.9, 0.999, 1e-8
        self.m = [torch.zeros_like(p) for p in params]
        self.v = [torch.zeros_like(p) for p in params]
        self.k = 0

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        lr = self.lr0 * 0.5 * (1 + np.cos(np.pi * min(self.k, self.total) / self.total))
        self.k += 1
        c1 = 1 - self.b1**self.k
        c2 = 1 - self.b2**self.k
        for p, m, v in zip(self.params, self.m, self.v, strict=True):
            if p.grad is None:
                continue
            g = p.grad + self.wd * p if self.wd else p.grad
            m.mul_(self.b1).add_(g, alpha=1 - self.b1)
            v.mul_(self.b2).addcmul_(g, g, value=1 - self.b2)
            denom = (v / c2).sqrt_().add_(self.eps)
            p.addcdiv_(m, denom, value=-lr / c1)


def fit(
    model: IntentionClassifier,
    windows: WindowSet,
    method: Literal["plain", "noise", "pgd"],
    config: TrainConfig,
    gen: torch.Generator,
    sample_weight: np.ndarray | None = None,
) -> IntentionClassifier:
    """Train `model` in place on `windows` (weights, optional per-sample loss weights)."""
    X, O, P, y = _tensors(windows)
    m = len(y)
    counts = np.bincount(windows.y, minlength=model.n_classes).astype(float)
    cw = np.where(counts > 0, (counts.sum() / np.maximum(counts, 1)) ** config.class_balance, 0)
    cw = cw / max(cw[counts > 0].mean(), 1e-12)
    class_w = torch.tensor(cw, dtype=torch.float32)
    sw = torch.ones(m) if sample_weight is None else torch.tensor(sample_weight).float()
    steps_per_epoch = max(1, int(np.ceil(m / config.batch_size)))
    opt = _Adam(
        list(model.net.parameters()),
        config.lr,
        config.weight_decay,
        config.epochs * steps_per_epoch,
    )

    def loss_of(
        xb: torch.Tensor, ob: torch.Tensor, pb: torch.Tensor, yb: torch.Tensor, wb: torch.Tensor
    ) -> torch.Tensor:
        ce = torch.nn.functional.cross_entropy(model.net(xb, ob, pb), yb, reduction="none")
        w = class_w[yb] * wb
        return (ce * w).sum() / w.sum()

    with _one_thread():
        model.net.train()
        for _ in range(config.epochs):
            perm = torch.randperm(m, generator=gen)
            for s in range(steps_per_epoch):
                idx = perm[s * config.batch_size : (s + 1) * config.batch_size]
                xb, ob, pb, yb, wb = X[idx], O[idx], P[idx], y[idx], sw[idx]
                if method == "plain":
                    loss = loss_of(xb, ob, pb, yb, wb)
                elif method == "noise":
                    xs = [xb] + [
                        xb + config.noise_std * torch.randn(xb.shape, generator=gen)
                        for _ in range(config.noise_copies)
                    ]
                    k = len(xs)
                    loss = loss_of(
                        torch.cat(xs),
                        ob.repeat(k, 1, 1),
                        pb.repeat(k, 1),
                        yb.repeat(k),
                        wb.repeat(k),
                    )
                else:
                    xa = pgd_attack(model, xb, ob, pb, yb, config.pgd_eps, config.pgd_steps, gen)
                    loss = (1 - config.adv_weight) * loss_of(
                        xb, ob, pb, yb, wb
                    ) + config.adv_weight * loss_of(xa, ob, pb, yb, wb)
                opt.zero_grad()
                loss.backward()
                opt.step()
        model.net.eval()
    model.invalidate()
    return model


def new_model(
    dataset: IntentionDataset, config: TrainConfig, windows: WindowSet, gen: torch.Generator
) -> IntentionClassifier:
    """An initialised, normalised, untrained classifier for `dataset`."""
    spec = config.features or default_spec(dataset)
    training = {"config": config.model_dump(mode="json")}
    model = IntentionClassifier(spec, dataset.classes, config.hidden, training)
    model.fit_normalisation(windows.X, windows.objects, windows.present)
    _init(model, gen)
    return model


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
    cfg = config or TrainConfig()
    if method not in ("plain", "noise", "pgd", "iada"):
        raise ConfigError(f"train: method must be plain, noise, pgd or iada, got {method!r}")
    spec = cfg.features or default_spec(dataset)
    windows = dataset.windows(spec, cfg.stride)
    gen = torch.Generator().manual_seed(int(seed))
    model = new_model(dataset, cfg, windows, gen)
    model.training["method"] = method
    model.training["seed"] = int(seed)
    if method != "iada":
        return fit(model, windows, method, cfg, gen)
    if expert is None:
        raise ConfigError("train: method 'iada' needs an expert (proact.intention.experts)")
    from proact.intention.iada import run_iada

    val = None if validation is None else validation.windows(spec, cfg.stride)
    return run_iada(model, windows, expert, cfg, gen, validation=val, log=log)
