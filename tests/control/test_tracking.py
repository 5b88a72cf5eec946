"""PD tracking: the control law, joint limits, and convergence at the paper's 30 Hz."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.config import config_from_mapping
from proact.control import PDTracker, RobotState, TrackingConfig, acceleration_bounds
from proact.errors import ConfigError
from tests.control.scenes import Q_HOME, container_robot

ROBOT = container_robot()
DOF = ROBOT.dof


def test_law_is_feedforward_plus_pd() -> None:
    """u = ddq_ref + Kp (q_ref - q) + Kd (dq_ref - dq) when no limit binds."""
    trk = PDTracker(ROBOT, TrackingConfig(kp=4.0, kd=1.5))
    rng = np.random.default_rng(0)
    state = RobotState(Q_HOME, rng.uniform(-0.1, 0.1, DOF))
    q_ref = Q_HOME + rng.uniform(-0.05, 0.05, DOF)
    dq_ref = rng.uniform(-0.1, 0.1, DOF)
    ddq_ref = rng.uniform(-0.2, 0.2, DOF)
    u = trk.control(state, q_ref, dq_ref, ddq_ref, dt=0.01)
    np.testing.assert_allclose(
        u, ddq_ref + 4.0 * (q_ref - state.q) + 1.5 * (dq_ref - state.dq), atol=1e-12
    )


def test_default_gains_are_critically_damped() -> None:
    trk = PDTracker(ROBOT)
    np.testing.assert_allclose(trk.kd, 2 * np.sqrt(trk.kp))


def test_continuous_joints_turn_the_short_way() -> None:
    """A reference 2 pi - 0.1 rad ahead on a continuous joint is an error of -0.1 rad."""
    trk = PDTracker(ROBOT, TrackingConfig(kp=1.0, kd=0.0))
    state = RobotState(Q_HOME, np.zeros(DOF))
    q_ref = Q_HOME.copy()
    q_ref[0] += 2 * np.pi - 0.1  # joint 1 is continuous
    assert ROBOT.continuous[0]
    assert trk.raw(state, q_ref)[0] == pytest.approx(-0.1)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_output_respects_acceleration_and_velocity_limits(seed: int) -> None:
    """For random states within the velocity limits and far references, |u| <= a_max and
    |dq + u dt| <= v_max."""
    rng = np.random.default_rng(seed)
    q = ROBOT.random_q(rng, margin=0.1)
    dq = rng.uniform(-1, 1, DOF) * ROBOT.v_max
    trk = PDTracker(ROBOT, TrackingConfig(kp=100.0))
    dt = float(rng.uniform(0.001, 1 / 30))
    u = trk.control(RobotState(q, dq), ROBOT.random_q(rng), dt=dt)
    assert (np.abs(u) <= ROBOT.a_max + 1e-12).all()
    assert (np.abs(dq + u * dt) <= ROBOT.v_max + 1e-9).all()


def test_bounded_joint_brakes_before_its_limit() -> None:
    """Driven hard at a reference beyond q_max, joint 2 (bounded) never crosses its limit."""
    trk = PDTracker(ROBOT, TrackingConfig(kp=400.0, position_margin=0.0))
    dt = 1 / 30
    q, dq = Q_HOME.copy(), np.zeros(DOF)
    q_ref = Q_HOME.copy()
    q_ref[1] = ROBOT.q_max[1] + 1.0
    top = -np.inf
    for _ in range(150):
        u = trk.control(RobotState(q, dq), q_ref, dt=dt)
        q = q + dq * dt + 0.5 * u * dt**2
        dq = dq + u * dt
        top = max(top, q[1])
    assert top <= ROBOT.q_max[1] + 1e-9
    assert top >= ROBOT.q_max[1] - 0.05  # it does get there


def test_tracking_converges_at_30_hz() -> None:
    """At the paper's 30 Hz, the PD loop settles on a reference 0.3 rad away within 3 s."""
    trk = PDTracker(ROBOT)
    dt = trk.config.dt
    assert dt == pytest.approx(1 / 30)
    q, dq = Q_HOME.copy(), np.zeros(DOF)
    q_ref = Q_HOME + 0.3
    for _ in range(90):
        u = trk.control(RobotState(q, dq), q_ref)
        q = q + dq * dt + 0.5 * u * dt**2
        dq = dq + u * dt
    assert np.abs(q - q_ref).max() < 1e-2 and np.abs(dq).max() < 5e-2


def test_acceleration_bounds_are_a_consistent_box() -> None:
    """Even past the velocity limit, lo <= hi inside [-a_max, a_max] (then: full braking)."""
    dq = 1.5 * ROBOT.v_max
    lo, hi = acceleration_bounds(ROBOT, Q_HOME, dq, 0.001)
    assert (lo <= hi).all() and (lo >= -ROBOT.a_max).all() and (hi <= ROBOT.a_max).all()
    np.testing.assert_allclose(hi, -ROBOT.a_max)


def test_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match="rate"):
        config_from_mapping({"rate": -1}, TrackingConfig, source="trk.yaml")
    with pytest.raises(ConfigError, match="kp"):
        PDTracker(ROBOT, TrackingConfig(kp=(1.0, 2.0)))
