"""Shared scenes for the control tests: the container-holding Gen3, a worker across the table.

The worker stands on +x facing -x; `worker_keypoints(x0, y0)` gives BODY_25 upper-body
keypoints (9, 3) [m] with the neck at (x0, y0, 0.55), the right hand forward over the table and
the left arm hanging. `simulate` runs a double integrator (q, dq) under a safety filter.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from proact.container import robot_with_container
from proact.control.base import FilterInfo, RobotState, SafetyFilter
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.robot import Robot

FloatArray = NDArray[np.float64]

Q_HOME = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.9, 0.0])  # container held toward +x, z ~ 0.23 m
BODY = BodyModel()

_KP_REL = np.array(
    [
        [-0.08, 0.0, 0.72],  # nose
        [0.0, 0.0, 0.55],  # neck
        [0.0, -0.2, 0.52],  # r_shoulder
        [-0.1, -0.25, 0.25],  # r_elbow
        [-0.3, -0.2, 0.15],  # r_wrist (working hand over the table)
        [0.0, 0.2, 0.52],  # l_shoulder
        [0.05, 0.25, 0.25],  # l_elbow
        [0.0, 0.22, 0.0],  # l_wrist (hanging)
        [0.05, 0.0, 0.05],  # mid_hip
    ]
)


def container_robot() -> Robot:
    """The Gen3 holding the container."""
    return robot_with_container()


def worker_keypoints(x0: float = 1.1, y0: float = 0.0) -> FloatArray:
    """(9, 3) keypoints of an upright worker whose neck is at (x0, y0, 0.55) [m]."""
    kp = _KP_REL.copy()
    kp[:, 0] += x0
    kp[:, 1] += y0
    return kp


def estimate(
    keypoints: FloatArray,
    velocity: FloatArray | None = None,
    *,
    pos_bound: float = 0.0,
    vel_bound: float = 0.0,
    stamp: float = 0.0,
) -> HumanEstimate:
    """A valid estimate of a rigidly translating worker (all parts at `velocity` (3,) [m/s])."""
    caps = BODY.capsules(keypoints)
    n = len(caps)
    v = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=np.float64)
    vv = np.tile(v, (n, 1))
    return HumanEstimate(
        caps, vv, vv.copy(), np.full(n, pos_bound), np.full(n, vel_bound), True, stamp, 0.0
    )


@dataclass
class Trace:
    """A closed-loop run: per step the filter info, the TRUE min distance to avoided parts."""

    infos: list[FilterInfo]
    true_min_distance: FloatArray  # (steps,) [m], from the true human
    q: FloatArray  # (steps + 1, dof)


def simulate(
    filt: SafetyFilter,
    q0: FloatArray,
    human_at: Callable[[float], tuple[FloatArray, FloatArray]],
    nominal: Callable[[RobotState], FloatArray],
    *,
    dt: float,
    steps: int,
    perceive: Callable[[float, FloatArray, FloatArray], HumanEstimate] | None = None,
    true_distance: Callable[[FloatArray, FloatArray], float] | None = None,
) -> Trace:
    """Double integrator q'' = u under `filt` for `steps` steps of `dt` [s].

    `human_at(t) -> (keypoints (9, 3), velocity (3,))` is the true worker; `perceive(t, kp, v)`
    what the filter sees (default: exact); `true_distance(q, kp)` the monitored true distance.
    """
    state = RobotState(q0, np.zeros_like(q0), 0.0)
    infos: list[FilterInfo] = []
    dists = np.empty(steps)
    qs = [state.q.copy()]
    for k in range(steps):
        t = k * dt
        kp, v = human_at(t)
        est = estimate(kp, v, stamp=t) if perceive is None else perceive(t, kp, v)
        u, info = filt.filter(state, est, nominal(state), dt)
        infos.append(info)
        q = state.q + state.dq * dt + 0.5 * u * dt**2
        dq = state.dq + u * dt
        state = RobotState(q, dq, t + dt)
        qs.append(q.copy())
        kp_next, _ = human_at(t + dt)
        dists[k] = true_distance(q, kp_next) if true_distance is not None else info.min_distance
    return Trace(infos, dists, np.asarray(qs))


def avoided_distance(
    robot: Robot, avoided: tuple[str, ...], q: FloatArray, kp: FloatArray
) -> float:
    """True min distance [m] between the robot at q and the worker's `avoided` parts."""
    from proact.robot import pair_distances

    caps = BODY.capsules(kp)
    names = caps.names or ()
    idx = [i for i, n in enumerate(names) if n in avoided]
    return float(pair_distances(robot, q, caps.subset(idx)).dist.min())
