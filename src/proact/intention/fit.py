"""One supervised training pass of the intention classifier, and what it is built from.

    model = new_model(dataset, config, windows, gen)       # normalised, randomly initialised
    fit(model, windows, "pgd", config, gen)                 # trained in place

- `new_model`: an `IntentionClassifier` with its input normalisation fitted to the training
  windows and its weights drawn Uniform(+-1/sqrt(fan_in)) from `gen` (`init_weights`).
- `fit`: mini-batch training with a class-balanced cross-entropy, by one of three methods:
  "plain" (the windows as they are), "noise" (plus `noise_copies` copies perturbed by
  N(0, noise_std^2) [m]) or "pgd" (plus the `pgd_attack` adversary of each batch, weighted
  `adv_weight`). Per-sample loss weights (IADA's expert and pseudo-labelled points) are optional.
- `pgd_attack`: L-inf projected gradient ascent on the loss in the raw window [m].
- `_Adam`: Adam with L2 weight decay and a cosine step-size schedule.

Every random draw (initialisation, shuffling, noise, attack starts) comes from the
`torch.Generator` passed in, in a fixed order: the same generator state and data give the same
weights, bit for bit. The loop runs on one thread (`torch.set_num_threads(1)`, restored after).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np
import torch

from proact.intention.config import FitMethod, TrainConfig
from proact.intention.dataset import IntentionDataset, WindowSet
from proact.intention.features import FeatureSpec
from proact.intention.model import IntentionClassifier

__all__ = [
    "Batch",
    "as_tensors",
    "class_weights",
    "default_spec",
    "fit",
    "init_weights",
    "new_model",
    "pgd_attack",
]


def default_spec(dataset: IntentionDataset) -> FeatureSpec:
    """Per-object design when the data carries objects, else the global design."""
    if dataset.n_objects:
        return FeatureSpec(
            arch="per_object", n_points=dataset.n_points, n_objects=dataset.n_objects
        )
    return FeatureSpec(arch="global", n_points=dataset.n_points)


def new_model(
    dataset: IntentionDataset, config: TrainConfig, windows: WindowSet, gen: torch.Generator
) -> IntentionClassifier:
    """An initialised, normalised, untrained classifier for `dataset`."""
    spec = config.features or default_spec(dataset)
    training = {"config": config.model_dump(mode="json")}
    model = IntentionClassifier(spec, dataset.classes, config.hidden, training)
    model.fit_normalisation(windows.X, windows.objects, windows.present)
    init_weights(model, gen)
    return model


def init_weights(model: IntentionClassifier, gen: torch.Generator) -> None:
    """Uniform(+-1/sqrt(fan_in)) initialisation drawn from `gen` (no global RNG)."""
    with torch.no_grad():
        for m in model.net.modules():
            if isinstance(m, torch.nn.Linear):
                bound = 1.0 / np.sqrt(m.in_features)
                m.weight.uniform_(-bound, bound, generator=gen)
                m.bias.uniform_(-bound, bound, generator=gen)
    model.invalidate()


class Batch(NamedTuple):
    """Training samples as tensors: X (m, raw_dim) [m], O (m, n_objects, 3) [m],
    P (m, n_objects) bool, y (m,) labels, w (m,) loss weights."""

    X: torch.Tensor
    O: torch.Tensor
    P: torch.Tensor
    y: torch.Tensor
    w: torch.Tensor

    def take(self, idx: torch.Tensor) -> Batch:
        return Batch(self.X[idx], self.O[idx], self.P[idx], self.y[idx], self.w[idx])

    def stacked(self, X: torch.Tensor, k: int) -> Batch:
        """`k` copies of this batch one after the other, with windows `X` (k m, raw_dim)."""
        O, P, y, w = self.O.repeat(k, 1, 1), self.P.repeat(k, 1), self.y.repeat(k), self.w.repeat(k)
        return Batch(X, O, P, y, w)


def as_tensors(w: WindowSet) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(X float32, objects float32, present bool, y long) of a window set."""
    return (
        torch.tensor(w.X, dtype=torch.float32),
        torch.tensor(w.objects, dtype=torch.float32),
        torch.tensor(w.present, dtype=torch.bool),
        torch.tensor(w.y, dtype=torch.long),
    )


