"""The world's robot integrator, block layouts and physical task checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.layout import SLOT_X, block_positions, cluster_centres
from proact.sim.scenario import LayoutConfig
from proact.sim.world import DoubleIntegrator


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


def test_batched_part_distances_match_capsule_distance() -> None:
    """The episode-wide distance pass equals `capsule_distance` tick by tick."""
    from proact.geometry import Capsules, capsule_distance
    from proact.human.body import BodyModel
    from proact.sim.distances import body_segments_batch, part_distances_batch

    rng = np.random.default_rng(0)
    T, n = 6, 5
    robot_ab = rng.uniform(-0.5, 0.5, size=(T, n, 2, 3))
    robot_ab[0, 0, 1] = robot_ab[0, 0, 0]  # a sphere
    robot_r = rng.uniform(0.02, 0.1, size=n)
    kp = np.array([1.0, 0.0, 0.4]) + rng.normal(0, 0.25, size=(T, 9, 3))
    kp[2, 4] = np.nan  # right wrist missing: r_forearm and r_hand absent
    body = BodyModel()
    a, b, r = body_segments_batch(body, kp)
    d = part_distances_batch(robot_ab, robot_r, a, b, r)
    for k in range(T):
        a_ref, b_ref, _ = body.segments(kp[k])
        np.testing.assert_allclose(a[k], a_ref, atol=1e-12)
        np.testing.assert_allclose(b[k], b_ref, atol=1e-12)
        ok = np.isfinite(a_ref).all(axis=1)
        R = Capsules(robot_ab[k, :, 0], robot_ab[k, :, 1], robot_r)
        H = Capsules(a_ref[ok], b_ref[ok], r[ok])
        ref = capsule_distance(R, H).dist.min(axis=0)
        np.testing.assert_allclose(d[k, ok], ref, atol=1e-9)
        assert np.isnan(d[k, ~ok]).all()


def test_the_clock_is_set_in_one_place() -> None:
    """Stepping the robot integrates the arm but leaves the clock alone; `advance_to` sets it."""
    from proact.sim.scenario import LayoutConfig as Layout
    from proact.sim.world import World

    world = World.create(layout=Layout(), q0=np.zeros(7), task_blocks=frozenset({1}))
    world.advance_to(0.3)
    q0 = world.arm.q.copy()
    world.step_robot(np.full(7, 1.0), 0.03, 3)
    assert world.t == 0.3 and not np.array_equal(world.arm.q, q0)
    world.advance_to(0.33)
    assert world.t == 0.33
