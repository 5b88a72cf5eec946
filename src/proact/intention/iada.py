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

`run_iada` reads as these steps: `probe_weak_regions` (1), `attack_boundary` (2),
`ask_expert` (3), `augment` (4), then `fit` again (5); hyper-parameters in
`proact.intention.config.IADAConfig`.

Every iteration is logged (`IADALog`): what was probed, queried, accepted, rejected and
pseudo-labelled, and how training/validation accuracy and the mean verified radius changed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import torch

from proact.intention.config import IADAConfig, TrainConfig
from proact.intention.dataset import WindowSet
from proact.intention.experts import Expert, Query
from proact.intention.features import FeatureSpec
from proact.intention.fit import as_tensors, fit, pgd_attack
from proact.intention.model import IntentionClassifier
from proact.intention.verify import BoundMethod, margin_matrix, verified_radius

__all__ = [
    "Adversaries",
    "IADAIteration",
    "IADALog",
    "Probe",
    "TrainingSet",
    "ask_expert",
    "attack_boundary",
    "augment",
    "probe_weak_regions",
    "run_iada",
    "verified_radii",
]

_log = logging.getLogger("proact.intention.iada")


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
    n_relabelled: int = 0  # accepted points the expert gave another label than the root's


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


@dataclass(frozen=True)
class TrainingSet:
    """The growing training set: D0, then D0' and D_adv appended round by round.

    `windows` (n,); `weight` (n,) loss weight of each window (1 for D0); `is_root` (n,):
    D0 and the expert-verified points D0', the only windows probed (pseudo-labelled ones
    are not).
    """

    windows: WindowSet
    weight: np.ndarray
    is_root: np.ndarray

    @classmethod
    def initial(cls, d0: WindowSet, weight: np.ndarray | None = None) -> TrainingSet:
        w = np.ones(len(d0)) if weight is None else np.asarray(weight, dtype=float)
        return cls(d0, w, np.ones(len(d0), dtype=bool))

    def __len__(self) -> int:
        return len(self.windows)

    def extended(self, parts: list[tuple[WindowSet, float, bool]]) -> TrainingSet:
        """This set with each (windows, loss weight, is a root) part appended, in order."""
        return TrainingSet(
            WindowSet.concat([self.windows, *(w for w, _, _ in parts)]),
            np.concatenate([self.weight, *(np.full(len(w), wt) for w, wt, _ in parts)]),
            np.concatenate(
                [self.is_root, *(np.full(len(w), root, dtype=bool) for w, _, root in parts)]
            ),
        )


@dataclass(frozen=True)
class Probe:
    """Step 1's result: the roots verified this round and how far each is proven safe."""

    index: np.ndarray  # (k,) rows of the training set
    windows: WindowSet  # (k,) those roots
    radius: np.ndarray  # (k,) [m] certified L-inf radius of each root's label


@dataclass(frozen=True)
class Adversaries:
    """Step 2's result: misclassified points just outside the verified regions."""

    X: np.ndarray  # (a, raw_dim) [m] raw windows the model gets wrong
    root: np.ndarray  # (a,) training-set row each was found from

    def __len__(self) -> int:
        return len(self.root)


def probe_weak_regions(
    model: IntentionClassifier, data: TrainingSet, cfg: IADAConfig, rng: np.random.Generator
) -> Probe:
    """1. Verification probes for weak regions: draw up to `points_per_iteration` roots and
    bisect each one's verified radius on [0, eps_max]."""
    roots = np.flatnonzero(data.is_root)
    pick = rng.choice(roots, size=min(cfg.points_per_iteration, roots.size), replace=False)
    windows = data.windows.take(pick)
    radius = verified_radii(model, windows, cfg.eps_max, cfg.bisection_steps, cfg.bound)
    return Probe(pick, windows, radius)


def attack_boundary(
    model: IntentionClassifier, probe: Probe, cfg: IADAConfig, gen: torch.Generator
) -> Adversaries:
    """2. The attack finds adversarial points: PGD in the ball of radius
    min(eps_max, attack_factor r + attack_step) around each root not verified up to eps_max;
    the points the model then misclassifies."""
    weak = np.flatnonzero(probe.radius < cfg.eps_max)
    if not weak.size:
        return Adversaries(np.zeros((0, probe.windows.X.shape[1])), np.zeros(0, dtype=int))
    sub = probe.windows.take(weak)
    r_adv = np.minimum(cfg.eps_max, cfg.attack_factor * probe.radius[weak] + cfg.attack_step)
    X, O, P, y = as_tensors(sub)
    r = torch.tensor(r_adv, dtype=torch.float32)
    xa = pgd_attack(model, X, O, P, y, r, cfg.attack_steps, gen).numpy().astype(float)
    pred = np.argmax(model.predict_proba_batch(xa, sub.objects, sub.present), axis=1)
    fooled = pred != sub.y
    return Adversaries(xa[fooled], probe.index[weak[fooled]])


