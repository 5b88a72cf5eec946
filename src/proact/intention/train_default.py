"""Rebuild the default container-task classifier shipped in `proact/intention/data/`.

    proact train [--method pgd] [--seed N] [--out DIR | --overwrite-default]

The paper's data regime: 2 simulated workers x 2 trials, each trial on its own random block
layout (`proact.human.population`). The workers come from the *tuning* stream (data seed
`TUNING_DATA_SEED + seed`, the stream of population_seed 1000), never from the evaluation
population (population_seed 0). Every trial's keypoints pass the closed loop's simulated
sensor and people tracker (`task_data.perceive_sequence`), so the network is trained on the
kind of windows it sees in every simulated episode. IADA's expert (`--method iada`) is
`ProcessExpert` (it relabels from the generating process). The method is PGD adversarial
training (`DEFAULT_METHOD`): measured on tuning workers (population_seed 1000, layouts 9000+),
IADA with the relabelling expert did not beat it (closed-loop reach recall 0.875 vs 0.917,
mean lead 0.72 vs 0.87 s, offline final decisions 81 % vs 92 %), so the paper's rule "ship
IADA if it is better" keeps PGD. The early-prediction weight (`TrainConfig.early_weight`) is
off in the recipe (it was not measured to help in time). Writes
`container_default.safetensors` and its JSON sidecar. Deterministic: the same seed gives the
same file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from proact.intention.config import Method, TrainConfig
from proact.intention.dataset import IntentionDataset
from proact.intention.experts import ProcessExpert
from proact.intention.model import IntentionClassifier
from proact.intention.task_data import (
    CONTAINER_CLASSES,
    CONTROL_DT,
    container_dataset,
    container_spec,
)
from proact.intention.train import train

__all__ = [
    "DEFAULT_METHOD",
    "DEFAULT_MODEL",
    "TUNING_DATA_SEED",
    "default_config",
    "default_data",
    "load_default",
    "train_default",
]

DEFAULT_MODEL = Path(__file__).parent / "data" / "container_default.safetensors"
TUNING_DATA_SEED = 1000  # the tuning population's seed: training never sees evaluation workers
DEFAULT_METHOD: Method = "pgd"


def default_config() -> TrainConfig:
    """The training configuration of the shipped model."""
    return TrainConfig(features=container_spec(), epochs=40, stride=2)


def default_data(seed: int = 0) -> IntentionDataset:
    """The shipped model's training data: 2 tuning workers x 2 trials, perceived, at the
    control tick (`task_data.CONTROL_DT`), data seed TUNING_DATA_SEED + `seed`."""
    from proact.human.population import sample_population

    rng = np.random.default_rng(TUNING_DATA_SEED + seed)
    workers = sample_population(2, rng)
    return container_dataset(workers, 2, rng, dt=CONTROL_DT, perceived=True)


def train_default(seed: int = 0, out: Path | None = None, method: Method = DEFAULT_METHOD) -> Path:
    """Train the default model and save it to `out` (default: the packaged file)."""
    from proact.intention.iada import IADALog  # imports torch: only when training

    data = default_data(seed)
    log = IADALog()
    clf = train(
        data,
        method,
        expert=ProcessExpert(len(CONTAINER_CLASSES)),
        seed=seed,
        config=default_config(),
        log=log,
    )
    clf.training["data"] = (
        f"2 simulated workers x 2 trials, perceived (sensor + tracker), "
        f"data seed {TUNING_DATA_SEED + seed}"
    )
    path = out if out is not None else DEFAULT_MODEL
    return clf.save(path)


def load_default() -> IntentionClassifier:
    """The shipped container-task classifier (ModelError if the file is missing or bad)."""
    return IntentionClassifier.load(DEFAULT_MODEL)


def main(argv: list[str] | None = None) -> None:
    """`python -m proact.intention.train_default ...`: a thin wrapper of ``proact train ...``
    (the same options: --method, --seed, --out DIR, --overwrite-default)."""
    import sys

    from proact.cli import app

    app(["train", *(sys.argv[1:] if argv is None else argv)], prog_name="proact")


if __name__ == "__main__":
    main()
