"""The IADA loop: what it adds, what it logs, when it stops."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from proact.config import config_from_mapping
from proact.errors import ConfigError
from proact.intention.config import IADAConfig, TrainConfig
from proact.intention.dataset import IntentionDataset
from proact.intention.experts import Query, SimulatedExpert
from proact.intention.iada import Adversaries, IADALog, TrainingSet, augment, verified_radii
from proact.intention.train import train


class RejectAll:
    n_classes = 4

    def __init__(self) -> None:
        self.asked = 0

    def label(self, queries: Sequence[Query]) -> list[int | None]:
        self.asked += len(queries)
        return [None] * len(queries)


def cfg(**iada: object) -> TrainConfig:
    base = {"iterations": 2, "points_per_iteration": 60, "retrain_epochs": 2, "min_accepted": 1}
    base.update(iada)
    return TrainConfig(epochs=6, stride=2, iada=IADAConfig.model_validate(base))


def test_iada_logs_every_iteration_consistently(syn_train: IntentionDataset) -> None:
    """Each round's record adds up: queried = accepted + rejected, pseudo = k x accepted,
    and the training set grows by exactly what was added."""
    log = IADALog()
    c = cfg()
    clf = train(
        syn_train,
        "iada",
        expert=SimulatedExpert(4),
        seed=0,
        config=c,
        log=log,
        validation=syn_train,
    )
    assert 1 <= len(log.iterations) <= 2
    prev_n = None
    for it in log.iterations:
        assert it.n_adversarial == it.n_accepted + it.n_rejected
        assert it.n_pseudo == c.iada.pseudo_per_point * it.n_accepted
        assert 0 <= it.mean_radius <= c.iada.eps_max
        assert it.val_accuracy is not None and 0 <= it.val_accuracy <= 1
        if prev_n is not None:
            assert it.n_train == prev_n
        prev_n = it.n_train + it.n_accepted + it.n_pseudo
    assert log.iterations[-1].stop_reason
    assert clf.training["iada_log"] == log.rows()


def test_iada_asks_about_points_the_model_gets_wrong(syn_train: IntentionDataset) -> None:
    """Every query is a misclassified point within the attack radius of its root."""
    seen: list[Query] = []

    class Recorder(SimulatedExpert):
        def label(self, queries: Sequence[Query]) -> list[int | None]:
            seen.extend(queries)
            return super().label(queries)

    train(syn_train, "iada", expert=Recorder(4), seed=0, config=cfg(iterations=1))
    assert seen
    for q in seen:
        assert np.max(np.abs(q.window - q.source)) <= 0.06 + 1e-6


def test_iada_stops_when_the_expert_accepts_too_little(syn_train: IntentionDataset) -> None:
    """An expert that rejects everything ends the loop after one round, saying why."""
    ex = RejectAll()
    log = IADALog()
    train(syn_train, "iada", expert=ex, seed=0, config=cfg(iterations=5), log=log)
    assert len(log.iterations) == 1
    assert "min_accepted" in log.iterations[0].stop_reason
    assert log.iterations[0].n_accepted == 0 and ex.asked == log.iterations[0].n_adversarial


def test_verified_radius_is_zero_for_misclassified_points(
    syn_train: IntentionDataset, per_object_model
) -> None:
    w = syn_train.windows(per_object_model.spec, stride=5)
    r = verified_radii(per_object_model, w, 0.05, steps=4)
    pred = np.argmax(per_object_model.predict_proba_batch(w.X, w.objects, w.present), axis=1)
    assert np.all(r[pred != w.y] == 0)
    assert np.all((r >= 0) & (r <= 0.05))
    assert r[pred == w.y].mean() > 0


def test_augment_adds_expert_points_as_roots_and_pseudo_points_on_the_segment(
    syn_train: IntentionDataset, per_object_model
) -> None:
    """Step 4: an accepted adversary joins with the expert's label, weight `expert_weight`,
    as a new root (D0'); `pseudo_per_point` points strictly between it and its root join with
    the same label, weight `pseudo_weight`, and are never probed (D_adv); a rejected one
    adds nothing."""
    w = syn_train.windows(per_object_model.spec, stride=10)
    data = TrainingSet.initial(w)
    rng = np.random.default_rng(0)
    roots = np.array([3, 7])
    adv = Adversaries(w.X[roots] + 0.01, roots)
    c = IADAConfig(pseudo_per_point=2, expert_weight=1.0, pseudo_weight=0.5)
    new, n_acc = augment(data, adv, [2, None], c, rng)
    n = len(w)
    assert n_acc == 1 and len(new) == n + 3
    np.testing.assert_array_equal(new.windows.X[:n], w.X)
    np.testing.assert_array_equal(new.windows.y[n:], [2, 2, 2])
    np.testing.assert_array_equal(new.windows.X[n], w.X[3] + 0.01)
    np.testing.assert_array_equal(new.is_root[n:], [True, False, False])
    np.testing.assert_array_equal(new.weight[n:], [1.0, 0.5, 0.5])
    for x in new.windows.X[n + 1 :]:
        lam = (x - w.X[3]) / 0.01
        assert np.allclose(lam, lam[0]) and 0.2 <= lam[0] <= 0.9
    np.testing.assert_array_equal(new.windows.objects[n:], np.repeat(w.objects[[3]], 3, axis=0))
    same, none = augment(data, adv, [None, None], c, rng)
    assert none == 0 and same is data


def test_iada_never_imports_the_train_dispatcher() -> None:
    """The loop is built from `fit` and `config` only: no iada <-> train import cycle."""
    import ast
    import inspect

    import proact.intention.fit
    import proact.intention.iada

    for mod in (proact.intention.iada, proact.intention.fit):
        tree = ast.parse(inspect.getsource(mod))
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert "proact.intention.train" not in imported, mod.__name__


def test_base_method_is_plain_or_noise() -> None:
    with pytest.raises(ConfigError, match="base_method"):
        config_from_mapping({"iada": {"base_method": "pgd"}}, TrainConfig, source="t.yaml")


def test_iada_takes_relabelled_points_and_early_weights(syn_train: IntentionDataset) -> None:
    """With an expert that relabels (`ProcessExpert`), IADA adds the points under the
    expert's label, which may differ from the root's (counted in the log); with early
    weights it still runs, starting from those weights on D0 (same seed, other weights:
    another model)."""
    from proact.intention.experts import ProcessExpert

    pairs: list[tuple[int, int | None]] = []

    class Recorder(ProcessExpert):
        def label(self, queries: Sequence[Query]) -> list[int | None]:
            out = super().label(queries)
            pairs.extend((q.source_label, a) for q, a in zip(queries, out, strict=True))
            return out

    expert = Recorder(4, grasp_offset=(0.0, 0.0, 0.03))
    log = IADALog()
    c = cfg(iterations=1, eps_max=0.1, attack_factor=3.0).with_changes({"early_weight": 2.0})
    a = train(syn_train, "iada", expert=expert, seed=0, config=c, log=log)
    accepted = [(s, x) for s, x in pairs if x is not None]
    assert accepted and log.iterations[0].n_accepted == len(accepted)
    assert log.iterations[0].n_relabelled == sum(s != x for s, x in accepted)
    b = train(syn_train, "iada", expert=expert, seed=0, config=c.with_changes({"early_weight": 0}))
    assert not np.array_equal(
        a.predict_proba_batch(np.zeros((1, 18)), np.zeros((1, 3, 3)), np.ones((1, 3), bool)),
        b.predict_proba_batch(np.zeros((1, 18)), np.zeros((1, 3, 3)), np.ones((1, 3), bool)),
    )
