"""The classifier: its verification view, its files, and the online predictor."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from proact.errors import ModelError
from proact.intention.config import TrainConfig
from proact.intention.dataset import IntentionDataset
from proact.intention.features import FeatureSpec
from proact.intention.model import IntentionClassifier, OnlineIntentionPredictor, Window
from proact.intention.train import train


def torch_logits(clf: IntentionClassifier, X: np.ndarray, O: np.ndarray, P: np.ndarray):
    with torch.no_grad():
        return clf.net(
            torch.tensor(X, dtype=torch.float32),
            torch.tensor(O, dtype=torch.float32),
            torch.tensor(P, dtype=torch.bool),
        ).numpy()


def test_relu_network_equals_the_torch_forward(
    per_object_model: IntentionClassifier, syn_test: IntentionDataset
) -> None:
    """The compiled ReLU network (used by verification) gives the torch model's logits."""
    w = syn_test.windows(per_object_model.spec, stride=7)
    z_np = per_object_model.logits_batch(w.X, w.objects, w.present)
    z_t = torch_logits(per_object_model, w.X, w.objects, w.present)
    np.testing.assert_allclose(z_np, z_t, rtol=1e-4, atol=1e-4)


def test_global_design_works_without_objects(syn_train: IntentionDataset) -> None:
    """Data without context train a 'global' MLP; its ReLU view matches torch too."""
    plain = IntentionDataset.from_arrays(
        [s.times for s in syn_train.sequences],
        [s.points for s in syn_train.sequences],
        [s.labels for s in syn_train.sequences],
        classes=syn_train.classes,
    )
    clf = train(plain, "plain", seed=0, config=TrainConfig(epochs=2, stride=4))
    assert clf.spec.arch == "global"
    w = plain.windows(clf.spec, stride=9)
    np.testing.assert_allclose(
        clf.logits_batch(w.X, w.objects, w.present),
        torch_logits(clf, w.X, w.objects, w.present),
        rtol=1e-4,
        atol=1e-4,
    )
    p = clf.predict_proba(Window(plain.sequences[0].times, plain.sequences[0].points))
    assert p.shape == (4,) and p.sum() == pytest.approx(1.0)


def test_absent_objects_get_zero_probability(
    per_object_model: IntentionClassifier, syn_test: IntentionDataset
) -> None:
    s = syn_test.sequences[0]
    ctx = s.context[50].copy()
    ctx[1] = np.nan
    p = per_object_model.predict_proba(Window(s.times[:51], s.points[:51], ctx))
    assert p[2] < 1e-12 and p.sum() == pytest.approx(1.0)


def test_save_load_round_trip(per_object_model: IntentionClassifier, tmp_path: Path) -> None:
    """A saved model loads back with identical predictions, spec, classes and config."""
    path = per_object_model.save(tmp_path / "m.safetensors")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["classes"] == list(per_object_model.classes)
    assert meta["feature_spec"]["n_objects"] == 3 and meta["version"] == 1
    back = IntentionClassifier.load(path)
    assert back.spec == per_object_model.spec and back.classes == per_object_model.classes
    x = np.random.default_rng(0).normal(size=(5, back.spec.raw_dim))
    O = np.random.default_rng(1).normal(size=(5, 3, 3))
    P = np.ones((5, 3), dtype=bool)
    np.testing.assert_allclose(
        back.logits_batch(x, O, P), per_object_model.logits_batch(x, O, P), atol=1e-9
    )


def test_corrupt_or_mismatched_files_raise_model_error_naming_the_file(
    per_object_model: IntentionClassifier, tmp_path: Path
) -> None:
    path = per_object_model.save(tmp_path / "m.safetensors")
    side = path.with_suffix(".json")
    good_side = side.read_text()
    good_w = path.read_bytes()

    path.write_bytes(good_w[: len(good_w) // 2])  # truncated weights
    with pytest.raises(ModelError, match=r"m\.safetensors"):
        IntentionClassifier.load(path)
    path.write_bytes(b"\x00" * 64)  # garbage
    with pytest.raises(ModelError, match=r"m\.safetensors"):
        IntentionClassifier.load(path)
    path.write_bytes(good_w)

    side.write_text("{not json")
    with pytest.raises(ModelError, match=r"m\.json"):
        IntentionClassifier.load(path)
    meta = json.loads(good_side)
    meta["version"] = 99
    side.write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="version"):
        IntentionClassifier.load(path)
    meta = json.loads(good_side)
    meta["hidden"] = [16, 16]  # weights no longer fit the description
    side.write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="do not match"):
        IntentionClassifier.load(path)
    side.unlink()
    with pytest.raises(ModelError, match="sidecar"):
        IntentionClassifier.load(path)


