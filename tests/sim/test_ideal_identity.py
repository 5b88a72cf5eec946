"""`standalone_rollout` (the intention training data's generator) is bit-identical to before.

`tests/data/ideal_rollouts.json` holds a SHA-256 per rollout (keypoints, intentions, phases,
events, held blocks, done flags, and the generator's state afterwards) for a few seeds, both
modes, a sampled population with disturbances on sampled layouts, block subsets, a robot
latency and an explicit `IdealRobot`. A change that moves these numbers on purpose records
them again (`python tests/sim/test_ideal_identity.py --record`) and says so.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from proact.human.population import sample_population
from proact.human.scene import WorkerStep
from proact.human.worker import SimulatedWorker, WorkerParams
from proact.layout import sample_block_layout
from proact.sim.ideal import IdealRobot, standalone_rollout

STORED_PATH = Path(__file__).parents[1] / "data" / "ideal_rollouts.json"


def _digest(steps: list[WorkerStep], rng: np.random.Generator) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.stack([s.keypoints for s in steps])).tobytes())
    for s in steps:
        h.update(repr((s.intention, s.phase, s.events, s.held_block, s.done)).encode())
    h.update(repr(rng.bit_generator.state).encode())  # what the caller draws next
    return h.hexdigest()[:32]


def _default(mode: str, seed: int, **kw: object) -> Callable[[], str]:
    def run() -> str:
        rng = np.random.default_rng(seed)
        layout = sample_block_layout(np.random.default_rng(100 + seed))
        w = SimulatedWorker(WorkerParams(), mode)  # type: ignore[arg-type]
        return _digest(standalone_rollout(w, layout, rng, **kw), rng)  # type: ignore[arg-type]

    return run


def _population(mode: str, seed: int) -> Callable[[], str]:
    """Like `proact.intention.task_data.container_dataset`: one generator for everything."""

    def run() -> str:
        rng = np.random.default_rng(seed)
        out = []
        for p in sample_population(3, rng, disturbances=True):
            layout = sample_block_layout(rng)
            out.append(_digest(standalone_rollout(SimulatedWorker(p, mode), layout, rng), rng))  # type: ignore[arg-type]
        return hashlib.sha256("".join(out).encode()).hexdigest()[:32]

    return run


def _explicit_robot() -> str:
    rng = np.random.default_rng(8)
    bot = IdealRobot(move_time=1.8, move_spread=0.3, seed=4, settle_time=0.1, mode="baseline")
    w = SimulatedWorker(WorkerParams(stature=1.6, handedness="left"), "baseline")
    layout = sample_block_layout(np.random.default_rng(9))
    return _digest(standalone_rollout(w, layout, rng, robot=bot, t_max=40.0), rng)


CASES: dict[str, Callable[[], str]] = {
    "proactive/seed0": _default("proactive", 0),
    "proactive/seed1": _default("proactive", 1),
    "baseline/seed0": _default("baseline", 0),
    "baseline/seed1": _default("baseline", 1),
    "proactive/latency": _default("proactive", 2, robot_latency=0.4, robot_move_spread=0.0),
    "baseline/blocks": _default("baseline", 3, blocks=(1, 2, 3, 10)),
    "proactive/blocks_dt": _default("proactive", 4, blocks=(5, 7, 8), dt=0.05, t_max=30.0),
    "population/proactive": _population("proactive", 5),
    "population/baseline": _population("baseline", 6),
    "explicit_robot": _explicit_robot,
}


def _stored() -> dict[str, str]:
    return dict(json.loads(STORED_PATH.read_text(encoding="utf-8")))


def test_every_case_has_a_stored_digest() -> None:
    """The stored set covers exactly the cases."""
    assert sorted(_stored()) == sorted(CASES)


@pytest.mark.parametrize("case", sorted(CASES))
def test_standalone_rollout_bit_identical(case: str) -> None:
    """Same worker, layout and seed: the same steps and generator state, bit for bit."""
    assert CASES[case]() == _stored()[case]


if __name__ == "__main__":
    if "--record" in sys.argv:
        STORED_PATH.write_text(
            json.dumps({k: f() for k, f in sorted(CASES.items())}, indent=1) + "\n",
            encoding="utf-8",
        )
        print(f"recorded {len(CASES)} digests in {STORED_PATH}")
