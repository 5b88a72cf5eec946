"""Motion planning: goals as joint targets, the CFS trajectory planner and replanning.

- `goals`: `GoalSolver` turns "display surface j" / "home" into `JointGoal`s by IK.
- `presenter`: `Presenter` decides when to solve a display goal (new surface, retry, backoff).
- `cfs`: `CFSPlanner` (convex feasible set algorithm): the problem, the QP pieces and the
  iteration (goal check -> screen -> linearise -> solve -> convergence test).
- `qp`: the QP of one CFS iteration solved exactly over screened rows (active-set
  continuation, quadprog fallback).
- `reference`: `solve_slsqp`, the identical problem for SciPy's SLSQP (the reference).
- `replan`: `Replanner` decides when to replan, runs plans in a background thread or with a
  modelled latency, and serves `reference(t) -> (q_ref, dq_ref, ddq_ref)`.
- `kinematics`: batched capsule distances and gradients along a trajectory.
- `demo`: reproducible planning scenes (tests, benchmarks, examples).
"""

from proact.planning.cfs import (
    CFSConfig,
    CFSPlanner,
    PlanningProblem,
    PlanResult,
    PlanStatus,
    QPPieces,
    predict_human_obstacles,
)
from proact.planning.goals import GoalConfig, GoalSolver, JointGoal, StanceTracker, WorkerAnchor
from proact.planning.kinematics import TrajectoryDistances, TrajectoryKinematics
from proact.planning.presenter import Presentation, Presenter
from proact.planning.reference import solve_slsqp
from proact.planning.replan import (
    FallbackReference,
    Reference,
    ReplanConfig,
    Replanner,
    ReplanStats,
    SplineReference,
)

__all__ = [
    "CFSConfig",
    "CFSPlanner",
    "FallbackReference",
    "GoalConfig",
    "GoalSolver",
    "JointGoal",
    "PlanResult",
    "PlanStatus",
    "PlanningProblem",
    "Presentation",
    "Presenter",
    "QPPieces",
    "Reference",
    "ReplanConfig",
    "ReplanStats",
    "Replanner",
    "SplineReference",
    "StanceTracker",
    "TrajectoryDistances",
    "TrajectoryKinematics",
    "WorkerAnchor",
    "predict_human_obstacles",
    "solve_slsqp",
]
