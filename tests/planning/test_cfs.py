"""CFS planner: QP pieces against closed forms and finite differences, feasibility, limits,
infeasible goals, and agreement with the SLSQP reference on small problems."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from proact.config import load_config
from proact.errors import ConfigError, PlanningError
from proact.geometry import Capsules
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from proact.planning.cfs import (
    CFSConfig,
    CFSPlanner,
    cost_matrices,
    distance_constraints,
    initial_trajectory,
    limit_constraints,
    objective,
    predict_human_obstacles,
)
from proact.planning.demo import crossing_scene, leaning_worker_keypoints
from proact.planning.reference import solve_slsqp


@pytest.fixture(scope="module")
def scene():
    return crossing_scene()


def _rates(robot, result, dq0):
    """Velocities (n, dof) and accelerations (n+1, dof) of a result, by finite differences,
    with q_-1 = q_0 - dq0 dt and q_{n+1} = q_n."""
    Q, dt = result.trajectory, result.dt
    ext = np.vstack([Q[0] - dq0 * dt, Q, Q[-1]])
    v = np.diff(Q, axis=0) / dt
    a = (ext[2:] - 2 * ext[1:-1] + ext[:-2]) / dt**2
    return v, a


def _small_problem(scene, n=8, obstacles=None):
    planner = CFSPlanner(scene.robot, CFSConfig(horizon=n, dt=0.15))
    obs = scene.obstacles if obstacles is None else obstacles
    d_min = scene.d_min if obstacles is None else 0.35
    return planner, planner.problem(scene.q_start, None, scene.q_goal, obs, d_min)


def test_objective_matches_its_definition(scene):
    """J = dt sum(w_g |q-qG|^2 + w_v |v|^2) + dt sum(w_a |a|^2) + w_T |q_n-qG|^2, written out."""
    cfg = CFSConfig(
        horizon=6, dt=0.2, w_goal=0.7, w_terminal=3.0, w_velocity=0.4, w_acceleration=0.05
    )
    planner = CFSPlanner(scene.robot, cfg)
    rng = np.random.default_rng(0)
    dq0 = rng.normal(0, 0.3, 7)
    prob = planner.problem(scene.q_start, dq0, scene.q_goal, None)
    Q = prob.q0 + rng.normal(0, 0.2, (6, 7))
    dt = cfg.dt
    ext = np.vstack([prob.q0 - dq0 * dt, prob.q0, Q, Q[-1]])
    v = (ext[2:-1] - ext[1:-2]) / dt
    a = (ext[2:] - 2 * ext[1:-1] + ext[:-2]) / dt**2
    J = dt * (cfg.w_goal * np.sum((Q - prob.q_goal) ** 2) + cfg.w_velocity * np.sum(v**2))
    J += dt * cfg.w_acceleration * np.sum(a**2) + cfg.w_terminal * np.sum(
        (Q[-1] - prob.q_goal) ** 2
    )
    assert objective(Q, prob, cfg) == pytest.approx(J, rel=1e-12)
    H, f = cost_matrices(prob, cfg)
    x = Q.reshape(-1)
    const = J - (0.5 * x @ H @ x + f @ x)
    x2 = x + rng.normal(0, 0.1, x.size)
    J2 = objective(x2, prob, cfg)
    assert 0.5 * x2 @ H @ x2 + f @ x2 + const == pytest.approx(J2, rel=1e-7)


def test_limit_rows_are_the_finite_difference_limits(scene):
    """G x <= h holds exactly when positions, velocities and accelerations are within limits."""
    robot = scene.robot
    cfg = CFSConfig(horizon=5, dt=0.1)
    planner = CFSPlanner(robot, cfg)
    dq0 = np.full(7, 0.2)
    prob = planner.problem(scene.q_start, dq0, scene.q_goal, None)
    G, h = limit_constraints(robot, prob, cfg)
    rng = np.random.default_rng(4)
    for _ in range(200):
        Q = prob.q0 + np.cumsum(rng.normal(0, 0.08, (5, 7)), axis=0)
        ext = np.vstack([prob.q0 - dq0 * cfg.dt, prob.q0, Q, Q[-1]])
        v = np.diff(ext[1:-1], axis=0) / cfg.dt
        a = (ext[2:] - 2 * ext[1:-1] + ext[:-2]) / cfg.dt**2
        ok = (
            np.all(np.abs(v) <= robot.v_max)
            and np.all(np.abs(a) <= robot.a_max)
            and all(robot.within_limits(q, tol=0.0) for q in Q)
        )
        assert bool(np.all(G @ Q.reshape(-1) <= h)) == ok


def test_linearised_distance_rows_are_consistent(scene):
    """At the reference each row equals d - d_min; nearby, its prediction error is O(eps^2)."""
    planner, prob = _small_problem(scene, n=4)
    Q = initial_trajectory(scene.robot, prob, 0.15)
    td = planner.kinematics.distances(Q, prob.obs_a, prob.obs_b, prob.obs_r)
    G, h = distance_constraints(Q, td, prob.d_min)
    slack = h - G @ Q.reshape(-1)  # = d - d_min at the reference
    np.testing.assert_allclose(slack, (td.dist - prob.d_min).reshape(-1), atol=1e-12)
    rng = np.random.default_rng(5)
    direction = rng.normal(0, 1, Q.shape)
    errs = []
    for eps in (1e-3, 5e-4):
        Qe = Q + eps * direction
        true = planner.kinematics.distances(Qe, prob.obs_a, prob.obs_b, prob.obs_r, gradients=False)
        pred = h - G @ Qe.reshape(-1)
        errs.append(np.max(np.abs(pred - (true.dist - prob.d_min).reshape(-1))))
    assert errs[0] < 1e-4
    assert errs[1] < 0.3 * errs[0] + 1e-12  # second order: halving eps quarters the error


def test_plan_avoids_the_human_where_the_straight_path_collides(scene):
    """The straight joint path enters d_min; the CFS plan keeps all pairs >= d_min and meets
    every limit, starting at q0 and ending at the goal."""
    robot = scene.robot
    planner = CFSPlanner(robot)
    prob = planner.problem(scene.q_start, None, scene.q_goal, scene.obstacles, scene.d_min)
    straight = initial_trajectory(robot, prob, planner.config.dt)
    assert planner.clearance(straight, prob) < -0.1
    res = planner.plan(prob)
    assert res.status == "converged" and res.feasible, res.reason
    assert res.min_clearance >= -planner.config.feasibility_tolerance
    np.testing.assert_array_equal(res.trajectory[0], scene.q_start)
    # It gets most of the way (the goal itself lies close to the zone's boundary).
    gap0 = np.linalg.norm(prob.q_goal - prob.q0)
    assert np.linalg.norm(res.trajectory[-1] - prob.q_goal) < 0.1 * gap0
    v, a = _rates(robot, res, np.zeros(7))
    assert np.all(np.abs(v) <= robot.v_max + 1e-7)
    assert np.all(np.abs(a) <= robot.a_max + 1e-6)
    assert all(robot.within_limits(q) for q in res.trajectory)
    # Independent check of the clearance with the single-configuration distance code.
    from proact.robot import pair_distances

    for q in res.trajectory[1:]:
        pd = pair_distances(robot, q, scene.obstacles)
        assert np.min(pd.dist - scene.d_min[None, :]) >= -1e-4


@pytest.mark.parametrize("flexion, swing", [(0.3, 0.6), (0.2, 0.5)])
def test_same_objective_as_slsqp_on_small_problems(scene, flexion, swing):
    """CFS and SLSQP on the identical small problem, from the same start, reach the same
    objective (1e-4 rel.), both feasible. (Scenes with one way around the worker: where the
    worker leans far in, the two local methods may settle on different sides.)"""
    sc = crossing_scene(flexion, swing=swing, fixtures=False)
    planner, prob = _small_problem(sc, n=8)
    res = planner.plan(prob)
    ref = solve_slsqp(planner, prob)
    assert res.feasible and ref.feasible, (res.reason, ref.reason)
    assert abs(res.objective - ref.objective) <= 1e-4 * abs(ref.objective)


def test_no_obstacles_gives_the_limits_only_qp_optimum(scene):
    """Without obstacles one QP solves the problem: the plan equals SLSQP's to tight tolerance."""
    planner = CFSPlanner(scene.robot, CFSConfig(horizon=10))
    prob = planner.problem(scene.q_start, None, scene.q_goal, None)
    res = planner.plan(prob)
    ref = solve_slsqp(planner, prob)
    assert res.status == "converged" and res.feasible
    assert res.objective == pytest.approx(ref.objective, rel=1e-6)
    assert res.min_clearance == np.inf


