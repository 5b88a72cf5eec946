"""Baselines: stop-in-zone and ISO/TS 15066 speed and separation monitoring."""

from __future__ import annotations

import numpy as np
import pytest

from proact.control import (
    NoFilter,
    RobotState,
    SpeedSeparationMonitoring,
    SSMConfig,
    StopInZone,
    StopInZoneConfig,
    braking_control,
)
from proact.control.baselines import protective_separation_distance
from proact.human.safety_spec import SafetySpec
from tests.control.scenes import Q_HOME, container_robot, estimate, worker_keypoints

ROBOT = container_robot()
SPEC = SafetySpec.default()
DOF = ROBOT.dof


def test_protective_separation_distance_formula() -> None:
    """S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z_d + Z_r, by hand."""
    cfg = SSMConfig(
        reaction_time=0.1, intrusion=0.05, human_uncertainty=0.02, robot_uncertainty=0.01
    )
    S_p = protective_separation_distance(0.5, 0.3, cfg, z_d=0.01)
    assert S_p == pytest.approx(1.6 * 0.4 + 0.5 * 0.1 + 0.5 * 0.3 / 2 + 0.05 + 0.02 + 0.01 + 0.01)


def test_no_filter_passes_the_nominal_within_a_max() -> None:
    filt = NoFilter(ROBOT, SPEC)
    state = RobotState(Q_HOME, np.zeros(DOF))
    u_nom = np.linspace(-1, 1, DOF)
    u, info = filt.filter(state, estimate(worker_keypoints(0.8)), u_nom, 0.01)
    assert info.status == "idle" and np.array_equal(u, u_nom)


def test_stop_in_zone_brakes_inside_and_passes_outside() -> None:
    filt = StopInZone(ROBOT, SPEC, StopInZoneConfig(radius=0.5))
    state = RobotState(Q_HOME, np.full(DOF, 0.2))
    u_nom = np.full(DOF, 0.3)
    u, info = filt.filter(state, estimate(worker_keypoints(1.0)), u_nom, 0.01)
    assert info.status == "braking" and info.min_distance < 0.5
    np.testing.assert_array_equal(u, braking_control(ROBOT, state.dq, 0.01))
    u2, info2 = filt.filter(state, estimate(worker_keypoints(2.0)), u_nom, 0.01)
    assert info2.status == "idle" and np.array_equal(u2, u_nom)
    assert filt.stats.braking == 1


def test_ssm_idle_far_scaled_nearer_braking_close() -> None:
    """Far: the nominal passes; at a middle distance the speed is scaled so S_p(k) equals the
    separation; closer than S_p of a stopped robot: braking."""
    filt = SpeedSeparationMonitoring(ROBOT, SPEC)
    cfg = filt.config
    dt = 0.01
    rng = np.random.default_rng(1)
    dq = rng.uniform(-0.8, 0.8, DOF)
    state = RobotState(Q_HOME, dq)
    u_nom = np.zeros(DOF)
    u, info = filt.filter(state, estimate(worker_keypoints(3.0)), u_nom, dt)
    assert info.status == "idle" and np.array_equal(u, u_nom)
    # Separation for a stopped robot: S_p(0) = v_h T_r + Z_r = 0.17 m beyond d_min.
    u, info = filt.filter(state, estimate(worker_keypoints(0.95)), u_nom, dt)
    assert info.status == "braking"
    np.testing.assert_array_equal(u, braking_control(ROBOT, dq, dt))
    scaled = [
        filt.filter(state, estimate(worker_keypoints(x)), u_nom, dt)
        for x in np.linspace(1.0, 2.0, 21)
    ]
    hits = [(u, i) for u, i in scaled if i.status == "active"]
    assert hits, "some distance must give speed scaling"
    for u, _ in hits:
        v = dq + u * dt  # every joint slows down (toward k dq, within a_max)
        assert (np.abs(v) <= np.abs(dq) + 1e-12).all() and (v * dq >= -1e-12).all()
        assert np.linalg.norm(v) < np.linalg.norm(dq)
    assert cfg.human_speed == 1.6
