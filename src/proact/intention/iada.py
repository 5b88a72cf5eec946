"""IADA: iterative adversarial data augmentation with verification and an expert [iada].

The paper's answer to scarce demonstrations (section III-B). Starting from a model trained
on D0, each iteration:

1. **Verify.** Draw up to `points_per_iteration` *roots* (the training windows plus the
   expert-verified points of earlier iterations) and find, per root, the largest L-inf
   radius r [m] of the raw window on which the model is proven to keep the root's label
   (`verify.verified_radius`, bisection on [0, eps_max] with CROWN/IBP bounds).
2. **Attack at the boundary.** For each root with r < eps_max, search (PGD) the ball of
   radius r_adv = min(eps_max, attack_factor * r + attack_step) for a point the model
   misclassifies: the weakest spot just outside the verified region.
3. **Ask the expert.** The expert labels each such point or rejects it (not human motion).
4. **Augment.** Expert-verified points (D0') join the training set with the expert's label
   and become roots for the next iterations; `pseudo_per_point` points on the segment
   between each root and its verified adversary join with the same label, without asking
   (D_adv, pseudo-labelled: if both ends are that class, the motion between them is too).
5. **Retrain** (fine-tune for `retrain_epochs` on the augmented set, with added points
   weighted `expert_weight` / `pseudo_weight`, by the same method as the initial training,
   `base_method`: "plain" is the paper's IADA; "noise" keeps Gaussian augmentation on).

**Stopping rule**: after `iterations` iterations; or earlier when the expert accepted fewer
than `min_accepted` points in an iteration (nothing left to learn where the model is weak);
or when the mean verified radius of the probed roots has not grown by at least
`min_radius_gain` [m] for `patience` consecutive iterations.

Every iteration is logged (`IADALog`): what was probed, queried, accepted, rejected and
pseudo-labelled, and how training/validation accuracy and the mean verified radius changed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import torch
from pydantic import Field

from proact.config import Config
from proact.intention.dataset import WindowSet
from proact.intention.experts import Expert, Query
from proact.intention.verify import BoundMethod, margin_matrix, verified_radius

if TYPE_CHECKING:
    from proact.intention.model import IntentionClassifier
    from proact.intention.train import TrainConfig

__all__ = ["IADAConfig", "IADAIteration", "IADALog", "run_iada", "verified_radii"]

_log = logging.getLogger("proact.intention.iada")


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
    base_method: str = Field("plain", pattern="^(plain|noise)$")  # initial training of D0


@dataclass(frozen=True)
class IADAIteration:
    """What one IADA round did (radii [m], accuracies in [0, 1])."""

    iteration: int
    n_train: int  # training windows before augmenting
    n_probed: int
    mean_radius: float  # [m] of the probed roots, before retraining
    n_adversarial: int  # misclassified points found at the boundary
    n_accepted: int  # expert-verified points added
    n_rejected: int  # rejected or abstained
    n_pseudo: int  # pseudo-labelled points added
    train_accuracy: float  # after retraining
    val_accuracy: float | None  # after retraining, on the validation windows if given
    mean_radius_after: float  # [m] same roots, after retraining
    stop_reason: str = ""


@dataclass
class IADALog:
    iterations: list[IADAIteration] = field(default_factory=list)

    def rows(self) -> list[dict[str, object]]:
        return [it.__dict__.copy() for it in self.iterations]


def _present_classes(model: IntentionClassifier, w: WindowSet) -> np.ndarray:
    if model.spec.arch == "per_object":
        return np.concatenate([np.ones((len(w), 1), dtype=bool), w.present], axis=1)
    return np.ones((len(w), model.n_classes), dtype=bool)


def verified_radii(
    model: IntentionClassifier,
    w: WindowSet,
    eps_max: float,
    steps: int = 6,
    bound: BoundMethod = "best",
) -> np.ndarray:
    """Certified L-inf radius [m] (len(w),) of each window's label (0 if misclassified)."""
    net = model.relu_network(w.objects)
    C, valid = margin_matrix(w.y, model.n_classes, _present_classes(model, w))
    return verified_radius(net, w.X, C, valid, eps_max, steps, bound)


def _accuracy(model: IntentionClassifier, w: WindowSet) -> float:
    if len(w) == 0:
        return float("nan")
    p = model.predict_proba_batch(w.X, w.objects, w.present)
    return float(np.mean(np.argmax(p, axis=1) == w.y))


