"""Reproducible planning scenes for tests, benchmarks and examples.

`upright_worker_keypoints` and `leaning_worker_keypoints` give (9, 3) keypoints of a worker
standing across the table (world frame of `proact.layout`), closer than the simulated
worker's stand (`proact.layout.STAND_X` = 1.50 m): mid-hip at x = 1.32 m, shoulders 0.52 m
above the table top, 0.18 m to either side. `crossing_scene` is a problem in which the Gen3
carries the container from one side of the worker to the other while the worker leans in, so
that the straight joint-space path passes through the forbidden zone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from proact.container import ContainerModel, robot_with_container
from proact.geometry import Capsules
from proact.human.body import BodyModel
from proact.robot.model import Robot

__all__ = [
    "CrossingScene",
    "crossing_scene",
    "leaning_worker_keypoints",
    "tool_down_pose",
    "upright_worker_keypoints",
]

FloatArray = NDArray[np.float64]

HOME_Q = np.deg2rad([0.0, 15.0, 180.0, -130.0, 0.0, 55.0, 90.0])  # Kinova's "home" [rad]


def upright_worker_keypoints(hip_x: float = 1.32, hip_y: float = 0.0) -> FloatArray:
    """(9, 3) keypoints [m] of an upright worker facing -x, arms hanging to the table."""
    return leaning_worker_keypoints(0.0, hip_x=hip_x, hip_y=hip_y)


def leaning_worker_keypoints(
    flexion: float, *, hip_x: float = 1.32, hip_y: float = 0.0
) -> FloatArray:
    """(9, 3) keypoints of a worker whose trunk leans toward the robot by `flexion` [rad].

    Trunk 0.51 m (hip 0.08 m above the table top), shoulders 0.18 m to each side, upper arm
    0.33 m, forearm 0.26 m; the hands rest forward on the table.
    """
    hip = np.array([hip_x, hip_y, 0.08])
    up = np.array([-np.sin(flexion), 0.0, np.cos(flexion)])
    fwd = np.array([-np.cos(flexion), 0.0, -np.sin(flexion)])
    neck = hip + 0.51 * up
    nose = neck + 0.2 * (np.cos(0.45) * up + np.sin(0.45) * fwd)
    side = np.array([0.0, 1.0, 0.0])  # the worker's right, facing -x
    kp = np.zeros((9, 3))
    kp[0], kp[1], kp[8] = nose, neck, hip
    for sgn, (i_sh, i_el, i_wr) in ((1.0, (2, 3, 4)), (-1.0, (5, 6, 7))):
        sh = neck + 0.18 * sgn * side - 0.02 * up
        el = sh + np.array([-0.09, 0.03 * sgn, -0.31])
        wr = el + np.array([-0.12, -0.04 * sgn, -0.22])
        kp[i_sh], kp[i_el], kp[i_wr] = sh, el, wr
    return kp


def tool_down_pose(center: FloatArray, yaw: float, container: ContainerModel) -> FloatArray:
    """T_world_ee (4, 4) holding the container centre at `center` (3,) with its axis
    vertical (tool z pointing down), turned by `yaw` [rad] about the vertical."""
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R = Rz @ np.diag([1.0, -1.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(center, dtype=np.float64) - R @ container.T_ee_container[:3, 3]
    return T


class CrossingScene(NamedTuple):
    robot: Robot
    q_start: FloatArray  # (7,) [rad]
    q_goal: FloatArray  # (7,) [rad]
    obstacles: Capsules  # the human (and fixtures) as capsules
    d_min: FloatArray  # (m,) [m] per obstacle capsule


def crossing_scene(
    flexion: float = 0.55, *, swing: float = 0.9, fixtures: bool = True
) -> CrossingScene:
    """From Kinova's home pose turned by +`swing` [rad] at the base to -`swing`, carrying
    the container across the front of a worker who leans in by `flexion` [rad]: the
    straight joint-space path sweeps the container through the worker's forbidden zone.

    Obstacles: all 8 body parts of the worker (avoided parts with d_min 0.35 m, the right
    forearm and hand with 0.05 m) plus, with `fixtures`, 2 static capsules (a parts bin
    and a fixture post on the table, d_min 0.05 m): 10 capsules.
    """
    robot = robot_with_container()
    body = BodyModel().capsules(leaning_worker_keypoints(flexion))
    d_min = [0.05 if n in ("r_forearm", "r_hand") else 0.35 for n in body.names or ()]
    obstacles = body
    if fixtures:
        fx = Capsules(
            np.array([[0.25, 0.65, 0.05], [0.2, -0.7, 0.0]]),
            np.array([[0.45, 0.65, 0.05], [0.2, -0.7, 0.5]]),
            np.array([0.05, 0.04]),
            ("bin", "post"),
        )
        obstacles = Capsules.concatenate([body, fx])
        d_min += [0.05, 0.05]
    q_start = HOME_Q.copy()
    q_start[0] = swing
    q_goal = HOME_Q.copy()
    q_goal[0] = -swing
    return CrossingScene(robot, q_start, q_goal, obstacles, np.asarray(d_min))