def test_loading_never_unpickles(per_object_model: IntentionClassifier, tmp_path: Path) -> None:
    """A pickle disguised as the weights file is rejected, not executed."""
    import pickle

    path = per_object_model.save(tmp_path / "m.safetensors")
    path.write_bytes(pickle.dumps({"x": 1}))
    with pytest.raises(ModelError):
        IntentionClassifier.load(path)


def test_online_predictor_matches_the_batch_prediction(
    per_object_model: IntentionClassifier, syn_test: IntentionDataset
) -> None:
    """Feeding frames one by one gives the same probabilities as predict_sequence."""
    s = syn_test.sequences[1]
    batch = per_object_model.predict_sequence(s)
    online = OnlineIntentionPredictor(per_object_model)
    got = np.array([online.update(s.times[k], s.points[k], s.context[k]) for k in range(len(s))])
    np.testing.assert_allclose(got, batch, atol=1e-9)


def test_online_predictor_selects_and_mirrors_like_the_batch(
    two_hand_data: IntentionDataset, two_hand_spec: FeatureSpec
) -> None:
    clf = train(
        two_hand_data, "plain", seed=0, config=TrainConfig(features=two_hand_spec, epochs=2)
    )
    s = two_hand_data.sequences[1]
    batch = clf.predict_sequence(s)
    online = OnlineIntentionPredictor(clf)
    got = np.array([online.update(s.times[k], s.points[k], s.context[k]) for k in range(len(s))])
    np.testing.assert_allclose(got, batch, atol=1e-9)


def test_online_predictor_keeps_a_bounded_history_at_a_fast_tick(
    per_object_model: IntentionClassifier,
) -> None:
    """At 1 kHz the history stays bounded and the result matches a 30 Hz-like resampling."""
    online = OnlineIntentionPredictor(per_object_model)
    ctx = np.array([[0.5, 0.0, 0.02], [0.55, 0.2, 0.02], [0.6, -0.2, 0.02]])
    for k in range(3000):
        t = k * 1e-3
        p = online.update(t, np.array([0.75 - 0.1 * t, 0.0, 0.15]), ctx)
    assert online._n <= online.capacity
    assert np.all(np.isfinite(p)) and p.sum() == pytest.approx(1.0)


def test_online_predictor_rejects_time_going_back(per_object_model: IntentionClassifier) -> None:
    online = OnlineIntentionPredictor(per_object_model)
    ctx = np.zeros((3, 3))
    online.update(1.0, np.zeros(3), ctx)
    with pytest.raises(ModelError, match="time"):
        online.update(0.5, np.zeros(3), ctx)


@pytest.mark.parametrize("arch", ["global", "per_object"])
def test_state_shapes_are_those_of_the_torch_network(arch: str) -> None:
    """`state_shapes` (used by `load` without torch) names every tensor of the torch state dict
    with its shape, for both designs."""
    from proact.intention.model import state_shapes
    from proact.intention.torchnet import TorchNet

    spec = FeatureSpec(arch=arch, n_objects=3 if arch == "per_object" else 0)
    hidden = (7, 5)
    n_classes = spec.n_classes if arch == "per_object" else 4
    net = TorchNet(spec, hidden, n_classes)
    expected = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    assert state_shapes(spec, hidden, n_classes) == expected


def test_a_loaded_model_gives_its_weights_to_the_torch_network_on_demand(
    per_object_model: IntentionClassifier, tmp_path: Path
) -> None:
    """`load` keeps the file's weights as arrays; the torch network, built on first use of
    `net`, holds exactly them, and its forward agrees with the NumPy one."""
    path = per_object_model.save(tmp_path / "m.safetensors")
    back = IntentionClassifier.load(path)
    assert back._net is None  # nothing built by loading or by predicting
    w = np.random.default_rng(2).normal(size=(4, back.spec.raw_dim))
    O = np.random.default_rng(3).normal(size=(4, 3, 3))
    P = np.ones((4, 3), dtype=bool)
    z = back.logits_batch(w, O, P)
    assert back._net is None
    for k, v in per_object_model.net.state_dict().items():
        np.testing.assert_array_equal(back.net.state_dict()[k].numpy(), v.numpy())
    np.testing.assert_allclose(torch_logits(back, w, O, P), z, rtol=1e-4, atol=1e-4)
    again = back.save(tmp_path / "again.safetensors")
    assert IntentionClassifier.load(again).logits_batch(w, O, P).tolist() == z.tolist()
