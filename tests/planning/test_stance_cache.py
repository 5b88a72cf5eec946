"""The stance tracker hands out its median anchor from a cache between samples: bit for bit
the median computed afresh (`StanceTracker._median_anchor`, the uncached path)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.planning import GoalConfig, StanceTracker
from proact.planning.demo import upright_worker_keypoints

_BODY = BodyModel()
# one tick: (time step [s], forward shift [m], sideways shift [m], anchors asked for)
_TICK = st.tuples(
    st.sampled_from([0.0, 0.03, 0.1, 0.2, 0.45]),
    st.floats(-0.3, 0.3),
    st.floats(-0.3, 0.3),
    st.integers(0, 3),
)


def _same(a, b) -> bool:
    return (
        a.hip.tobytes() == b.hip.tobytes()
        and a.chest.tobytes() == b.chest.tobytes()
        and (a.shoulder_height, a.trunk, a.nominal) == (b.shoulder_height, b.trunk, b.nominal)
    )


@settings(max_examples=40, deadline=None)
@given(ticks=st.lists(_TICK, min_size=1, max_size=40), lateral=st.booleans())
def test_cached_anchor_is_the_median_computed_afresh(ticks, lateral) -> None:
    """After any sequence of estimates (sampled or skipped by the period, the window full or
    not), every `anchor()` equals the median of the samples computed now, bit for bit."""
    tracker = StanceTracker(GoalConfig(), window=1.0, period=0.2, track_lateral=lateral)
    t = 0.0
    for dt, dx, dy, asks in ticks:
        t += dt
        kp = upright_worker_keypoints(hip_x=1.6) + np.array([dx, dy, 0.0])
        tracker.update(t, HumanEstimate.exact(_BODY.capsules(kp)))
        for _ in range(asks):
            got = tracker.anchor()
            assert got is not None
            assert _same(got, tracker._median_anchor())


def test_cached_anchor_is_read_only_and_none_before_a_sample() -> None:
    """No anchor before an estimate; the shared one's arrays cannot be written into."""
    tracker = StanceTracker(GoalConfig())
    assert tracker.anchor() is None
    tracker.update(0.0, HumanEstimate.exact(_BODY.capsules(upright_worker_keypoints())))
    anchor = tracker.anchor()
    assert anchor is not None and tracker.anchor() is anchor
    with pytest.raises(ValueError):
        anchor.hip[0] = 0.0
