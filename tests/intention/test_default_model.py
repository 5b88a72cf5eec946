"""The shipped container-task classifier loads and works on a fresh simulated worker."""

from __future__ import annotations

import numpy as np

from proact.intention.evaluate import evaluate
from proact.intention.model import OnlineIntentionPredictor
from proact.intention.task_data import (
    CONTAINER_CLASSES,
    CONTROL_DT,
    WRISTS,
    container_dataset,
    container_spec,
)
from proact.intention.train_default import DEFAULT_MODEL, default_config, load_default


def test_default_model_ships_and_matches_the_container_spec() -> None:
    assert DEFAULT_MODEL.is_file() and DEFAULT_MODEL.with_suffix(".json").is_file()
    clf = load_default()
    assert clf.spec == container_spec() and clf.classes == CONTAINER_CLASSES
    assert clf.hidden == (32, 32)
    # the packaged file says how it was made: the recipe's configuration, perceived data
    assert clf.training["config"] == default_config().model_dump(mode="json")
    assert "perceived" in str(clf.training["data"])


def test_default_model_predicts_reaches_of_an_unseen_worker_on_a_new_layout() -> None:
    """A worker and a layout drawn from a seed the model never saw, seen as in closed loop
    (simulated sensor + tracker): the decision just before each grasp is right for at least
    11 of the 12 blocks, with lead time."""
    from proact.human.population import sample_population

    rng = np.random.default_rng(20261213)
    data = container_dataset(sample_population(1, rng), 1, rng, dt=CONTROL_DT, perceived=True)
    clf = load_default()
    r = evaluate(clf, data)
    assert r.n_reaches == 12
    assert r.final_accuracy >= 11 / 12
    assert r.lead_median >= 0.5
    # and the streaming predictor agrees with the batch one on this trial, from the first
    # frame the tracker reports (before it, the batch interpolation reaches ahead in time)
    s = data.sequences[0]
    online = OnlineIntentionPredictor(clf)
    got = np.array([online.update(s.times[k], s.points[k], s.context[k]) for k in range(300)])
    first = int(np.flatnonzero(np.all(np.isfinite(s.points[:, list(WRISTS)]), axis=(1, 2)))[0])
    assert first < 30  # the track is confirmed within a second
    np.testing.assert_allclose(got[first:], clf.predict_sequence(s)[first:300], atol=1e-9)
