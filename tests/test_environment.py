"""The table/floor model: exact capsule-to-plane distances, gradients against finite
differences, the footprint, and the CFS rows."""

from __future__ import annotations

import numpy as np
import pytest

from proact.config import config_from_mapping
from proact.container import ContainerModel
from proact.environment import (
    EnvironmentConfig,
    capsule_surface_distances,
    environment_capsules,
    environment_clearance,
    robot_environment,
    trajectory_environment_constraints,
)
from proact.errors import ConfigError
from proact.robot import gen3

ENV = EnvironmentConfig()
ROBOT = gen3().with_capsules([ContainerModel().capsule_spec()])
Q = np.array([0.0, 0.2, 0.0, 1.6, 0.0, 0.6, 0.0])  # container ~0.17 m over the table


def test_capsule_distance_is_the_lower_end_minus_radius() -> None:
    """D = min(a_z, b_z) - r - z_surface, over the table top or (off the footprint) the floor."""
    a = np.array([[0.5, 0.0, 0.30], [0.5, 0.0, 0.10], [0.5, 0.0, -0.05], [2.0, 0.0, -0.2]])
    b = np.array([[0.6, 0.1, 0.20], [0.5, 0.0, 0.10], [0.5, 0.0, 0.40], [2.0, 0.0, 0.3]])
    r = np.array([0.05, 0.1, 0.02, 0.1])
    ed = capsule_surface_distances(a, b, r, ENV)
    np.testing.assert_allclose(ed.dist, [0.15, 0.0, -0.07, -0.2 - 0.1 + 0.95])
    assert ed.end.tolist() == [1, 0, 0, 0]
    assert ed.on_table.tolist() == [True, True, True, False]
    np.testing.assert_allclose(ed.point[0], b[0])


def test_footprint_is_grown_by_the_radius() -> None:
    """A capsule whose lowest sphere reaches over the table edge is over the table top."""
    x1 = ENV.table_x[1]
    a = np.array([[x1 + 0.05, 0.0, -0.1], [x1 + 0.15, 0.0, -0.1]])
    ed = capsule_surface_distances(a, a, np.array([0.1, 0.1]), ENV)
    assert ed.on_table.tolist() == [True, False]


def test_gradient_matches_finite_differences() -> None:
    """dD/dq of every constrained capsule equals central differences (random configurations)."""
    rng = np.random.default_rng(0)
    h = 1e-6
    for _ in range(10):
        q = ROBOT.random_q(rng, margin=0.1)
        e = robot_environment(ROBOT, q, ENV)
        fd = np.empty_like(e.grad)
        for j in range(ROBOT.dof):
            dq = np.zeros(ROBOT.dof)
            dq[j] = h
            up = robot_environment(ROBOT, q + dq, ENV).dist
            dn = robot_environment(ROBOT, q - dq, ENV).dist
            fd[:, j] = (up - dn) / (2 * h)
        # Ties of the two end points' heights have one-sided gradients: skip those capsules.
        kin = ROBOT.capsule_kinematics(q)
        tie = np.abs(kin.a[e.capsules, 2] - kin.b[e.capsules, 2]) < 1e-4
        np.testing.assert_allclose(e.grad[~tie], fd[~tie], atol=1e-7)


def test_exempt_capsules_are_left_out() -> None:
    """The base (mounted on the table) and the shoulder link are not constrained."""
    idx = environment_capsules(ROBOT, ENV)
    names = {ROBOT.capsule_names[i] for i in idx}
    assert "base_link" not in names and "shoulder_link" not in names
    assert "container" in names and len(idx) == ROBOT.n_capsules - 2


def test_clearance_is_the_lowest_capsule_above_the_top() -> None:
    caps = ROBOT.capsules(Q)
    idx = environment_capsules(ROBOT, ENV)
    low = float(np.min(np.minimum(caps.a[idx, 2], caps.b[idx, 2]) - caps.radius[idx]))
    assert environment_clearance(ROBOT, Q, ENV) == pytest.approx(low - ENV.clearance)


def test_trajectory_rows_are_the_linearised_heights() -> None:
    """G x <= h of `trajectory_environment_constraints` holds exactly when the first-order
    heights D + g (q_k - q_ref_k) of every step and capsule are >= clearance."""
    rng = np.random.default_rng(1)
    Q_ref = Q + rng.uniform(-0.2, 0.2, (4, ROBOT.dof))
    G, h = trajectory_environment_constraints(ROBOT, Q_ref, ENV)
    nc = environment_capsules(ROBOT, ENV).size
    assert G.shape == (4 * nc, 4 * ROBOT.dof) and h.shape == (4 * nc,)
    X = Q_ref + rng.uniform(-0.05, 0.05, Q_ref.shape)
    lin = np.concatenate(
        [
            robot_environment(ROBOT, Q_ref[k], ENV).dist
            + robot_environment(ROBOT, Q_ref[k], ENV).grad @ (X[k] - Q_ref[k])
            for k in range(4)
        ]
    )
    np.testing.assert_allclose(h - G @ X.reshape(-1), lin - ENV.clearance, atol=1e-12)


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="table_x"):
        config_from_mapping({"table_x": [1.0, 0.0]}, EnvironmentConfig, source="env.yaml")
    with pytest.raises(ConfigError, match="floor"):
        config_from_mapping({"floor": 0.5}, EnvironmentConfig, source="env.yaml")
