"""proact.intention: who reaches for what - the paper's intention classifier (section III-B).

    from proact.intention import IntentionDataset, train, IntentionClassifier
    clf = train(dataset, method="iada", expert=SimulatedExpert(13), seed=0)
    probs = clf.predict_proba(Window(times, wrist_xyz, block_positions))
    clf.save("model.safetensors"); IntentionClassifier.load("model.safetensors")
    online = OnlineIntentionPredictor(clf); online.update(t, keypoints, block_positions)

Modules: `features` (windows, object-relative affine features), `dataset`, `model`
(classifier, files, online predictor), `config` (`TrainConfig`, `IADAConfig`), `train`
(picks plain / noise / pgd / iada), `fit` (one supervised pass: plain, noise, PGD), `iada`
(probe -> attack -> ask -> augment -> retrain), `verify` (IBP, CROWN, MILP), `experts`,
`goal_inference` (training-free baseline), `evaluate`, `task_data` (container-task data from
the simulated workers), `synthetic` (a tiny stand-in generator for tests), `train_default`
(the shipped model).
"""

from proact.intention.config import IADAConfig, TrainConfig
from proact.intention.dataset import IntentionDataset, Sequence, WindowSet
from proact.intention.experts import (
    Expert,
    InteractiveExpert,
    Query,
    ReferenceSetExpert,
    SimulatedExpert,
)
from proact.intention.features import FeatureSpec
from proact.intention.goal_inference import GoalInference, GoalInferenceConfig
from proact.intention.model import IntentionClassifier, OnlineIntentionPredictor, Window
from proact.intention.train import train

__all__ = [
    "Expert",
    "FeatureSpec",
    "GoalInference",
    "GoalInferenceConfig",
    "IADAConfig",
    "IADALog",
    "IntentionClassifier",
    "IntentionDataset",
    "InteractiveExpert",
    "OnlineIntentionPredictor",
    "Query",
    "ReferenceSetExpert",
    "Sequence",
    "SimulatedExpert",
    "TrainConfig",
    "Window",
    "WindowSet",
    "train",
]


def __getattr__(name: str) -> object:
    """`IADALog` on first use: `proact.intention.iada` imports torch, which the simulation,
    importing this package for the NumPy classifier, must not pay for."""
    if name == "IADALog":
        from proact.intention.iada import IADALog

        return IADALog
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
