"""Calibrated coverage: the bounds hold the truth >= 99.9 % of (tick, part) over the simulated
faults, for simulated workers of statures 1.55 / 1.75 / 1.95 m moving at up to ~1.4 m/s.

The estimate is asked for at the time the command applies (tick + 30 ms) and compared with the
truth then. Faults (tests/perception/harness.py FAULTS): the default rig (1 cm noise, 50 ms
latency, drops, occlusions, glitches), skeleton dropouts of 0.2-2 s, NaN/inf values, frequent
0.1-0.5 m jumps, 150 ms and 300 ms latency, bad first sightings (up to 3 m off, after every
dropout), ghost skeletons 0.5-1 m away (PeopleTracker), a nose never seen. Measured with
`python tests/perception/harness.py` (60 s per worker): see the module's numbers in the report;
here 15 s per worker and fault to keep the test short.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from proact.human.body import PARTS
from proact.perception.filter import KeypointFilter
from proact.perception.multi import PeopleTracker
from proact.perception.sources import RawFrame
from tests.perception.harness import FAULTS, HIDE, WORKERS, Coverage, run, worker_motion
from tests.perception.test_filter import POSE

DT = 1.0 / 30.0


@cache
def motions() -> tuple[np.ndarray, ...]:
    return tuple(worker_motion(s, v, seed, t_max=15.0) for seed, (s, v) in enumerate(WORKERS))


@cache
def coverage(name: str) -> Coverage:
    parts = []
    for seed, kp in enumerate(motions()):
        est = PeopleTracker() if name == "ghosts" else KeypointFilter()
        parts.append(run(kp, FAULTS[name], 200 + seed, estimator=est, hide=HIDE.get(name, ())))
    return Coverage.join(parts)


def test_the_workers_move_up_to_the_stated_speed() -> None:
    """The test motions reach keypoint speeds of ~1.2-1.6 m/s (the fast end of the envelope)."""
    top = max(float(np.linalg.norm(np.diff(kp, axis=0), axis=2).max()) / DT for kp in motions())
    assert 1.2 < top < 2.0


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(FAULTS))
def test_bounds_hold_the_truth_under_each_fault(name: str) -> None:
    """Per fault: position and velocity bounds hold the truth in >= 99.8 % of (tick, part)
    (>= 99.9 % pooled, next test), and the estimate is valid on every tick after the first
    second."""
    c = coverage(name)
    assert c.untracked == 0
    assert c.rate >= 0.998, name
    assert c.rate_v >= 0.998, name
    assert c.rate_ends >= 0.998, name  # each end within its own (tighter) bound


@pytest.mark.slow
def test_pooled_coverage_meets_the_stated_probability() -> None:
    """Over all faults and workers: >= 99.9 % for positions and velocities."""
    c = Coverage.join([coverage(n) for n in sorted(FAULTS)])
    assert c.rate >= 0.999
    assert c.rate_v >= 0.999
    assert c.rate_ends >= 0.999


@pytest.mark.slow
def test_bounds_stay_usable_with_the_default_sensor() -> None:
    """Median bounds with the default rig, at the command's time: position <= 14 cm, velocity
    <= 1.3 m/s (before this estimator: 8.7 cm / 1.3 m/s at the frame's time, 99.97 % coverage;
    now 30 ms later, at t_apply, 99.9 %); with 300 ms latency the bound covers the latency."""
    c = coverage("default")
    assert np.median(c.pos_bound) <= 0.14
    assert np.median(c.vel_bound) <= 1.3
    late = coverage("latency_300ms")
    assert np.median(late.pos_bound) > np.median(c.pos_bound)


def test_a_bad_first_sighting_is_not_believed() -> None:
    """The first frame shows the whole skeleton 3 m off, the next ones the truth: the estimate
    is never valid at the ghost place and covers the truth from its first valid tick; a single
    keypoint 3 m off in the first frames is not believed (its part gets the body-model ball)."""
    f = KeypointFilter()
    f.update(RawFrame(0.0, POSE + np.array([3.0, 0.0, 0.0])))
    assert not f.estimate(0.0).valid
    for i in range(1, 6):
        f.update(RawFrame(i * DT, POSE))
        s = f.keypoints(i * DT)
        if f.tracked:
            assert (np.linalg.norm(s.safe - POSE, axis=1) <= s.pos_bound).all()
    assert f.tracked and f.stats.restarted.sum() == 9
    g = KeypointFilter()
    bad = POSE.copy()
    bad[4] += 3.0  # the right wrist 3 m from its elbow
    for i in range(6):
        g.update(RawFrame(i * DT, bad))
    s = g.keypoints(5 * DT)
    assert g.stats.implausible[4] == 6 and not g.confirmed[4]
    assert np.linalg.norm(s.safe[4] - POSE[4]) <= s.pos_bound[4]  # the truth is in the prior
    assert np.linalg.norm(s.safe[4] - bad[4]) > s.pos_bound[4]  # the 3 m sighting is not


def test_per_end_bounds_are_tighter_where_the_ends_differ_and_still_cover() -> None:
    """The per-end bounds (`bound_a`, `bound_b`) never exceed `pos_bound`, cover each end as
    often as the stated probability, and on the hands (wrist vs fingertip) are clearly
    tighter on average than the one bound per part."""
    c = coverage("default")
    assert c.end_bound is not None
    assert (c.end_bound <= c.pos_bound + 1e-12).all()
    assert c.rate_ends >= 0.998
    hands = [PARTS.index("r_hand"), PARTS.index("l_hand")]
    assert np.median(c.end_bound[:, hands]) < 0.85 * np.median(c.pos_bound[:, hands])