def class_weights(y: np.ndarray, n_classes: int, balance: float) -> np.ndarray:
    """Loss weight per class (n_classes,): (n / count)^balance, scaled to mean 1 over the
    classes present in `y` (m,); 0 for absent classes."""
    counts = np.bincount(y, minlength=n_classes).astype(float)
    cw = np.where(counts > 0, (counts.sum() / np.maximum(counts, 1)) ** balance, 0)
    return np.asarray(cw / max(cw[counts > 0].mean(), 1e-12))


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

    eps is a scalar or a per-sample (m,) tensor. Starts uniformly in the ball (drawn from
    `gen`), takes `steps` signed-gradient steps of 2.5 eps / steps. Returns X_adv (m, raw_dim).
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


@contextmanager
def _one_thread() -> Iterator[None]:
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(old)


Loss = Callable[[Batch], torch.Tensor]


def _method_loss(
    method: FitMethod,
    loss: Loss,
    b: Batch,
    model: IntentionClassifier,
    config: TrainConfig,
    gen: torch.Generator,
) -> torch.Tensor:
    """The loss of one batch under `method` (draws its noise or attack start from `gen`)."""
    if method == "plain":
        return loss(b)
    if method == "noise":
        xs = [b.X] + [
            b.X + config.noise_std * torch.randn(b.X.shape, generator=gen)
            for _ in range(config.noise_copies)
        ]
        return loss(b.stacked(torch.cat(xs), len(xs)))
    xa = pgd_attack(model, b.X, b.O, b.P, b.y, config.pgd_eps, config.pgd_steps, gen)
    return (1 - config.adv_weight) * loss(b) + config.adv_weight * loss(b._replace(X=xa))


def fit(
    model: IntentionClassifier,
    windows: WindowSet,
    method: FitMethod,
    config: TrainConfig,
    gen: torch.Generator,
    sample_weight: np.ndarray | None = None,
) -> IntentionClassifier:
    """Train `model` in place on `windows` for `config.epochs` (module docstring).

    `sample_weight` (m,): per-window loss weights (default 1). Each epoch shuffles the windows
    (`torch.randperm` from `gen`) into batches of `config.batch_size`; one Adam step per batch.
    """
    X, O, P, y = as_tensors(windows)
    m = len(y)
    class_w = torch.tensor(
        class_weights(windows.y, model.n_classes, config.class_balance), dtype=torch.float32
    )
    sw = torch.ones(m) if sample_weight is None else torch.tensor(sample_weight).float()
    data = Batch(X, O, P, y, sw)
    steps_per_epoch = max(1, int(np.ceil(m / config.batch_size)))
    opt = _Adam(
        list(model.net.parameters()),
        config.lr,
        config.weight_decay,
        config.epochs * steps_per_epoch,
    )

    def loss(b: Batch) -> torch.Tensor:
        """Class- and sample-weighted mean cross-entropy of a batch."""
        ce = torch.nn.functional.cross_entropy(model.net(b.X, b.O, b.P), b.y, reduction="none")
        w = class_w[b.y] * b.w
        return (ce * w).sum() / w.sum()

    with _one_thread():
        model.net.train()
        for _ in range(config.epochs):
            perm = torch.randperm(m, generator=gen)
            for s in range(steps_per_epoch):
                batch = data.take(perm[s * config.batch_size : (s + 1) * config.batch_size])
                total = _method_loss(method, loss, batch, model, config, gen)
                opt.zero_grad()
                total.backward()
                opt.step()
        model.net.eval()
    model.invalidate()
    return model