def test_goal_in_the_forbidden_zone_is_infeasible_not_an_error(scene):
    """A goal within d_min of the torso gives status 'infeasible' and a hold trajectory."""
    planner = CFSPlanner(scene.robot)
    box = scene.robot.capsules(scene.q_goal).b[-1]  # container at the goal
    torso = Capsules(
        box[None] + [0.3, 0, 0], box[None] + [0.3, 0, 0.4], np.array([0.15]), ("torso",)
    )
    prob = planner.problem(scene.q_start, None, scene.q_goal, torso, 0.35)
    gap, _ = planner.goal_clearance(prob)
    assert gap < 0
    res = planner.plan(prob)
    assert res.status == "infeasible" and not res.feasible
    assert "forbidden zone" in res.reason and "torso" in res.reason
    assert np.all(res.trajectory == scene.q_start)


def test_iteration_budget_is_reported(scene):
    """With one iteration allowed on a colliding scene the status says so."""
    planner = CFSPlanner(scene.robot, CFSConfig(max_iterations=1))
    prob = planner.problem(scene.q_start, None, scene.q_goal, scene.obstacles, scene.d_min)
    res = planner.plan(prob)
    assert res.status == "max_iterations" and res.iterations == 1


def test_plan_is_deterministic(scene):
    """The same problem gives the same trajectory bit for bit."""
    planner = CFSPlanner(scene.robot)
    prob = planner.problem(scene.q_start, None, scene.q_goal, scene.obstacles, scene.d_min)
    a, b = planner.plan(prob), CFSPlanner(scene.robot).plan(prob)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)


