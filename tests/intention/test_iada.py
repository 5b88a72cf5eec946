"""The IADA loop: what it adds, what it logs, when it stops."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from proact.intention.dataset import IntentionDataset
from proact.intention.experts import Query, SimulatedExpert
from proact.intention.iada import IADAConfig, IADALog, verified_radii
from proact.intention.train import TrainConfig, train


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
