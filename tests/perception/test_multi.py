"""More than one person: a ghost or a second skeleton never takes over the worker's track."""

from __future__ import annotations

import numpy as np
import pytest

from proact.human.body import PARTS, BodyModel
from proact.human.estimate import check_estimate
from proact.perception.filter import KeypointFilter
from proact.perception.multi import PeopleTracker
from proact.perception.sources import RawFrame, SensorConfig, SimulatedSensor
from tests.perception.harness import DT, worker_motion

BODY = BodyModel()


def worker_error_over_bound(est_a: np.ndarray, est_b: np.ndarray, bound: np.ndarray,
                            kp: np.ndarray) -> float:  # fmt: skip
    """Largest (error - bound) [m] of the worker's parts against the true keypoints `kp`."""
    a, b, _ = BODY.segments(kp)
    e = np.maximum(np.linalg.norm(est_a - a, axis=1), np.linalg.norm(est_b - b, axis=1))
    return float((e - bound).max())


@pytest.mark.parametrize("distance", [0.5, 0.75, 1.0])
@pytest.mark.parametrize("estimator", ["people", "filter"])
def test_a_ghost_for_two_seconds_never_moves_the_worker_off_the_truth(
    distance: float, estimator: str
) -> None:
    """A ghost of the worker 0.5-1 m away for 2 s, listed before or after the worker's
    skeleton at random (the default sensor's faults on top): every tick, every worker part's
    safety ball holds the truth (and plan_bound around the planning centres, whose median
    error stays < 3 cm). With the PeopleTracker the ghost is a second person (an obstacle)
    while it lasts, and is forgotten after it vanished."""
    kp = worker_motion(1.75, 1.3, 3, t_max=12.0)
    rng = np.random.default_rng(int(distance * 100))
    sensor = SimulatedSensor(SensorConfig(), rng)
    f = PeopleTracker() if estimator == "people" else KeypointFilter()
    ang = rng.uniform(0, 2 * np.pi)
    offset = distance * np.array([np.cos(ang), np.sin(ang), 0.0])
    t_ghost = (3.0, 5.0)
    worst, worst_plan, two, after = -np.inf, -np.inf, 0, 0
    plan_err: list[np.ndarray] = []
    for i in range(len(kp) - 1):
        t = i * DT
        for fr in sensor.observe(t, kp[i]):
            if t_ghost[0] <= fr.stamp < t_ghost[1]:
                ghost = kp[round(fr.stamp / DT)] + offset + rng.normal(0, 0.01, (9, 3))
                pair = (fr.keypoints, ghost) if rng.random() < 0.5 else (ghost, fr.keypoints)
                fr = RawFrame(fr.stamp, pair[0], fr.arrival, (pair[1],))
            f.update(fr)
        if t < 1.0:
            continue
        est = f.estimate(t + DT)
        check_estimate(est)
        n = len(PARTS)
        assert est.capsules.names is not None and est.capsules.names[:n] == PARTS
        assert est.safe_a is not None and est.safe_b is not None
        over = worker_error_over_bound(est.safe_a[:n], est.safe_b[:n], est.pos_bound[:n], kp[i + 1])
        worst = max(worst, over)
        plan = worker_error_over_bound(
            est.capsules.a[:n], est.capsules.b[:n], est.plan_bound[:n], kp[i + 1]
        )
        worst_plan = max(worst_plan, plan)
        a, _, _ = BODY.segments(kp[i + 1])
        plan_err.append(np.linalg.norm(est.capsules.a[:n] - a, axis=1))
        two += int(est.n_people == 2)
        after += int(t > t_ghost[1] + 1.5 and est.n_people > 1)
    assert worst <= 0.0
    assert worst_plan <= 0.0  # plan_bound covers the truth around the planning centres
    assert np.median(plan_err) < 0.03
    assert after == 0  # the ghost is forgotten 1 s after it vanished
    if estimator == "people":
        assert two > 0.8 * 2.0 / DT  # the ghost was an obstacle for most of its 2 s


def test_a_second_person_is_a_second_obstacle_and_leaves() -> None:
    """A second person walking in is listed with suffixed part names (avoided by any spec);
    the worker keeps the plain names; 1 s after the second person left, only the worker."""
    kp = worker_motion(1.75, 1.0, 4, t_max=8.0)
    f = PeopleTracker()
    other = kp[0] + np.array([0.0, 1.2, 0.0])
    for i in range(len(kp)):
        t = i * DT
        others = (other + np.array([0.0, -0.2 * t, 0.0]),) if 2.0 <= t < 4.0 else ()
        f.update(RawFrame(t, kp[i], others=others))
        est = f.estimate(t)
        check_estimate(est)
        if 2.2 <= t < 4.0:
            assert est.n_people == 2
            assert est.capsules.names is not None and "head#1" in est.capsules.names
        if t >= 5.1:
            assert est.n_people == 1
    assert f.people == 1


def test_a_ghost_listed_first_from_the_start_does_not_stop_tracking() -> None:
    """Two skeletons from the first frame on, in a random order each frame: both are
    tracked (two people), so the worker is covered whichever was taken for person 0."""
    kp = worker_motion(1.75, 1.0, 5, t_max=4.0)
    rng = np.random.default_rng(1)
    f = PeopleTracker()
    off = np.array([0.0, 0.8, 0.0])
    for i in range(len(kp)):
        pair = [kp[i], kp[i] + off]
        if rng.random() < 0.5:
            pair.reverse()
        f.update(RawFrame(i * DT, pair[0], others=(pair[1],)))
    est = f.estimate((len(kp) - 1) * DT)
    check_estimate(est)
    assert est.n_people == 2
    assert est.safe_a is not None
    a, _, _ = BODY.segments(kp[-1])
    per = est.safe_a.reshape(2, len(PARTS), 3)
    bounds = est.pos_bound.reshape(2, len(PARTS))
    covered = [(np.linalg.norm(per[k] - a, axis=1) <= bounds[k]).all() for k in range(2)]
    assert any(covered)
