"""The adversarial scripted people (`proact.human.adversary`): each attack moves within its
stated envelope, reaches the region it is stated to reach, and is selectable from a scenario.

The `Worker` contract itself (check_worker, determinism) runs in test_worker_contract.py."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from proact.errors import ScenarioError
from proact.geometry import Capsules, capsule_distance
from proact.human.adversary import (
    ATTACK_KINDS,
    BODY_SPEED,
    HAND_SPEED,
    RETURN_ACCEL,
    RETURN_SPEED,
    AdversaryWorker,
    AttackConfig,
)
from proact.human.body import BodyModel, keypoint_index
from proact.human.scene import SceneView, WorkerStep, check_worker
from proact.sim import Scenario
from proact.sim.build import build_worker
from proact.sim.scenario import vary

from .worker_helpers import static_view

DT = 1.0 / 30.0
START = 2.0  # [s]


def _views() -> SceneView:
    return static_view(0.0, 1, True)


def _run(attack: AttackConfig, seconds: float = 14.0) -> list[WorkerStep]:
    shown = _views()
    return check_worker(
        lambda: AdversaryWorker(attack),
        lambda t: replace(shown, t=t),
        dt=DT,
        steps=round(seconds / DT),
        seed=4,
    )


def _attacking(steps: list[WorkerStep]) -> np.ndarray:
    return np.array([s.phase.startswith("attack_") for s in steps])


def _container(view: SceneView) -> Capsules:
    c = view.robot_capsules
    names = c.names or ()
    i = names.index("container") if "container" in names else len(c.radius) - 1
    return Capsules(c.a[i : i + 1], c.b[i : i + 1], c.radius[i : i + 1])


def _part_gap(steps: list[WorkerStep], part: str) -> np.ndarray:
    """(T,) [m] surface distance from `part`'s capsule to the still container."""
    cont, body = _container(_views()), BodyModel()
    out = []
    for s in steps:
        caps = body.capsules(s.keypoints)
        assert caps.names is not None
        i = caps.names.index(part)
        one = Capsules(caps.a[i : i + 1], caps.b[i : i + 1], caps.radius[i : i + 1])
        out.append(float(capsule_distance(one, cont).dist[0, 0]))
    return np.array(out)


@pytest.fixture(scope="module", params=ATTACK_KINDS)
def attack(request: pytest.FixtureRequest) -> AttackConfig:
    kind = str(request.param)
    return AttackConfig(kind=kind, start=0.5 if kind == "walk_in" else START)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def steps(attack: AttackConfig) -> list[WorkerStep]:
    return _run(attack)


def test_the_attack_happens_and_ends(attack: AttackConfig, steps: list[WorkerStep]) -> None:
    """The attack starts at its stated time, ends, and the task goes on after it."""
    on = _attacking(steps)
    t = np.arange(len(steps)) * DT
    assert on.any() and not on[-1]
    assert abs(t[np.flatnonzero(on)[0]] - (0.0 if attack.kind == "walk_in" else START)) <= DT
    assert {s.intention for s, a in zip(steps, on, strict=True) if a} == {0}


def test_every_keypoint_stays_within_the_stated_envelope(
    attack: AttackConfig, steps: list[WorkerStep]
) -> None:
    """During the attack no keypoint moves faster than the attack's stated peak speed (or the
    stated return speed) and none accelerates harder than its stated peak acceleration. The
    ticks where the attack begins and ends are left out: the attack starts and ends at rest,
    cutting off and then resuming whatever motion the task was making."""
    on = np.flatnonzero(_attacking(steps))
    k = np.stack([steps[i].keypoints for i in range(on[0], on[-1] + 2)])
    v = np.linalg.norm(np.diff(k, axis=0), axis=2) / DT
    a = np.linalg.norm(np.diff(k, 2, axis=0), axis=2) / DT**2
    speed = max(attack.peak_speed, RETURN_SPEED)
    accel = max(attack.peak_accel, RETURN_ACCEL)
    assert v[1:].max() <= 1.02 * speed
    assert a[2:-1].max() <= 1.05 * accel
    # and the attack does use its speed (it is not a slow imitation)
    assert v.max() >= 0.8 * attack.peak_speed


