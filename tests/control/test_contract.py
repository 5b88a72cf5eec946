"""The SafetyFilter contract, checked for every implementation (Gymnasium's check_env habit)."""

from __future__ import annotations

import numpy as np
import pytest

from proact.control import (
    SSA,
    FilterInfo,
    NoFilter,
    RobotState,
    RobustSSA,
    SafetyFilter,
    SpeedSeparationMonitoring,
    StopInZone,
    braking_control,
)
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.robot import gen3
from tests.control.scenes import Q_HOME, container_robot, estimate, worker_keypoints

ROBOT = container_robot()
SPEC = SafetySpec.default()
FILTERS: list[type[SafetyFilter]] = [
    SSA,
    RobustSSA,
    NoFilter,
    StopInZone,
    SpeedSeparationMonitoring,
]
STATUSES = {"idle", "active", "infeasible", "degenerate", "no_human", "braking"}


def _cases(seed: int) -> list[tuple[RobotState, HumanEstimate, np.ndarray, float]]:
    """Random states and nominals against far, near, rushing and uncertain workers."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(6):
        q = Q_HOME + rng.uniform(-0.5, 0.5, ROBOT.dof)
        dq = rng.uniform(-1, 1, ROBOT.dof) * ROBOT.v_max
        u_nom = rng.uniform(-20, 20, ROBOT.dof)
        x0 = [2.0, 1.1, 1.0, 0.9, 1.05, 0.8][k]
        v = rng.uniform(-1.5, 0.5, 3)
        human = estimate(worker_keypoints(x0), v, pos_bound=0.02 * (k % 2), vel_bound=0.1 * (k % 2))
        out.append((RobotState(q, dq), human, u_nom, float(rng.choice([0.001, 0.005, 1 / 30]))))
    return out


@pytest.fixture(params=FILTERS, ids=lambda c: c.__name__)
def filter_cls(request: pytest.FixtureRequest) -> type[SafetyFilter]:
    return request.param


def test_output_is_finite_shaped_and_within_a_max(filter_cls: type[SafetyFilter]) -> None:
    """Every filter returns a finite (dof,) control with |u| <= a_max and a valid FilterInfo."""
    filt = filter_cls(ROBOT, SPEC)
    for state, human, u_nom, dt in _cases(0):
        u, info = filt.filter(state, human, u_nom, dt)
        assert u.shape == (ROBOT.dof,) and np.isfinite(u).all()
        assert (np.abs(u) <= ROBOT.a_max + 1e-9).all()
        assert isinstance(info, FilterInfo) and info.status in STATUSES
        assert info.modified == (not np.array_equal(u, u_nom))
    assert filt.stats.ticks == 6


def test_brakes_without_a_human_estimate(filter_cls: type[SafetyFilter]) -> None:
    """An invalid estimate: every filter that protects humans brakes at full deceleration."""
    filt = filter_cls(ROBOT, SPEC)
    state = RobotState(Q_HOME, np.linspace(-1, 1, ROBOT.dof))
    u, info = filt.filter(state, HumanEstimate.none(), np.ones(ROBOT.dof), 0.01)
    if filt.brakes_without_human:
        assert info.status == "no_human" and filt.stats.no_human == 1
        np.testing.assert_array_equal(u, braking_control(ROBOT, state.dq, 0.01))
    else:
        assert filter_cls is NoFilter


def test_same_inputs_same_outputs(filter_cls: type[SafetyFilter]) -> None:
    """Two filters built alike give bit-identical outputs on the same inputs."""
    a, b = filter_cls(ROBOT, SPEC), filter_cls(ROBOT, SPEC)
    for state, human, u_nom, dt in _cases(1):
        ua, ia = a.filter(state, human, u_nom, dt)
        ub, ib = b.filter(state, human, u_nom, dt)
        np.testing.assert_array_equal(ua, ub)
        assert ia == ib


def test_non_finite_nominal_is_never_passed_on(filter_cls: type[SafetyFilter]) -> None:
    filt = filter_cls(ROBOT, SPEC)
    state = RobotState(Q_HOME, np.full(ROBOT.dof, 0.3))
    u_nom = np.full(ROBOT.dof, np.nan)
    u, info = filt.filter(state, estimate(worker_keypoints(2.0)), u_nom, 0.01)
    assert np.isfinite(u).all() and info.status == "braking"


def test_bad_inputs_raise(filter_cls: type[SafetyFilter]) -> None:
    filt = filter_cls(ROBOT, SPEC)
    state = RobotState(Q_HOME, np.zeros(ROBOT.dof))
    with pytest.raises(ValueError, match="shape"):
        filt.filter(state, HumanEstimate.none(), np.zeros(3), 0.01)
    with pytest.raises(ValueError, match="dt"):
        filt.filter(state, HumanEstimate.none(), np.zeros(ROBOT.dof), 0.0)


def test_works_for_any_robot(filter_cls: type[SafetyFilter]) -> None:
    """The bare Gen3 (no container) works with every filter too."""
    filt = filter_cls(gen3(), SPEC)
    state = RobotState(Q_HOME, np.zeros(7))
    u, _ = filt.filter(state, estimate(worker_keypoints(1.0)), np.zeros(7), 0.01)
    assert u.shape == (7,) and np.isfinite(u).all()


def test_robot_state_is_frozen() -> None:
    s = RobotState([0.0, 1.0], [0.0, 0.0], 1.0)
    with pytest.raises(ValueError):
        s.q[0] = 3.0
    with pytest.raises(ValueError, match="differ"):
        RobotState([0.0], [0.0, 1.0])
