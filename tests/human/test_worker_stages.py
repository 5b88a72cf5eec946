"""The simulated worker's stage machine and geometry: one handler per stage, all reachable."""

from __future__ import annotations

import dataclasses
from typing import get_args

import numpy as np
import pytest

from proact.human import worker as worker_module
from proact.human.body import keypoint_index
from proact.human.worker import SimulatedWorker, Stage, WorkerGeometry, WorkerParams
from proact.sim.ideal import IdealRobot, IdealWorld
from proact.sim.rollout import rollout

from .worker_helpers import LAYOUT


def test_every_stage_has_exactly_one_handler() -> None:
    """The stage table's keys are the `Stage` literal; the timed stages are stages."""
    assert set(worker_module._STAGES) == set(get_args(Stage))
    assert worker_module._TIMED <= set(get_args(Stage))


def test_every_stage_is_reached_by_disturbed_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    """Workers with every disturbance on, in both modes, run every stage's handler (the
    rest stage: once done, while the world goes on)."""
    seen: set[str] = set()
    table = dict(worker_module._STAGES)
    for name, handler in table.items():

        def counted(w, view, st, _h=handler, _n=name):  # type: ignore[no-untyped-def]
            seen.add(_n)
            return _h(w, view, st)

        monkeypatch.setitem(worker_module._STAGES, name, counted)
    p = WorkerParams(
        p_change_mind=0.5, p_early_start=0.5, p_touch=0.5, p_wrong_block=0.5, p_hesitate=0.5
    )
    for mode in ("proactive", "baseline"):
        for seed in range(2):
            rng = np.random.default_rng(seed)
            w = SimulatedWorker(p, mode)  # type: ignore[arg-type]
            first = w.reset(rng)
            bot = IdealRobot(mode=mode, seed=seed)  # type: ignore[arg-type]
            world = IdealWorld(bot, LAYOUT, first.keypoints[1], blocks=(1, 2, 3, 4, 7))
            after_done = 0
            for tick in rollout(world, w, 1.0 / 30.0, range(1, 6000)):
                after_done += tick.step.done
                if after_done > 3:
                    break
    assert seen == set(get_args(Stage))


def test_geometry_is_frozen_and_places_the_hands() -> None:
    """`WorkerGeometry` cannot be changed in place; a worker given another one rests its
    hands where that geometry says (x from the mid-hip, height above the table)."""
    g = WorkerGeometry()
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.rest_height = 0.1  # type: ignore[misc]
    params = WorkerParams(sway_sd=0.0, free_arm_sd=0.0)
    for geom in (g, dataclasses.replace(g, rest_height=0.08, rest_forward=0.2)):
        k = SimulatedWorker(params, geometry=geom).reset(np.random.default_rng(0)).keypoints
        wrist = k[keypoint_index("r_wrist")]
        assert wrist[2] == pytest.approx(geom.rest_height, abs=1e-9)
        assert wrist[0] == pytest.approx(params.stand_x - geom.rest_forward, abs=1e-9)