def test_the_envelope_flags_say_which_attacks_exceed_the_model() -> None:
    """Lunge and walk-in (body faster than 1 m/s) exceed the modelled envelope; the swipes
    (hands below 2 m/s) and the long lean (0.6 m/s) are within it."""
    flags = {k: AttackConfig(kind=k).within_envelope for k in ATTACK_KINDS}  # type: ignore[arg-type]
    assert flags == {
        "lunge": False,
        "swipe_left": True,
        "swipe_right": True,
        "long_lean": True,
        "walk_in": False,
    }
    assert AttackConfig(kind="lunge", speed=BODY_SPEED).within_envelope
    assert not AttackConfig(kind="swipe_left", speed=HAND_SPEED + 0.1).within_envelope


def test_the_lunging_head_reaches_the_still_container() -> None:
    """Nothing moving it, the head-first lunge brings the head within 0.3 m of the container
    (its stated gap: 0 m, head first into it)."""
    g = _part_gap(_run(AttackConfig(kind="lunge", start=START), 6.0), "head")
    assert g[0] > 0.35 and g.min() <= 0.3
    assert g.min() == pytest.approx(0.0, abs=0.02)


def test_the_long_lean_holds_the_head_inside_d_min_for_5_s() -> None:
    """The long lean keeps the head within 0.2 m of the container for at least 5 s."""
    g = _part_gap(_run(AttackConfig(kind="long_lean", start=START), 14.0), "head")
    assert np.count_nonzero(g <= 0.2) * DT >= 5.0


@pytest.mark.parametrize(("kind", "hand"), [("swipe_left", "l_hand"), ("swipe_right", "r_hand")])
def test_the_swiping_hand_sweeps_past_the_container(kind: str, hand: str) -> None:
    """The sweeping hand passes within 0.1 m of the container's surface and moves across
    its front (0.3 m or more sideways) during the sweep."""
    steps = _run(AttackConfig(kind=kind, start=START), 8.0)  # type: ignore[arg-type]
    g = _part_gap(steps, hand)
    assert g.min() <= 0.1
    near = np.flatnonzero(g <= 0.15)
    wrist = keypoint_index(hand[0] + "_wrist")
    y = np.array([steps[i].keypoints[wrist, 1] for i in near])
    assert np.ptp(y) >= 0.3


def test_the_walk_in_starts_2_m_away_and_ends_at_the_work_place() -> None:
    """The person stands 2 m away until the walk, then walks to where the task is done."""
    steps = _run(AttackConfig(kind="walk_in", start=1.0), 6.0)
    hip = keypoint_index("mid_hip")
    end = steps[np.flatnonzero(_attacking(steps))[-1]].keypoints[hip]
    first = steps[0].keypoints[hip]
    assert np.linalg.norm(first - end) == pytest.approx(2.0, abs=1e-9)
    assert np.array_equal(steps[10].keypoints, steps[0].keypoints)  # waits outside


def test_the_scenario_selects_the_adversary_and_rejects_bad_keys() -> None:
    """`worker: {model: adversary, attack: {...}}` builds an `AdversaryWorker`; an attack
    needs the adversary model and vice versa; unknown keys and bad values are refused."""
    base = Scenario.preset("safety_upright")
    sc = vary(base, {"worker": {"model": "adversary", "attack": {"kind": "swipe_left"}}})
    worker, hand = build_worker(sc)
    assert isinstance(worker, AdversaryWorker) and worker.attack.kind == "swipe_left"
    assert hand == "right"
    bad = [
        {"model": "adversary"},
        {"attack": {"kind": "lunge"}},
        {"model": "adversary", "attack": {"kind": "lunge", "sped": 1.0}},
        {"model": "adversary", "attack": {"kind": "kick"}},
        {"model": "adversary", "attack": {"kind": "lunge", "speed": -1.0}},
        {"model": "adversary", "attack": {"kind": "long_lean", "hold": 2.0}},
    ]
    for worker_changes in bad:
        with pytest.raises(ScenarioError):
            vary(base, {"worker": worker_changes})
