"""The replanner's fast paths equal the array forms they replace, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.planning.cfs import CFSConfig, CFSPlanner
from proact.planning.demo import crossing_scene
from proact.planning.replan import Replanner, SplineReference


@pytest.fixture(scope="module")
def replanner() -> Replanner:
    scene = crossing_scene(0.3, swing=0.6, fixtures=False)
    return Replanner(CFSPlanner(scene.robot, CFSConfig(horizon=15, dt=0.1)))


def _angle_gap_array(continuous: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The numpy form `_angle_gap` had."""
    d = a - b
    d = np.where(continuous, (d + np.pi) % (2 * np.pi) - np.pi, d)
    return float(np.max(np.abs(d)))


_angles = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    a=st.lists(_angles, min_size=7, max_size=7),
    b=st.lists(_angles, min_size=7, max_size=7),
    wrap=st.lists(st.booleans(), min_size=7, max_size=7),
)
def test_angle_gap_equals_the_array_form(
    replanner: Replanner, a: list[float], b: list[float], wrap: list[bool]
) -> None:
    """Plain-float `_angle_gap` gives the numpy formula's value exactly, for any mix of
    continuous and limited joints."""
    replanner._continuous = tuple(wrap)
    try:
        got = replanner._angle_gap(np.array(a), np.array(b))
    finally:
        replanner._continuous = tuple(bool(c) for c in replanner.robot.continuous)
    assert got == _angle_gap_array(np.array(wrap), np.array(a), np.array(b))


def test_angle_gap_propagates_nan(replanner: Replanner) -> None:
    """A NaN joint gives NaN, as np.max does."""
    a = np.zeros(7)
    b = np.zeros(7)
    b[3] = np.nan
    assert np.isnan(replanner._angle_gap(a, b))
    assert np.isnan(_angle_gap_array(np.asarray(replanner.robot.continuous), a, b))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 12), t0=st.floats(-2.0, 2.0))
def test_spline_positions_equal_evaluate_row_by_row(seed: int, n: int, t0: float) -> None:
    """`SplineReference.positions` at times before, inside and after the plan equals
    `evaluate(t)[0]` per time, bit for bit (the hold included)."""
    rng = np.random.default_rng(seed)
    dt = float(rng.uniform(0.02, 0.2))
    ref = SplineReference(t0, dt, rng.normal(size=(n + 1, 7)), rng.normal(size=7))
    times = t0 + rng.uniform(-0.5, (n + 2) * dt, size=25)
    times[:3] = [t0, t0 + n * dt, t0 + dt * np.floor(n / 2)]  # piece ends, the hold's start
    want = np.stack([ref.evaluate(float(t))[0] for t in times])
    assert np.array_equal(ref.positions(times), want)


def test_avoided_obstacles_reuses_only_the_same_estimate() -> None:
    """The kept answer of `avoided_obstacles` is handed out for the same estimate and spec
    objects only (d_min as a fresh copy); another estimate gets its own answer."""
    from proact.human.body import BodyModel
    from proact.human.estimate import HumanEstimate
    from proact.human.safety_spec import SafetySpec
    from proact.planning.cfs import _avoided_obstacles, avoided_obstacles
    from proact.planning.demo import leaning_worker_keypoints

    spec = SafetySpec.default()
    h1 = HumanEstimate.exact(BodyModel().capsules(leaning_worker_keypoints(0.3, hip_x=1.32)))
    h2 = HumanEstimate.exact(BodyModel().capsules(leaning_worker_keypoints(0.5, hip_x=1.20)))
    s1, d1 = avoided_obstacles(h1, spec)
    d1[:] = -1.0  # a caller writing into its d_min does not change the kept one
    s1b, d1b = avoided_obstacles(h1, spec)
    assert s1b is s1 and np.array_equal(d1b, _avoided_obstacles(h1, spec)[1])
    s2, d2 = avoided_obstacles(h2, spec)
    f2, g2 = _avoided_obstacles(h2, spec)
    assert np.array_equal(s2.capsules.a, f2.capsules.a) and np.array_equal(d2, g2)
