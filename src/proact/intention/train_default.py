"""Rebuild the default container-task classifier shipped in `proact/intention/data/`.

    proact train [--method pgd] [--seed N] [--out DIR | --overwrite-default]

The paper's data regime: 2 simulated workers x 2 trials, each trial on its own random block
layout (`proact.human.population`, data seed `--seed`). The method is PGD adversarial
training by default (`--method`): in the intention study (`proact.experiments.intention`) it
matched every other method on clean unseen workers and layouts (100 % final decisions,
~1.1 s median lead) and was the most robust to 1 cm keypoint noise (97.5 % vs 37.5 % plain,
50.8 % IADA) and on recorded real motion (2.9 % false-alarm frames vs 33 % plain). Writes
`container_default.safetensors` and its JSON sidecar. Deterministic: the same seed gives the
same file. About 2 minutes on one core (IADA: ~5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from proact.intention.config import Method, TrainConfig
from proact.intention.experts import SimulatedExpert
from proact.intention.model import IntentionClassifier
from proact.intention.task_data import CONTAINER_CLASSES, container_dataset, container_spec
from proact.intention.train import train

__all__ = ["DEFAULT_MODEL", "default_config", "load_default", "train_default"]

DEFAULT_MODEL = Path(__file__).parent / "data" / "container_default.safetensors"


def default_config() -> TrainConfig:
    """The training configuration of the shipped model."""
    return TrainConfig(features=container_spec(), epochs=40, stride=2)


def train_default(seed: int = 0, out: Path | None = None, method: Method = "pgd") -> Path:
    """Train the default model and save it to `out` (default: the packaged file)."""
    from proact.human.population import sample_population
    from proact.intention.iada import IADALog  # imports torch: only when training

    rng = np.random.default_rng(seed)
    workers = sample_population(2, rng)
    data = container_dataset(workers, 2, rng)
    log = IADALog()
    clf = train(
        data,
        method,
        expert=SimulatedExpert(len(CONTAINER_CLASSES)),
        seed=seed,
        config=default_config(),
        log=log,
    )
    clf.training["data"] = f"2 simulated workers x 2 trials, data seed {seed}"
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
