"""The `HumanEstimate` contract, checked on every estimator (KeypointFilter, PeopleTracker)
over arbitrary fault histories (hypothesis), and `check_estimate` itself."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.errors import PerceptionError
from proact.geometry import Capsules
from proact.human.body import PARTS
from proact.human.estimate import HumanEstimate, base_part, check_estimate, person_part
from proact.perception.filter import KeypointFilter
from proact.perception.multi import PeopleTracker
from proact.perception.sources import RawFrame
from tests.perception.test_filter import POSE

DT = 1.0 / 30.0
ESTIMATORS: dict[str, Callable[[], KeypointFilter | PeopleTracker]] = {
    "filter": KeypointFilter,
    "people": PeopleTracker,
}
KINDS = ("good", "good", "good", "nan_row", "inf_value", "jump", "all_nan", "skip", "ghost",
         "ghost_first", "far")  # fmt: skip


def body_at(t: float) -> np.ndarray:
    """A plausible moving body: swaying trunk, the right wrist reaching at up to ~1 m/s."""
    kp = POSE + np.array([0.05 * np.sin(1.3 * t), 0.03 * np.sin(0.7 * t), 0.0])
    kp[4] += np.array([-0.15 * np.sin(3.0 * t), 0.05 * np.cos(3.0 * t), 0.0])
    return kp


def frame_of(kind: str, t: float, row: int, size: float) -> RawFrame | None:
    kp = body_at(t)
    ghost = kp + np.array([0.5 + 0.5 * abs(size) / 3.0, 0.0, 0.0])
    if kind == "skip":
        return None
    if kind == "nan_row":
        kp[row] = np.nan
    elif kind == "inf_value":
        kp[row, row % 3] = np.inf if size > 0 else -np.inf
    elif kind == "jump":
        kp[row] += np.array([size, 0.0, 0.0]) * 0.1
    elif kind == "all_nan":
        kp[:] = np.nan
    elif kind == "far":
        kp[row] += 3.0
    elif kind == "ghost":
        return RawFrame(t, kp, others=(ghost,))
    elif kind == "ghost_first":
        return RawFrame(t, ghost, others=(kp,))
    return RawFrame(t, kp)


histories = st.lists(
    st.tuples(
        st.sampled_from(KINDS),
        st.floats(0.01, 0.6),  # gap to the next frame [s]
        st.integers(0, 8),
        st.floats(-3.0, 3.0),
    ),
    min_size=1,
    max_size=40,
)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
@settings(max_examples=40, deadline=None)
@given(history=histories, ahead=st.floats(0.0, 0.3))
def test_contract_holds_over_any_fault_history(
    name: str, history: list[tuple[str, float, int, float]], ahead: float
) -> None:
    """After every frame of any mix of faults (NaN/inf values, jumps, 3 m first sightings,
    ghosts in either order, gaps up to 0.6 s): the estimate at now and at now + ahead (the
    command's time) holds the contract: nothing NaN, every part of the worker present
    whenever valid, not valid only before a person is tracked."""
    f = ESTIMATORS[name]()
    t = 0.0
    tracked = False
    for kind, gap, row, size in history:
        fr = frame_of(kind, t, row, size)
        if fr is not None:
            f.update(fr)
        for te in (t, t + ahead):
            est = f.estimate(te)
            check_estimate(est)
            tracked |= est.valid
            assert est.valid == tracked  # once tracked, never "no human" again
        t += gap


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
@settings(max_examples=40, deadline=None)
@given(history=histories, steps=st.lists(st.floats(0.0, 0.5), min_size=2, max_size=8))
def test_bounds_never_shrink_while_no_data_arrive(
    name: str, history: list[tuple[str, float, int, float]], steps: list[float]
) -> None:
    """After any history, estimates at non-decreasing times with no frame in between have
    non-decreasing position and velocity bounds for every part (the region grows honestly)."""
    f = ESTIMATORS[name]()
    t = 0.0
    for kind, gap, row, size in history:
        fr = frame_of(kind, t, row, size)
        if fr is not None:
            f.update(fr)
        t += gap
    prev: HumanEstimate | None = None
    for dt in steps:
        t += dt
        est = f.estimate(t)
        check_estimate(est)
        if prev is not None and prev.valid:
            assert est.capsules.names == prev.capsules.names
            assert (est.pos_bound >= prev.pos_bound).all()
            assert (est.vel_bound >= prev.vel_bound).all()
        prev = est


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_nothing_seen_says_so(name: str) -> None:
    """No data, or only NaN / implausible data: not valid, lost, no capsules."""
    f = ESTIMATORS[name]()
    assert not f.estimate(0.0).valid
    f.update(RawFrame(0.0, np.full((9, 3), np.nan)))
    f.update(RawFrame(DT, np.full((9, 3), 1e6)))  # nowhere near the cell
    est = f.estimate(DT)
    assert not est.valid and est.lost and len(est.capsules) == 0
    check_estimate(est)


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_a_part_never_seen_is_placed_from_the_body_model(name: str) -> None:
    """The nose occluded from the start: the head is present, its planning centre above the
    neck, its safety ball covering any nose of a 1.50-2.00 m person."""
    f = ESTIMATORS[name]()
    kp = POSE.copy()
    kp[0] = np.nan
    for i in range(5):
        f.update(RawFrame(i * DT, kp))
    est = f.estimate(4 * DT)
    check_estimate(est)
    names = est.capsules.names
    assert names is not None
    h = names.index("head")
    assert est.capsules.b[h][2] > POSE[1][2] + 0.1  # planned above the neck
    assert est.safe_b is not None
    # Any nose within 0.28 m (0.14 x 2.00 m) of the neck lies in the ball.
    assert est.pos_bound[h] >= 0.28 - np.linalg.norm(est.safe_b[h] - POSE[1])


def test_check_estimate_names_the_broken_clauses() -> None:
    """A good estimate passes; one missing a part, holding a NaN, or invalid with capsules
    raises PerceptionError naming the fault."""
    f = KeypointFilter()
    for i in range(4):
        f.update(RawFrame(i * DT, POSE))
    good = f.estimate(3 * DT)
    check_estimate(good)
    no_head = good.parts([p for p in PARTS if p != "head"])
    with pytest.raises(PerceptionError, match="lacks parts"):
        check_estimate(no_head)
    c = good.capsules
    nan_vel = np.array(good.vel_a)
    nan_vel[0, 0] = np.nan
    broken = HumanEstimate(c, nan_vel, good.vel_b, good.pos_bound, good.vel_bound, True)
    with pytest.raises(PerceptionError, match="vel_a is not finite"):
        check_estimate(broken)
    ghost = HumanEstimate(c, good.vel_a, good.vel_b, good.pos_bound, good.vel_bound, False)
    with pytest.raises(PerceptionError, match="invalid estimate holds capsules"):
        check_estimate(ghost)
    check_estimate(HumanEstimate.none())


def test_defaults_keep_one_centre_for_planning_and_safety() -> None:
    """Built without safe centres (ground truth, old callers), the safety balls are the
    capsules, plan_bound is pos_bound and for_safety() is the estimate itself; with them,
    for_safety() puts the capsules on the safety centres and plan_bound covers both."""
    caps = Capsules(np.zeros((1, 3)), np.ones((1, 3)), np.array([0.1]), ("head",))
    e = HumanEstimate(caps, np.zeros((1, 3)), np.zeros((1, 3)), [0.05], [0.1], True)
    assert e.safe_capsules is e.capsules and e.for_safety() is e
    assert e.plan_bound is e.pos_bound and not e.lost and e.n_people == 1
    s = HumanEstimate(caps, np.zeros((1, 3)), np.zeros((1, 3)), [0.05], [0.1], True,
                      safe_a=np.array([[0.0, 0.0, 0.2]]), safe_b=np.ones((1, 3)))  # fmt: skip
    np.testing.assert_allclose(s.for_safety().capsules.a, [[0.0, 0.0, 0.2]])
    assert s.plan_bound[0] == pytest.approx(0.25)


def test_parts_keeps_every_persons_parts_of_the_named_kinds() -> None:
    names = (*PARTS, *(person_part(p, 1) for p in PARTS))
    n = len(names)
    caps = Capsules(np.zeros((n, 3)), np.ones((n, 3)), np.full(n, 0.1), names)
    e = HumanEstimate(caps, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros(n), True,
                      person=np.repeat([0, 1], len(PARTS)))  # fmt: skip
    sub = e.parts(["head", "torso"])
    assert sub.capsules.names == ("head", "torso", "head#1", "torso#1")
    assert sub.person is not None and sub.person.tolist() == [0, 0, 1, 1]
    assert base_part("l_hand#2") == "l_hand"
    check_estimate(e)