def run_iada(
    model: IntentionClassifier,
    windows: WindowSet,
    expert: Expert,
    config: TrainConfig,
    gen: torch.Generator,
    validation: WindowSet | None = None,
    log: IADALog | None = None,
) -> IntentionClassifier:
    """Run IADA (module docstring) on an initialised model; returns it trained."""
    from proact.intention.train import fit, pgd_attack

    cfg = config.iada
    spec = model.spec
    shape = (spec.n_samples, spec.net_points, 3)
    log = log if log is not None else IADALog()
    base: Literal["plain", "noise"] = "noise" if cfg.base_method == "noise" else "plain"
    fit(model, windows, base, config, gen)
    data = windows
    weights = np.ones(len(windows))
    is_root = np.ones(len(windows), dtype=bool)  # originals and expert-verified points
    rng = np.random.default_rng(int(torch.randint(0, 2**31 - 1, (1,), generator=gen)))
    no_help = 0
    retrain_cfg = config.model_copy(update={"epochs": cfg.retrain_epochs})
    for it in range(cfg.iterations):
        roots = np.flatnonzero(is_root)
        pick = rng.choice(roots, size=min(cfg.points_per_iteration, roots.size), replace=False)
        probe = data.take(pick)
        r = verified_radii(model, probe, cfg.eps_max, cfg.bisection_steps, cfg.bound)
        weak = np.flatnonzero(r < cfg.eps_max)
        adv_X = np.zeros((0, data.X.shape[1]))
        src = np.zeros(0, dtype=int)
        if weak.size:
            sub = probe.take(weak)
            r_adv = np.minimum(cfg.eps_max, cfg.attack_factor * r[weak] + cfg.attack_step)
            X, O, P, y = (
                torch.tensor(sub.X, dtype=torch.float32),
                torch.tensor(sub.objects, dtype=torch.float32),
                torch.tensor(sub.present, dtype=torch.bool),
                torch.tensor(sub.y, dtype=torch.long),
            )
            xa = (
                pgd_attack(
                    model,
                    X,
                    O,
                    P,
                    y,
                    torch.tensor(r_adv, dtype=torch.float32),
                    cfg.attack_steps,
                    gen,
                )
                .numpy()
                .astype(float)
            )
            pred = np.argmax(model.predict_proba_batch(xa, sub.objects, sub.present), axis=1)
            fooled = pred != sub.y
            adv_X = xa[fooled]
            src = pick[weak[fooled]]
        queries = []
        for x, s in zip(adv_X, src, strict=True):
            objects = np.where(data.present[s][:, None], data.objects[s], np.nan)
            queries.append(
                Query(
                    x.reshape(shape),
                    data.X[s].reshape(shape),
                    int(data.y[s]),
                    objects,
                    spec.spacing,
                )
            )
        answers = expert.label(queries) if queries else []
        acc_idx = [i for i, a in enumerate(answers) if a is not None]
        n_acc = len(acc_idx)
        new_parts = []
        new_w = []
        new_root = []
        if n_acc:
            ia = np.array(acc_idx)
            lab = np.array([answers[i] for i in acc_idx], dtype=np.int64)
            s = src[ia]
            base_w = data.take(s)
            new_parts.append(
                WindowSet(adv_X[ia], base_w.objects, base_w.present, lab, base_w.seq, base_w.t)
            )
            new_w.append(np.full(n_acc, cfg.expert_weight))
            new_root.append(np.ones(n_acc, dtype=bool))
            for _ in range(cfg.pseudo_per_point):
                lam = rng.uniform(0.2, 0.9, size=(n_acc, 1))
                xp = data.X[s] + lam * (adv_X[ia] - data.X[s])
                new_parts.append(
                    WindowSet(xp, base_w.objects, base_w.present, lab, base_w.seq, base_w.t)
                )
                new_w.append(np.full(n_acc, cfg.pseudo_weight))
                new_root.append(np.zeros(n_acc, dtype=bool))
        n_pseudo = n_acc * cfg.pseudo_per_point
        n_before = len(data)
        if new_parts:
            data = WindowSet.concat([data, *new_parts])
            weights = np.concatenate([weights, *new_w])
            is_root = np.concatenate([is_root, *new_root])
            fit(model, data, base, retrain_cfg, gen, sample_weight=weights)
        r_after = verified_radii(model, probe, cfg.eps_max, cfg.bisection_steps, cfg.bound)
        gain = float(r_after.mean() - r.mean())
        no_help = no_help + 1 if gain < cfg.min_radius_gain else 0
        reason = ""
        if n_acc < cfg.min_accepted:
            reason = f"expert accepted {n_acc} < min_accepted {cfg.min_accepted}"
        elif no_help >= cfg.patience:
            reason = f"mean verified radius gained < {cfg.min_radius_gain} m for {no_help} rounds"
        elif it == cfg.iterations - 1:
            reason = f"reached iterations = {cfg.iterations}"
        rec = IADAIteration(
            iteration=it + 1,
            n_train=n_before,
            n_probed=len(pick),
            mean_radius=float(r.mean()),
            n_adversarial=len(queries),
            n_accepted=n_acc,
            n_rejected=len(queries) - n_acc,
            n_pseudo=n_pseudo,
            train_accuracy=_accuracy(model, windows),
            val_accuracy=None if validation is None else _accuracy(model, validation),
            mean_radius_after=float(r_after.mean()),
            stop_reason=reason,
        )
        log.iterations.append(rec)
        _log.info("IADA %s", rec)
        if reason:
            break
    model.training["iada_log"] = log.rows()
    model.invalidate()
    return model
