"""The CFS problem stated for SciPy's SLSQP: the reference CFS is checked against.

`solve_slsqp(planner, problem)` minimises the same objective (`proact.planning.cfs.objective`)
under the same linear limit rows (`limit_constraints`) and the exact, non-linearised distance
constraints d_ij(q_k) - d_min_j >= 0 for every step k and pair (i, j), with their analytic
gradients (`TrajectoryKinematics.distances`), by `scipy.optimize.minimize(method="SLSQP")`.
CFS reaches the same local optimum from the same start (tests/planning and
benchmarks/bench_cfs.py compare the objectives); SLSQP is far slower, so it is a reference,
not a planner.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.planning.cfs import (
    CFSPlanner,
    PlanningProblem,
    PlanResult,
    PlanStatus,
    cost_residuals,
    initial_trajectory,
    limit_constraints,
)
from proact.planning.kinematics import TrajectoryDistances

__all__ = ["solve_slsqp"]

FloatArray = NDArray[np.float64]


def solve_slsqp(
    planner: CFSPlanner,
    problem: PlanningProblem,
    Q_init: ArrayLike | None = None,
    *,
    max_iterations: int = 500,
    ftol: float = 1e-12,
) -> PlanResult:
    """`problem` for `planner` (its robot, weights and tolerances) by SLSQP from Q_init
    (n, dof) (default: `initial_trajectory`); see the module docstring.

    Returns a `PlanResult` like `CFSPlanner.plan`: status "converged" when SLSQP reports
    success, else "failed"; `iterations` are SLSQP's; `qp_solves` is 0.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    cfg = planner.config
    n, dof = problem.horizon, planner.robot.dof
    M, c = cost_residuals(problem, cfg)
    G_lim, h_lim = limit_constraints(planner.robot, problem, cfg)
    x0 = (
        initial_trajectory(planner.robot, problem, cfg.dt)
        if Q_init is None
        else np.asarray(Q_init, dtype=np.float64)
    ).reshape(-1)

    def fun(x: FloatArray) -> float:
        r = M @ x - c
        return float(r @ r)

    def jac(x: FloatArray) -> FloatArray:
        return np.asarray(2.0 * M.T @ (M @ x - c))

    cons: list[dict[str, object]] = [
        {"type": "ineq", "fun": lambda x: h_lim - G_lim @ x, "jac": lambda x: -G_lim}
    ]
    if problem.n_obstacles:
        cache: dict[bytes, TrajectoryDistances] = {}

        def dist_eval(x: FloatArray) -> TrajectoryDistances:
            key = x.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = planner.kinematics.distances(
                    x.reshape(n, dof), problem.obs_a, problem.obs_b, problem.obs_r
                )
            return cache[key]

        def dfun(x: FloatArray) -> FloatArray:
            return (dist_eval(x).dist - problem.d_min[None, None, :]).reshape(-1)

        def djac(x: FloatArray) -> FloatArray:
            g = dist_eval(x).grad
            _, nc, m, _ = g.shape
            Jd = np.zeros((n, nc * m, n, dof))
            idx = np.arange(n)
            Jd[idx, :, idx, :] = g.reshape(n, nc * m, dof)
            return Jd.reshape(n * nc * m, n * dof)

        cons.append({"type": "ineq", "fun": dfun, "jac": djac})
    res = minimize(
        fun,
        x0,
        jac=jac,
        method="SLSQP",
        constraints=cons,
        options={"maxiter": max_iterations, "ftol": ftol},
    )
    Q = np.asarray(res.x).reshape(n, dof)
    clearance = planner.clearance(Q, problem)
    lim_ok = bool(np.all(G_lim @ Q.reshape(-1) - h_lim <= 1e-7))
    feasible = lim_ok and clearance >= -cfg.feasibility_tolerance
    status: PlanStatus = "converged" if res.success else "failed"
    return PlanResult(
        np.vstack([problem.q0, Q]),
        cfg.dt,
        int(res.nit),
        time.perf_counter() - t0,
        fun(np.asarray(res.x)),
        feasible,
        status,
        clearance,
        str(res.message),
        0,
    )