def test_continuous_goal_is_taken_nearest_the_start(scene):
    """A continuous joint's goal 2 pi away is the same angle: no full turn is planned."""
    planner = CFSPlanner(scene.robot)
    goal = scene.q_start.copy()
    goal[0] += 2 * np.pi + 0.1
    prob = planner.problem(scene.q_start, None, goal, None)
    assert prob.q_goal[0] == pytest.approx(scene.q_start[0] + 0.1)


def test_bad_inputs_raise_planning_error(scene):
    planner = CFSPlanner(scene.robot)
    with pytest.raises(PlanningError, match="q0"):
        planner.problem(np.zeros(6), None, scene.q_goal, None)
    with pytest.raises(PlanningError, match="capsule sets"):
        planner.problem(scene.q_start, None, scene.q_goal, [scene.obstacles] * 3)


def test_config_from_yaml_rejects_unknown_keys(tmp_path):
    good = tmp_path / "cfs.yaml"
    good.write_text(
        textwrap.dedent("""\
        horizon: 30
        dt: 0.05
    """)
    )
    cfg = load_config(good, CFSConfig)
    assert cfg.horizon == 30 and cfg.dt == 0.05
    bad = tmp_path / "bad.yaml"
    bad.write_text("horizn: 30\n")
    with pytest.raises(ConfigError, match="horizn"):
        load_config(bad, CFSConfig)


def test_human_prediction_extrapolates_then_holds():
    """Avoided parts move with their velocity up to prediction_time, grow by the bounds,
    and allowed parts are left out; an invalid estimate gives no obstacles."""
    caps = BodyModel().capsules(leaning_worker_keypoints(0.2))
    n = len(caps)
    vel = np.tile([[-0.5, 0.0, 0.0]], (n, 1))
    est = HumanEstimate(caps, vel, vel, np.full(n, 0.01), np.full(n, 0.1), True)
    spec = SafetySpec.default()
    steps, d_min = predict_human_obstacles(est, spec, 10, 0.1, prediction_time=0.3)
    assert steps[0].names == spec.avoided_parts and np.all(d_min == 0.35)
    head = caps.index("head")
    np.testing.assert_allclose(steps[0].a[0], caps.a[head] + 0.1 * vel[0])
    np.testing.assert_allclose(steps[9].a[0], caps.a[head] + 0.3 * vel[0])
    assert steps[9].radius[0] == pytest.approx(caps.radius[head] + 0.01 + 0.3 * 0.1)
    none, dm = predict_human_obstacles(HumanEstimate.none(), spec, 10, 0.1)
    assert len(none) == 10 and len(none[0]) == 0 and dm.size == 0


def test_screened_qp_equals_the_full_qp():
    """One CFS iteration (row screening, warm starts) gives the optimum of the full QP built
    by `build_qp`, solved by quadprog with every row."""
    import quadprog

    sc = crossing_scene(0.2, swing=0.6)
    cfg = CFSConfig(horizon=10, max_iterations=1, max_push=100.0)
    planner = CFSPlanner(sc.robot, cfg)
    prob = planner.problem(sc.q_start, None, sc.q_goal, sc.obstacles, sc.d_min)
    Q0 = initial_trajectory(sc.robot, prob, cfg.dt)
    td = planner.kinematics.distances(Q0, prob.obs_a, prob.obs_b, prob.obs_r)
    qp = planner.build_qp(prob, Q0, td)
    assert qp.G.shape[0] > 10 * 9 * 10  # limits plus every distance pair
    x = quadprog.solve_qp(qp.H, -qp.f, -qp.G.T, -qp.h, 0)[0]
    res = planner.plan(prob)
    np.testing.assert_allclose(res.trajectory[1:].reshape(-1), x, atol=1e-7)
