"""The perception-stage contract, checked for every stage (filtered, exact) and the held-block
tracker.

A `Perception` stage (`proact.sim.system.Perception`) turns keypoint frames into a
`HumanEstimate` that honours its contract (parts from PARTS, no NaN, (n, 3) velocities, (n,)
bounds >= 0, stamp not after the tick); a tick without frames keeps the last estimate (the
same parts, valid through a short gap, no newer data); NaN keypoints (not seen), whole NaN
frames included, never raise; the same frames give the same estimates. `keypoints_now` is
always (9, 3).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.human.body import PARTS
from proact.human.estimate import HumanEstimate
from proact.perception import HeldBlockTracker
from proact.perception.filter import FilterConfig
from proact.perception.sources import RawFrame
from proact.sim.system import ExactPerception, FilteredPerception, Perception

DT = 1.0 / 30.0
POSE = np.array(  # (9, 3) [m] a plausible posture (worker on +x facing -x)
    [
        [0.67, 0.0, 0.71],
        [0.75, 0.0, 0.55],
        [0.74, 0.18, 0.55],
        [0.70, 0.28, 0.30],
        [0.55, 0.22, 0.15],
        [0.76, -0.18, 0.55],
        [0.72, -0.28, 0.30],
        [0.57, -0.22, 0.15],
        [0.77, 0.0, 0.05],
    ]
)
STAGES: dict[str, Callable[[], Perception]] = {
    "filtered": lambda: FilteredPerception(FilterConfig()),
    "exact": ExactPerception,
}


@pytest.fixture(params=sorted(STAGES))
def make(request: pytest.FixtureRequest) -> Callable[[], Perception]:
    return STAGES[request.param]


def _moving(k: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """(9, 3) [m] the pose swaying slowly, optionally with some keypoints not seen (NaN)."""
    kp = POSE + np.array([0.05 * np.sin(0.2 * k), 0.03 * np.cos(0.1 * k), 0.0])
    if rng is not None:
        kp[rng.random(9) < 0.2] = np.nan
    return kp


def _check_estimate(e: HumanEstimate, t: float) -> None:
    """The HumanEstimate contract (proact.human.estimate)."""
    n = len(e.capsules)
    assert set(e.capsules.names or ()) <= set(PARTS)
    assert e.capsules.a.shape == e.capsules.b.shape == (n, 3)
    assert e.vel_a.shape == e.vel_b.shape == (n, 3)
    assert e.pos_bound.shape == e.vel_bound.shape == (n,)
    for arr in (e.capsules.a, e.capsules.b, e.vel_a, e.vel_b, e.pos_bound, e.vel_bound):
        assert np.isfinite(arr).all()
    assert (e.pos_bound >= 0).all() and (e.vel_bound >= 0).all()
    assert e.stamp <= t + 1e-12 and e.age >= 0


def _run(stage: Perception, frames: list[tuple[RawFrame, ...]]) -> list[HumanEstimate]:
    out = []
    for k, fr in enumerate(frames):
        t = k * DT
        e = stage.step(t, fr)
        _check_estimate(e, t)
        assert stage.keypoints_now(t).shape == (9, 3)
        out.append(e)
    return out


def test_before_any_frame_there_is_no_valid_estimate(make: Callable[[], Perception]) -> None:
    stage = make()
    e = stage.step(0.0, ())
    _check_estimate(e, 0.0)
    assert not e.valid and len(e.capsules) == 0
    assert stage.keypoints_now(0.0).shape == (9, 3)


def test_a_tick_without_frames_keeps_the_last_estimate(make: Callable[[], Perception]) -> None:
    """After 30 frames of a swaying worker, two ticks without frames: still valid, the same
    parts, no newer data, the capsules within 3 cm of the last estimate."""
    stage = make()
    frames = [(RawFrame(k * DT, _moving(k)),) for k in range(30)]
    last = _run(stage, frames)[-1]
    assert last.valid
    for k in (30, 31):
        e = stage.step(k * DT, ())
        _check_estimate(e, k * DT)
        assert e.valid and e.capsules.names == last.capsules.names
        assert e.age >= last.age  # no newer data
        assert np.abs(e.capsules.a - last.capsules.a).max() < 0.03


def test_nan_keypoints_never_raise(make: Callable[[], Perception]) -> None:
    """Keypoints missing at random, whole frames of NaN and bursts of them: every estimate
    still honours the contract (no NaN reaches the capsules)."""
    rng = np.random.default_rng(0)
    frames: list[tuple[RawFrame, ...]] = []
    for k in range(90):
        if 40 <= k < 45:
            kp = np.full((9, 3), np.nan)
        else:
            kp = _moving(k, rng)
        frames.append((RawFrame(k * DT, kp),) if k % 7 else ())
    _run(make(), frames)


def test_same_frames_same_estimates(make: Callable[[], Perception]) -> None:
    rng = np.random.default_rng(1)
    frames = [(RawFrame(k * DT, _moving(k, rng)),) for k in range(40)]
    a, b = _run(make(), frames), _run(make(), frames)
    for x, y in zip(a, b, strict=True):
        assert x.valid == y.valid and x.capsules.names == y.capsules.names
        np.testing.assert_array_equal(x.capsules.a, y.capsules.a)
        np.testing.assert_array_equal(x.vel_a, y.vel_a)
        np.testing.assert_array_equal(x.pos_bound, y.pos_bound)


def _assert_same_estimate(x: HumanEstimate, y: HumanEstimate) -> None:
    assert (x.valid, x.lost, x.stamp, x.age) == (y.valid, y.lost, y.stamp, y.age)
    assert x.capsules.names == y.capsules.names
    for f in ("a", "b", "radius"):
        np.testing.assert_array_equal(getattr(x.capsules, f), getattr(y.capsules, f))
    for f in ("vel_a", "vel_b", "pos_bound", "vel_bound", "safe_a", "safe_b", "person"):
        np.testing.assert_array_equal(getattr(x, f), getattr(y, f))
    for f in ("bound_a", "bound_b"):
        u, v = getattr(x, f), getattr(y, f)
        assert (u is None) == (v is None)
        if u is not None:
            np.testing.assert_array_equal(u, v)


def _faulty_ticks(
    seed: int, drop: float, gap: float, second: bool, latency: float
) -> list[tuple[RawFrame, ...]]:
    """60 ticks of sensor frames of the moving worker: keypoint noise 1 cm, a 0.4 m jump at
    tick 30, each keypoint dropped (NaN) with probability `drop`, a tick without frames with
    probability `gap`, frames `latency` [s] late, and every third frame a second person 1.2 m
    to the side when `second`."""
    rng = np.random.default_rng(seed)
    ticks: list[tuple[RawFrame, ...]] = []
    for k in range(60):
        kp = _moving(k) + rng.normal(scale=0.01, size=(9, 3))
        if k == 30:
            kp += 0.4  # a jump: gating, re-acquisition
        kp[rng.random(9) < drop] = np.nan
        frame = RawFrame(k * DT - latency, kp)
        if second and k % 3 == 0:
            frame = RawFrame(k * DT - latency, kp, others=(kp + np.array([0.0, 1.2, 0.0]),))
        ticks.append(() if rng.random() < gap else (frame,))
    return ticks


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    drop=st.floats(0.0, 0.6),
    gap=st.floats(0.0, 0.5),
    second=st.booleans(),
    latency=st.sampled_from([0.0, 0.05, 0.1]),
)
def test_take_then_estimate_equals_step_then_estimate(
    seed: int, drop: float, gap: float, second: bool, latency: float
) -> None:
    """For every stage, `take` (what the tick calls) leaves the stage as `step` does: the
    estimates at t + control period, the predictions and the keypoints after it are the same
    bit for bit, through dropped keypoints, frames missing from ticks, late frames, a second
    person and jumps (the bound floor the estimate at t sets, kept without building it)."""
    ticks = _faulty_ticks(seed, drop, gap, second, latency)
    for make in STAGES.values():
        a, b = make(), make()
        for k, fr in enumerate(ticks):
            t = k * DT
            a.step(t, fr)
            b.take(t, fr)
            if k % 5 == 0:  # sometimes the same tick asks for the estimate at t, too
                _assert_same_estimate(a.estimate(t), b.estimate(t))
            _assert_same_estimate(a.estimate(t + 0.03), b.estimate(t + 0.03))
            np.testing.assert_array_equal(a.keypoints_now(t), b.keypoints_now(t))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    drop=st.floats(0.0, 0.6),
    gap=st.floats(0.0, 0.5),
    second=st.booleans(),
    latency=st.sampled_from([0.0, 0.05, 0.1]),
    asks=st.lists(
        st.sampled_from(["ahead", "now", "other", "predict", "keypoints", "skip"]),
        min_size=60,
        max_size=60,
    ),
)
def test_take_ahead_equals_take_whatever_is_asked_next(
    seed: int, drop: float, gap: float, second: bool, latency: float, asks: list[str]
) -> None:
    """`take(t, frames, ahead=t + dt)` (the tick's call: the estimate at t + dt built in one
    batch with the keypoints at t) leaves the stage as `take(t, frames)` does, bit for bit,
    whatever is asked next: the estimate at `ahead` (the tick's case), at t or another time
    first, predictions, keypoints, or nothing before the next frames; through dropped
    keypoints, missing and late frames, a second person and a jump."""
    ticks = _faulty_ticks(seed, drop, gap, second, latency)
    for make in STAGES.values():
        a, b = make(), make()
        for k, fr in enumerate(ticks):
            t, ask = k * DT, asks[k]
            ahead = t + 0.03
            a.take(t, fr)
            b.take(t, fr, ahead=ahead)
            if ask == "now":
                _assert_same_estimate(a.estimate(t), b.estimate(t))
            elif ask == "other":
                _assert_same_estimate(a.estimate(t + 0.01), b.estimate(t + 0.01))
            elif ask == "predict" and isinstance(a, FilteredPerception):
                assert isinstance(b, FilteredPerception)
                for x, y in zip(a.filter.predict(t, [0.0, 0.05, 0.2]),
                                b.filter.predict(t, [0.0, 0.05, 0.2]), strict=True):  # fmt: skip
                    _assert_same_estimate(x, y)
            elif ask == "keypoints":
                np.testing.assert_array_equal(a.keypoints_now(t), b.keypoints_now(t))
            if ask != "skip":
                _assert_same_estimate(a.estimate(ahead), b.estimate(ahead))
            np.testing.assert_array_equal(a.keypoints_now(t), b.keypoints_now(t))


def test_take_ahead_hands_out_the_batched_estimate() -> None:
    """The tick's sequence (take with `ahead`, then the estimate at `ahead`) is served by the
    estimate built in the batch: the same object, no second build."""
    stage = FilteredPerception(FilterConfig())
    served = 0
    for k in range(20):
        t = k * DT
        stage.take(t, (RawFrame(t, _moving(k)),), ahead=t + 0.03)
        kf = stage.filter.worker
        pending = kf._ahead
        est = stage.estimate(t + 0.03)
        if pending is not None:
            served += 1
            assert est is pending[1] and kf._ahead is None
    assert served >= 15


# ---------------------------------------------------------------------- held blocks
def _table(gone: tuple[int, ...] = ()) -> np.ndarray:
    """(12, 3) [m] blocks 1..12 on the table, the blocks in `gone` not seen (NaN)."""
    pos = np.column_stack([np.full(12, 1.1), np.linspace(-0.3, 0.3, 12), np.full(12, 0.025)])
    for b in gone:
        pos[b - 1] = np.nan
    return pos


def test_a_block_leaving_the_table_is_held_until_inserted() -> None:
    """Block 5 vanishes: held; the same view again (no news) keeps it held; another block's
    insertion does not clear it; its own insertion does."""
    tr = HeldBlockTracker()
    assert tr.update(_table()) is None
    assert tr.update(_table((5,))) == 5
    assert tr.update(_table((5,))) == 5
    assert tr.update(_table((5,)), inserted=(2,)) == 5
    assert tr.update(_table((5,)), inserted=(5,)) is None
    assert tr.held is None


def test_the_newest_vanished_block_is_held() -> None:
    """Two blocks vanish at once: the higher-numbered one; a later vanishing replaces it."""
    tr = HeldBlockTracker()
    tr.update(_table())
    assert tr.update(_table((3, 7))) == 7
    assert tr.update(_table((3, 7, 1))) == 1


def test_blocks_never_seen_are_not_held_and_nan_never_raises() -> None:
    """A table seen empty from the start (every row NaN), partial NaN rows and an empty table
    after an empty one: nothing is held, nothing raises."""
    tr = HeldBlockTracker()
    assert tr.update(np.full((12, 3), np.nan)) is None
    assert tr.update(np.full((12, 3), np.nan)) is None
    partial = _table()
    partial[4, 1] = np.nan  # one coordinate missing: block 5 not seen
    assert tr.update(partial) is None
    assert tr.update(np.full((12, 3), np.nan)) == 12  # all seen ones vanished: the highest
