"""Contract tests that every worker implementation passes (the Worker protocol of scene.py)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from proact.container import N_BLOCKS
from proact.human.adversary import AdversaryWorker, AttackConfig
from proact.human.body import KEYPOINTS
from proact.human.scene import (
    OTHER,
    SceneView,
    Worker,
    WorkerContractError,
    WorkerEvent,
    WorkerStep,
    check_worker,
)
from proact.human.scripted import ScriptedWorker
from proact.human.worker import SimulatedWorker, WorkerParams
from proact.sim.ideal import standalone_rollout

from .worker_helpers import LAYOUT, static_view


def _scripted() -> Worker:
    rng = np.random.default_rng(3)
    base = SimulatedWorker().reset(np.random.default_rng(0)).keypoints
    k = base[None] + 0.01 * np.cumsum(rng.standard_normal((90, 9, 3)), axis=0) / 10
    return ScriptedWorker(k, 1.0 / 30.0)


DISTURBED = WorkerParams(
    p_change_mind=0.5, p_early_start=0.5, p_touch=0.3, p_wrong_block=0.3, p_hesitate=0.5
)

WORKERS: dict[str, Callable[[], Worker]] = {
    "proactive": lambda: SimulatedWorker(WorkerParams(), "proactive"),
    "baseline": lambda: SimulatedWorker(WorkerParams(), "baseline"),
    "left_leaning": lambda: SimulatedWorker(
        WorkerParams(handedness="left", posture="proactive", stature=1.6), "proactive"
    ),
    "disturbed_baseline": lambda: SimulatedWorker(DISTURBED, "baseline"),
    "disturbed_proactive": lambda: SimulatedWorker(DISTURBED.model_copy(), "proactive"),
    "scripted": _scripted,
    "adversary_lunge": lambda: AdversaryWorker(AttackConfig(kind="lunge", start=1.5)),
    "adversary_swipe_left": lambda: AdversaryWorker(
        AttackConfig(kind="swipe_left", start=2.5, start_jitter=0.5)
    ),
    "adversary_walk_in": lambda: AdversaryWorker(AttackConfig(kind="walk_in", start=0.5)),
}


def _run(make: Callable[[], Worker], seed: int, t_max: float = 25.0) -> list[WorkerStep]:
    return standalone_rollout(
        make(),
        LAYOUT,
        np.random.default_rng(seed),
        blocks=(1, 2, 3, 4),
        t_max=t_max,
    )


@pytest.fixture(scope="module", params=sorted(WORKERS))
def name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module")
def runs(name: str) -> tuple[list[WorkerStep], list[WorkerStep], list[WorkerStep]]:
    make = WORKERS[name]
    return _run(make, 11), _run(make, 11), _run(make, 12)


def test_implements_protocol(name: str) -> None:
    """Every worker is a `Worker` (reset(rng), step(view, dt))."""
    assert isinstance(WORKERS[name](), Worker)


def test_keypoints_shape_and_finite(runs: tuple[list[WorkerStep], ...]) -> None:
    """Every step has finite (9, 3) keypoints in the world frame, within the workspace."""
    for s in runs[0]:
        assert s.keypoints.shape == (len(KEYPOINTS), 3)
        assert np.isfinite(s.keypoints).all()
    k = np.stack([s.keypoints for s in runs[0]])
    assert (k[..., 0] > 0.3).all() and (k[..., 0] < 2.2).all()  # across the table, on +x
    assert (k[..., 2] > -0.6).all() and (k[..., 2] < 1.2).all()


def test_intention_labels_valid(runs: tuple[list[WorkerStep], ...]) -> None:
    """Intention is 0 or a block number 1..12; never a block that is held or inserted."""
    for s in runs[0]:
        assert s.intention == OTHER or 1 <= s.intention <= N_BLOCKS
        if s.held_block is not None:
            assert s.intention == OTHER


def test_same_seed_same_trajectory_bit_for_bit(runs: tuple[list[WorkerStep], ...]) -> None:
    """reset(rng) with the same seed reproduces keypoints, labels and events exactly."""
    a, b, _ = runs
    assert len(a) == len(b)
    assert np.array_equal(np.stack([s.keypoints for s in a]), np.stack([s.keypoints for s in b]))
    assert [s.intention for s in a] == [s.intention for s in b]
    assert [s.events for s in a] == [s.events for s in b]


def test_other_seed_other_trajectory(name: str, runs: tuple[list[WorkerStep], ...]) -> None:
    """A different seed gives a different trajectory (except the deterministic scripted one)."""
    a, _, c = runs
    n = min(len(a), len(c))
    same = np.array_equal(
        np.stack([s.keypoints for s in a[:n]]), np.stack([s.keypoints for s in c[:n]])
    )
    assert same == (name == "scripted")


def test_reset_restarts_the_episode(name: str) -> None:
    """A second reset with a fresh generator of the same seed starts the same episode again."""
    w = WORKERS[name]()
    first = standalone_rollout(w, LAYOUT, np.random.default_rng(5), blocks=(7,), t_max=3.0)
    again = standalone_rollout(w, LAYOUT, np.random.default_rng(5), blocks=(7,), t_max=3.0)
    assert np.array_equal(
        np.stack([s.keypoints for s in first]), np.stack([s.keypoints for s in again])
    )


def _views() -> Callable[[float], SceneView]:
    """The container turned away for 2 s, then showing surface 1, settled."""
    away = static_view(0.0, None, False)
    shown = static_view(0.0, 1, True)

    def at(t: float) -> SceneView:
        return replace(away if t < 2.0 else shown, t=t)

    return at


def test_every_worker_passes_check_worker(name: str) -> None:
    """The shipped contract checker accepts every worker implementation."""
    steps = check_worker(WORKERS[name], _views(), steps=240, seed=3)
    assert len(steps) == 241


class _GlobalRandomWorker:
    """Breaks the contract: draws from a global generator, not from reset's."""

    _shared = np.random.default_rng(0)

    def reset(self, rng: np.random.Generator) -> WorkerStep:
        return WorkerStep(np.zeros((9, 3)), OTHER, "idle")

    def step(self, view: SceneView, dt: float) -> WorkerStep:
        return WorkerStep(self._shared.normal(size=(9, 3)), OTHER, "idle")


class _NanWorker(_GlobalRandomWorker):
    def step(self, view: SceneView, dt: float) -> WorkerStep:
        k = np.zeros((9, 3))
        k[4, 0] = np.nan
        return WorkerStep(k, OTHER, "idle")


class _LateEventWorker(_GlobalRandomWorker):
    def step(self, view: SceneView, dt: float) -> WorkerStep:
        return WorkerStep(np.zeros((9, 3)), 13, "idle", (WorkerEvent("grasp", -5.0, 1),))


@pytest.mark.parametrize(
    ("worker", "match"),
    [
        (_GlobalRandomWorker, "same seed"),
        (_NanWorker, "non-finite"),
        (_LateEventWorker, "intention"),
    ],
)
def test_check_worker_catches_broken_workers(worker: type, match: str) -> None:
    """Global random state, a partly-NaN keypoint row and bad labels are all reported."""
    with pytest.raises(WorkerContractError, match=match):
        check_worker(worker, _views(), steps=10)
