"""The world's robot integrator, block layouts and physical task checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.sim.scenario import LayoutConfig
from proact.sim.world import SLOT_X, DoubleIntegrator, block_positions, cluster_centres


def _arm(q: float = 0.0, v: float = 0.0, q_lim: float = np.inf) -> DoubleIntegrator:
    return DoubleIntegrator(
        np.array([q]), np.array([v]), np.array([-q_lim]), np.array([q_lim]),
        np.array([1.0]), np.array([4.0]),
    )  # fmt: skip


def test_constant_acceleration_is_integrated_exactly() -> None:
    """Below the limits, n physics steps give the closed-form parabola."""
    arm = _arm(0.1, 0.2)
    arm.step(np.array([1.5]), 0.002, 10)
    T = 0.02
    assert arm.q[0] == pytest.approx(0.1 + 0.2 * T + 0.5 * 1.5 * T**2, abs=1e-15)
    assert arm.dq[0] == pytest.approx(0.2 + 1.5 * T, abs=1e-15)


def test_acceleration_is_clipped_to_a_max() -> None:
    arm = _arm()
    arm.step(np.array([100.0]), 0.01, 1)
    assert arm.dq[0] == pytest.approx(4.0 * 0.01)


def test_velocity_saturates_exactly_within_a_step() -> None:
    """The joint accelerates until v_max, then cruises: exact, checked against tiny Euler steps."""
    arm = _arm(0.0, 0.9)
    arm.step(np.array([4.0]), 0.1, 1)
    t1 = (1.0 - 0.9) / 4.0
    expected = 0.9 * t1 + 0.5 * 4.0 * t1**2 + 1.0 * (0.1 - t1)
    assert arm.dq[0] == 1.0
    assert arm.q[0] == pytest.approx(expected, abs=1e-14)
    # second implementation: semi-analytic tiny steps
    q, v, h = 0.0, 0.9, 1e-6
    for _ in range(100000):
        v_new = min(v + 4.0 * h, 1.0)
        q += 0.5 * (v + v_new) * h
        v = v_new
    assert arm.q[0] == pytest.approx(q, abs=1e-9)


def test_bounded_joint_stops_at_its_limit() -> None:
    arm = _arm(0.49, 1.0, q_lim=0.5)
    arm.step(np.array([0.0]), 0.002, 10)
    assert arm.q[0] == 0.5
    assert arm.dq[0] == 0.0


@settings(max_examples=60, deadline=None)
@given(
    q=st.floats(-0.4, 0.4),
    v=st.floats(-1.0, 1.0),
    u=st.floats(-6.0, 6.0),
    n=st.integers(1, 20),
)
def test_one_parabola_equals_the_physics_steps(q: float, v: float, u: float, n: int) -> None:
    """The multi-step shortcut gives the same state as stepping one physics step at a time."""
    a, b = _arm(q, v, 0.5), _arm(q, v, 0.5)
    a.step(np.array([u]), 0.002, n)
    for _ in range(n):
        b.step(np.array([u]), 0.002, 1)
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    np.testing.assert_allclose(a.dq, b.dq, atol=1e-12)
    assert abs(a.dq[0]) <= 1.0 and abs(a.q[0]) <= 0.5


def test_seeded_layouts_are_reproducible_and_differ_between_seeds() -> None:
    a = block_positions(LayoutConfig(seed=3))
    b = block_positions(LayoutConfig(seed=3))
    c = block_positions(LayoutConfig(seed=4))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (12, 3)


def test_default_layout_puts_cluster_j_in_slot_j() -> None:
    c = cluster_centres(LayoutConfig())
    np.testing.assert_allclose(c[:, 0], SLOT_X)
    assert np.all(np.diff(c[:, 1]) > 0)


def test_layout_file_is_read(tmp_path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "layout.yaml"
    f.write_text("clusters: [[0.6, -0.4], [0.6, -0.1], [0.6, 0.2], [0.7, 0.4]]\n")
    c = cluster_centres(LayoutConfig(file=f))
    np.testing.assert_allclose(c[3], [0.7, 0.4])