def ask_expert(
    expert: Expert, adversaries: Adversaries, data: WindowSet, spec: FeatureSpec
) -> list[int | None]:
    """3. The expert is asked for labels: one `Query` per adversary (with its root and the
    root's objects); a label, or None where the expert rejects the point."""
    shape = (spec.n_samples, spec.net_points, 3)
    queries = [
        Query(
            x.reshape(shape),
            data.X[s].reshape(shape),
            int(data.y[s]),
            np.where(data.present[s][:, None], data.objects[s], np.nan),
            spec.spacing,
        )
        for x, s in zip(adversaries.X, adversaries.root, strict=True)
    ]
    return expert.label(queries) if queries else []


def augment(
    data: TrainingSet,
    adversaries: Adversaries,
    labels: list[int | None],
    cfg: IADAConfig,
    rng: np.random.Generator,
) -> tuple[TrainingSet, int]:
    """4. The data set is augmented with D0' (the accepted adversaries, with the expert's
    label, weight `expert_weight`, new roots) and D_adv (`pseudo_per_point` points drawn on
    each root-adversary segment, same label, weight `pseudo_weight`). Returns the new set
    and the number accepted."""
    accepted = [i for i, a in enumerate(labels) if a is not None]
    if not accepted:
        return data, 0
    ia = np.array(accepted)
    label = np.array([labels[i] for i in accepted], dtype=np.int64)
    s = adversaries.root[ia]
    x_root, x_adv = data.windows.X[s], adversaries.X[ia]
    ctx = data.windows.take(s)  # objects, presence, sequence and time of each root

    def part(X: np.ndarray) -> WindowSet:
        return WindowSet(X, ctx.objects, ctx.present, label, ctx.seq, ctx.t)

    parts = [(part(x_adv), cfg.expert_weight, True)]  # D0'
    for _ in range(cfg.pseudo_per_point):  # D_adv
        lam = rng.uniform(0.2, 0.9, size=(len(accepted), 1))
        parts.append((part(x_root + lam * (x_adv - x_root)), cfg.pseudo_weight, False))
    return data.extended(parts), len(accepted)


def _stop_reason(iteration: int, n_accepted: int, no_help: int, cfg: IADAConfig) -> str:
    """Why the loop ends after round `iteration` (0-based), or "" to go on."""
    if n_accepted < cfg.min_accepted:
        return f"expert accepted {n_accepted} < min_accepted {cfg.min_accepted}"
    if no_help >= cfg.patience:
        return f"mean verified radius gained < {cfg.min_radius_gain} m for {no_help} rounds"
    if iteration == cfg.iterations - 1:
        return f"reached iterations = {cfg.iterations}"
    return ""


def run_iada(
    model: IntentionClassifier,
    windows: WindowSet,
    expert: Expert,
    config: TrainConfig,
    gen: torch.Generator,
    validation: WindowSet | None = None,
    log: IADALog | None = None,
    sample_weight: np.ndarray | None = None,
) -> IntentionClassifier:
    """Run IADA (module docstring) on an initialised model; returns it trained.

    `sample_weight` (len(windows),): loss weights of D0 (default 1, e.g. the early-prediction
    weights of `proact.intention.train.early_weights`)."""
    cfg = config.iada
    log = log if log is not None else IADALog()
    fit(model, windows, cfg.base_method, config, gen, sample_weight=sample_weight)  # on D0
    data = TrainingSet.initial(windows, sample_weight)
    rng = np.random.default_rng(int(torch.randint(0, 2**31 - 1, (1,), generator=gen)))
    retrain = config.with_changes({"epochs": cfg.retrain_epochs})
    no_help = 0
    for it in range(cfg.iterations):
        probe = probe_weak_regions(model, data, cfg, rng)
        adversaries = attack_boundary(model, probe, cfg, gen)
        labels = ask_expert(expert, adversaries, data.windows, model.spec)
        n_before = len(data)
        roots_y = data.windows.y[adversaries.root]
        n_relabelled = sum(
            a is not None and a != int(y) for a, y in zip(labels, roots_y, strict=True)
        )
        data, n_accepted = augment(data, adversaries, labels, cfg, rng)
        if n_accepted:  # 5. retrain on the augmented set
            fit(model, data.windows, cfg.base_method, retrain, gen, sample_weight=data.weight)
        radius_after = verified_radii(
            model, probe.windows, cfg.eps_max, cfg.bisection_steps, cfg.bound
        )
        gain = float(radius_after.mean() - probe.radius.mean())
        no_help = no_help + 1 if gain < cfg.min_radius_gain else 0
        rec = IADAIteration(
            iteration=it + 1,
            n_train=n_before,
            n_probed=len(probe.index),
            mean_radius=float(probe.radius.mean()),
            n_adversarial=len(adversaries),
            n_accepted=n_accepted,
            n_rejected=len(adversaries) - n_accepted,
            n_pseudo=n_accepted * cfg.pseudo_per_point,
            train_accuracy=_accuracy(model, windows),
            val_accuracy=None if validation is None else _accuracy(model, validation),
            mean_radius_after=float(radius_after.mean()),
            stop_reason=_stop_reason(it, n_accepted, no_help, cfg),
            n_relabelled=n_relabelled,
        )
        log.iterations.append(rec)
        _log.info("IADA %s", rec)
        if rec.stop_reason:
            break
    model.training["iada_log"] = log.rows()
    model.invalidate()
    return model
