"""The simulation never imports torch: it runs the intention classifier as a NumPy forward
pass, and a study's worker processes would otherwise pay seconds each to start."""

from __future__ import annotations

import os
import subprocess
import sys

CODE = """
import sys
import numpy as np
import proact.experiments.runner
from proact.sim import Scenario
from proact.sim.build import build_episode
from proact.sim.episode import run
demo = Scenario.preset("demo")
short = Scenario.model_validate({**demo.model_dump(), "time_limit": 1.0})
episode = build_episode(short, np.random.default_rng(0))
run(episode, seed=0)
print("torch" in sys.modules)
"""


def test_building_and_running_an_episode_does_not_import_torch() -> None:
    """A demo episode with the shipped classifier, built and run for 1 s in a fresh process,
    leaves torch unimported."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    res = subprocess.run(
        [sys.executable, "-c", CODE], capture_output=True, text=True, timeout=300, env=env,
        check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "False"
