"""The speed devices of CFS leave its iterates unchanged: the gradient bound that lets
distance rows be left out holds, every iterate is the optimum of the full QP, and the
sparse limit rows and objective equal the dense ones."""

from __future__ import annotations

import numpy as np
import pytest
import quadprog

from proact.container import robot_with_container as container_robot
from proact.geometry import Capsules
from proact.planning.cfs import (
    CFSConfig,
    CFSPlanner,
    cost_offset,
    initial_trajectory,
    limit_constraints,
    objective,
)
from proact.planning.demo import crossing_scene
from proact.planning.kinematics import TrajectoryKinematics
from proact.planning.qp import CostAndLimits


def test_gradient_bound_holds_in_random_configurations():
    """|d dist / dq|_2 <= gradient_bound[c] for every robot capsule c, obstacle and
    configuration (the bound is configuration independent), and the bound is finite."""
    robot = container_robot()
    tk = TrajectoryKinematics(robot)
    assert np.isfinite(tk.gradient_bound).all() and (tk.gradient_bound >= 0).all()
    rng = np.random.default_rng(7)
    n, m = 40, 6
    Q = np.stack([robot.random_q(rng) for _ in range(n)])
    a = rng.uniform([-0.8, -0.8, -0.2], [0.9, 0.8, 1.2], (n, m, 3))
    b = a + rng.normal(0.0, 0.3, (n, m, 3))
    r = rng.uniform(0.0, 0.1, (n, m))
    res = tk.distances(Q, a, b, r)
    norms = np.linalg.norm(res.grad, axis=-1)  # (n, nc, m)
    assert (norms <= tk.gradient_bound[None, :, None] * (1 + 1e-12)).all()
    # not vacuous: beyond the base and shoulder capsules (which sit on the first joints'
    # axes) the largest gradient seen is within a factor 3 of the bound
    assert tk.gradient_bound[0] == 0.0  # the base capsule does not move
    assert (norms.max(axis=(0, 2)) >= 0.3 * tk.gradient_bound)[2:].all()


def test_pair_gradients_equal_the_full_gradients():
    """Gradients of chosen pairs equal the corresponding entries of `distances`."""
    robot = container_robot()
    tk = TrajectoryKinematics(robot)
    rng = np.random.default_rng(8)
    n, m = 6, 4
    Q = np.stack([robot.random_q(rng) for _ in range(n)])
    a = rng.uniform(-0.5, 0.8, (n, m, 3))
    b = a + rng.normal(0.0, 0.2, (n, m, 3))
    r = rng.uniform(0.02, 0.1, (n, m))
    full = tk.distances(Q, a, b, r)
    geo = tk.pair_geometry(Q, a, b, r)
    k = rng.integers(0, n, 30)
    i = rng.integers(0, tk.n_capsules, 30)
    j = rng.integers(0, m, 30)
    np.testing.assert_allclose(tk.pair_gradients(geo, k, i, j), full.grad[k, i, j], atol=1e-14)
    np.testing.assert_array_equal(geo.dist, full.dist)


@pytest.mark.parametrize("horizon", [8, 20])
def test_every_iterate_is_the_full_qp_optimum(horizon):
    """k CFS iterations (screened rows, bound-verified omissions, active-set warm starts)
    equal k iterations of the plain algorithm: the full QP of `build_qp` (every limit and
    every distance row) solved by quadprog from the previous solution."""
    sc = crossing_scene(0.2, swing=0.6)
    cfg = CFSConfig(horizon=horizon, max_push=100.0, objective_tolerance=0.0)
    planner = CFSPlanner(sc.robot, cfg)
    prob = planner.problem(sc.q_start, None, sc.q_goal, sc.obstacles, sc.d_min)
    Q = initial_trajectory(sc.robot, prob, cfg.dt)
    for k in range(1, 7):
        td = planner.kinematics.distances(Q, prob.obs_a, prob.obs_b, prob.obs_r)
        qp = planner.build_qp(prob, Q, td)
        Q = quadprog.solve_qp(qp.H, -qp.f, -qp.G.T, -qp.h, 0)[0].reshape(Q.shape)
        capped = CFSPlanner(sc.robot, cfg.with_changes({"max_iterations": k}))
        res = capped.plan(prob)
        assert res.iterations == k
        np.testing.assert_allclose(res.trajectory[1:], Q, atol=1e-7, err_msg=f"iteration {k}")


def test_sparse_limits_and_objective_equal_the_dense_ones():
    """`CostAndLimits` gives G_lim x - h_lim and J(x) of the dense `limit_constraints` and
    `objective` for a trajectory with a start velocity."""
    sc = crossing_scene(0.2, swing=0.6)
    cfg = CFSConfig(horizon=12)
    planner = CFSPlanner(sc.robot, cfg)
    static = Capsules(sc.obstacles.a, sc.obstacles.b, sc.obstacles.radius, sc.obstacles.names)
    prob = planner.problem(sc.q_start, np.full(7, 0.1), sc.q_goal, static, sc.d_min)
    G, h = limit_constraints(sc.robot, prob, cfg)
    lim = CostAndLimits(planner._G_lim_sp, h, planner._M_sp, cost_offset(prob, cfg))
    x = np.random.default_rng(9).normal(0.0, 1.0, 12 * 7)
    np.testing.assert_allclose(lim.residual(x), G @ x - h, atol=1e-12)
    assert lim.objective(x) == pytest.approx(objective(x, prob, cfg), rel=1e-12)


def test_quadprog_fallback_gives_the_same_plan(monkeypatch):
    """With the active-set continuation disabled every QP goes to quadprog over screened
    rows; the plan (iterations, trajectory, objective) is the same."""
    import proact.planning.qp as qp_module

    sc = crossing_scene(0.2, swing=0.6)
    planner = CFSPlanner(sc.robot, CFSConfig(horizon=12))
    prob = planner.problem(sc.q_start, None, sc.q_goal, sc.obstacles, sc.d_min)
    fast = planner.plan(prob)
    monkeypatch.setattr(qp_module, "solve_on_active_set", lambda *a, **k: None)
    slow = planner.plan(prob)
    assert slow.iterations == fast.iterations and slow.status == fast.status == "converged"
    np.testing.assert_allclose(slow.trajectory, fast.trajectory, atol=1e-8)
    assert slow.objective == pytest.approx(fast.objective, rel=1e-10)
