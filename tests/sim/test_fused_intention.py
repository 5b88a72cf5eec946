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
    assert "reach_cue" not in sc.model_dump(mode="json")  # as episode metas write it
    changed = sc.with_changes({"reach_cue": {"gain": 3.0}})
    dump = changed.model_dump()
    assert dump["reach_cue"]["gain"] == 3.0
    assert Scenario.model_validate(dump).reach_cue == ReachCueConfig(gain=3.0)


def _fused_in_state(done: list[int]) -> FusedIntention:
    graph = container_task()
    progress = ProgressTracker(graph)
    for b in done:
        progress.update(b)
    net = ModelIntention(OnlineIntentionPredictor(load_default()))
    return FusedIntention(net, ReachCue(), graph, progress)


def _release_inputs() -> tuple[np.ndarray, np.ndarray]:
    """Blocks 1-3 off the table (inserted, or 3 in the hand), the rest on it; a frame that
    puts 0.95 on block 5 (surface 2)."""
    _, blocks = _scene()
    blocks[0:3] = np.nan
    probs = np.full(13, 0.05 / 12)
    probs[5] = 0.95
    return blocks, probs


def test_a_reach_for_another_surface_releases_the_last_held_block() -> None:
    """Blocks 1 and 2 believed in, block 3 believed held and off the table: a moving hand and
    0.95 on a block of surface 2 on two frames release block 3 (its report was missed), on
    the second frame only."""
    fused = _fused_in_state([1, 2])
    fused.cue.gate = 1.0
    blocks, probs = _release_inputs()
    assert fused.released(3, blocks, probs) is None
    assert fused.released(3, blocks, probs) == 3


def test_no_release_without_every_condition() -> None:
    """No release for a still hand, a held block that is not the last of its surface, a held
    block seen on the table, a reach within the same surface, or the option off."""
    blocks, probs = _release_inputs()
    still = _fused_in_state([1, 2])
    still.cue.gate = 0.0
    assert [still.released(3, blocks, probs) for _ in range(4)] == [None] * 4
    early = _fused_in_state([1])  # blocks 2 and 3 both left: block 3 is not the last
    early.cue.gate = 1.0
    assert [early.released(3, blocks, probs) for _ in range(4)] == [None] * 4
    seen = _fused_in_state([1, 2])
    seen.cue.gate = 1.0
    on_table = blocks.copy()
    on_table[2] = [0.6, 0.0, 0.8]
    assert [seen.released(3, on_table, probs) for _ in range(4)] == [None] * 4
    same = _fused_in_state([1, 2])
    same.cue.gate = 1.0
    p_same = np.full(13, 0.05 / 12)
    p_same[3] = 0.95
    assert [same.released(3, blocks, p_same) for _ in range(4)] == [None] * 4
    off = _fused_in_state([1, 2])
    off.cue = ReachCue(ReachCueConfig(release=False))
    off.cue.gate = 1.0
    assert [off.released(3, blocks, probs) for _ in range(4)] == [None] * 4
