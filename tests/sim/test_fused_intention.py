"""The intention stage with the reach cue (`proact.sim.system.FusedIntention`): what it is
built from, what it leaves alone, and how the scenario carries its settings."""

from __future__ import annotations

import numpy as np

from proact.intention.cue import ReachCue, ReachCueConfig
from proact.intention.model import OnlineIntentionPredictor
from proact.intention.train_default import load_default
from proact.sim import Scenario
from proact.sim.build import build_intention
from proact.sim.system import FusedIntention, ModelIntention, WorkerTruth
from proact.task import ProgressTracker, container_task

DT = 0.09  # [s]


def _scene() -> tuple[np.ndarray, np.ndarray]:
    """Keypoints (9, 3) of a worker standing still and the 12 blocks on the table [m]."""
    kp = np.array(
        [
            [0.0, 0.0, 1.6],
            [0.0, 0.0, 1.45],
            [0.0, -0.18, 1.42],
            [0.25, -0.2, 1.2],
            [0.4, -0.15, 1.0],
            [0.0, 0.18, 1.42],
            [0.25, 0.2, 1.2],
            [0.4, 0.15, 1.0],
            [0.0, 0.0, 0.95],
        ]
    )
    blocks = np.array([[0.6, -0.3 + 0.05 * i, 0.8] for i in range(12)])
    return kp, blocks


def test_build_fuses_only_when_enabled_and_for_the_proactive_system() -> None:
    """The proactive system gets the fused stage (the default), a plain network with the cue
    off, and the oracle and baseline never a cue."""
    progress = ProgressTracker(container_task())
    sc = Scenario(system="proactive")
    assert isinstance(build_intention(sc, WorkerTruth(), progress), FusedIntention)
    off = sc.with_changes({"reach_cue": {"enabled": False}})
    assert isinstance(build_intention(off, WorkerTruth(), progress), ModelIntention)
    assert not isinstance(
        build_intention(Scenario(system="oracle"), WorkerTruth(), progress), FusedIntention
    )
    assert build_intention(Scenario(system="baseline"), WorkerTruth(), progress) is None


def test_still_worker_gets_the_networks_probabilities() -> None:
    """With a worker standing still the fused stage returns what the network alone returns,
    frame by frame."""
    clf = load_default()
    net = ModelIntention(OnlineIntentionPredictor(clf))
    graph = container_task()
    fused = FusedIntention(
        ModelIntention(OnlineIntentionPredictor(clf)), ReachCue(), graph, ProgressTracker(graph)
    )
    kp, blocks = _scene()
    for k in range(20):
        p = net.update(k * DT, kp, blocks)
        q = fused.update(k * DT, kp, blocks)
        np.testing.assert_allclose(q, p, atol=1e-12)


def test_candidates_follow_the_believed_task_state() -> None:
    """All 12 blocks at the start; once block 1 is believed in, only the rest of surface 1
    (one surface at a time)."""
    graph = container_task()
    progress = ProgressTracker(graph)
    clf = load_default()
    fused = FusedIntention(
        ModelIntention(OnlineIntentionPredictor(clf)), ReachCue(), graph, progress
    )
    assert fused.candidates(progress.state).all()
    progress.update(1)
    want = np.zeros(12, dtype=bool)
    want[1:3] = True
    np.testing.assert_array_equal(fused.candidates(progress.state), want)


def test_scenario_dump_keeps_a_default_cue_out() -> None:
    """A default cue is not written into the scenario's dump (episode metas stay as before);
    a changed one is, and reads back."""
    sc = Scenario()
    assert "reach_cue" not in sc.model_dump()
    changed = sc.with_changes({"reach_cue": {"gain": 3.0}})
    dump = changed.model_dump()
    assert dump["reach_cue"]["gain"] == 3.0
    assert Scenario.model_validate(dump).reach_cue == ReachCueConfig(gain=3.0)
