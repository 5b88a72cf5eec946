"""The table in the safety filter: SSA and robust SSA keep every robot capsule but the base and
shoulder links `clearance` above the table top (rows built like the human rows)."""

from __future__ import annotations

import numpy as np
import pytest

from proact.control import SSA, RobotState, RobustSSA, RobustSSAConfig, SSAConfig
from proact.control.ssa import ROW_ENVIRONMENT, TABLE
from proact.environment import EnvironmentConfig, robot_environment
from proact.human.safety_spec import SafetySpec
from tests.control.scenes import container_robot, estimate, worker_keypoints

ROBOT = container_robot()
SPEC = SafetySpec.default()
DOF = ROBOT.dof
ENV = EnvironmentConfig()
Q_HIGH = np.array([0.0, 0.2, 0.0, 1.6, 0.0, 0.6, 0.0])  # container ~0.17 m over the table
Q_LOW = np.array([0.0, 0.6, 0.0, 2.2, 0.0, 0.9, 0.0])  # container 0.16 m into the table
FAR = estimate(worker_keypoints(2.5))  # a worker too far away for any human row


def _height(q: np.ndarray) -> float:
    return float(robot_environment(ROBOT, q, ENV).dist.min())


def test_table_rows_are_the_index_condition() -> None:
    """For every table row, G u - h = phi_dot(u) - b(phi) with phi = c^2 - D|D| - lam Ddot and
    Dddot taken from central differences of D along q(t) = q + t dq + t^2 u / 2."""
    filt = SSA(ROBOT, SPEC)
    dq = np.array([0.0, 0.4, 0.0, 0.5, 0.0, 0.2, 0.0])  # sinking toward the table
    q = np.array([0.0, 0.35, 0.0, 1.75, 0.0, 0.7, 0.0])
    state = RobotState(q, dq)
    dt = 0.01
    prob = filt.build(state, FAR, dt)
    rows = np.flatnonzero(prob.kind == ROW_ENVIRONMENT)
    assert rows.size > 0 and (prob.rows[rows, 1] == TABLE).all()
    env = robot_environment(ROBOT, q, ENV)
    pos = {int(c): k for k, c in enumerate(env.capsules)}
    cfg, lam = filt.config, filt.index.lam
    rng = np.random.default_rng(0)
    h = 1e-4
    for _ in range(5):
        u = rng.uniform(-3, 3, DOF)

        def D(t: float, u: np.ndarray = u) -> np.ndarray:
            return robot_environment(ROBOT, q + t * dq + 0.5 * t * t * u, ENV).dist

        Dddot = (D(h) - 2 * D(0.0) + D(-h)) / h**2
        Ddot = env.grad @ dq
        for r in rows:
            k = pos[int(prob.rows[r, 0])]
            d = env.dist[k]
            phi = ENV.clearance**2 - d * abs(d) - lam * Ddot[k]
            bound = -cfg.eta - phi / cfg.recovery_time if phi >= 0 else -phi / dt
            phi_dot = -2 * abs(d) * Ddot[k] - lam * Dddot[k]
            assert prob.G[r] @ u - prob.h[r] == pytest.approx(phi_dot - bound, abs=1e-5)


def test_base_and_shoulder_never_get_table_rows() -> None:
    """The base link rests on the table (its capsule reaches below the top): no row for it."""
    prob = SSA(ROBOT, SPEC).build(RobotState(Q_LOW, np.zeros(DOF)), FAR, 0.01)
    names = {ROBOT.capsule_names[i] for i in prob.rows[prob.kind == ROW_ENVIRONMENT, 0]}
    assert "container" in names and not names & {"base_link", "shoulder_link"}
    assert not prob.hazard.any()
    off = SSA(ROBOT, SPEC, SSAConfig(environment=None))
    assert off.build(RobotState(Q_LOW, np.zeros(DOF)), FAR, 0.01).G.shape[0] == 0


def _drive_down(filt: SSA, steps: int = 300, dt: float = 0.01) -> tuple[float, float]:
    """PD toward Q_LOW (through the table) under `filt`: (lowest height, final height) [m]."""
    q, dq = Q_HIGH.copy(), np.zeros(DOF)
    lowest = np.inf
    for k in range(steps):
        u_nom = np.clip(25.0 * (Q_LOW - q) - 10.0 * dq, -ROBOT.a_max, ROBOT.a_max)
        u, _ = filt.filter(RobotState(q, dq, k * dt), FAR, u_nom, dt)
        q = q + dq * dt + 0.5 * u * dt**2
        dq = dq + u * dt
        lowest = min(lowest, _height(q))
    return lowest, _height(q)


@pytest.mark.parametrize("cls", [SSA, RobustSSA], ids=["SSA", "RobustSSA"])
def test_nominal_into_the_table_is_stopped_above_it(cls: type[SSA]) -> None:
    """A nominal that drives the container through the table top: every constrained capsule
    stays at least clearance - 5 mm above the top while it closes in from 0.17 m to within a
    few cm (the last approach is slow: Ddot >= -(D^2 - c^2) / lambda); without the table model
    it goes 0.1 m into it."""
    lowest, final = _drive_down(cls(ROBOT, SPEC))
    assert lowest >= ENV.clearance - 0.005
    assert final <= 0.06  # it did approach the table: the test can fail
    cfg = RobustSSAConfig(environment=None) if cls is RobustSSA else SSAConfig(environment=None)
    lowest_off, _ = _drive_down(cls(ROBOT, SPEC, cfg))
    assert lowest_off < -0.1


def test_the_screen_never_hides_a_table_row() -> None:
    """Where the cheap screen skips the table, no capsule's index is within the margin (random
    configurations and joint speeds, some near the table)."""
    filt = SSA(ROBOT, SPEC)
    env_cfg = filt.config.environment
    assert env_cfg is not None
    rng = np.random.default_rng(3)
    skipped = 0
    for _ in range(300):
        q = Q_HIGH + rng.uniform(-0.6, 0.6, DOF)
        state = RobotState(q, rng.choice([0.0, 0.2, 1.0]) * rng.uniform(-1, 1, DOF))
        if filt._near_environment(state, env_cfg):
            continue
        skipped += 1
        env = robot_environment(ROBOT, q, env_cfg)
        phi = (
            env_cfg.clearance**2
            - env.dist * np.abs(env.dist)
            - filt.index.lam * (env.grad @ state.dq)
        )
        assert (phi < -filt.config.environment_margin).all()
    assert skipped > 50
