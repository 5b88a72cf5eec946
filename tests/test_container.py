"""The container: the one facing test and the Gen3 carrying the container."""

from __future__ import annotations

import math

import numpy as np
import pytest

from proact.container import (
    FACING_MAX_ANGLE,
    ContainerModel,
    facing_surface_of,
    robot_with_container,
)


def _turned(yaw: float) -> np.ndarray:
    """(4, 4) the container at (0.6, 0, 0.35) m turned by `yaw` [rad] about the vertical."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = (0.6, 0.0, 0.35)
    return T


def test_the_surface_turned_toward_the_viewer_faces_it() -> None:
    """Surface j faces a viewer on +x when the container is turned by -(j - 1) 90 degrees,
    and still within FACING_MAX_ANGLE; beyond that no surface faces."""
    cont = ContainerModel()
    viewer = np.array([1.5, 0.0, 0.35])
    for j in range(1, 5):
        for extra, want in (
            (0.0, j),
            (FACING_MAX_ANGLE - 1e-3, j),
            (FACING_MAX_ANGLE + 1e-3, None),
        ):
            T = _turned(-(j - 1) * math.pi / 2 + extra)
            normals = cont.world_surface_normals(T)
            assert facing_surface_of(normals, viewer - T[:3, 3]) == want
            assert cont.facing_surface(T, viewer) == want


def test_facing_ignores_the_length_of_the_direction_and_needs_one() -> None:
    """Only the direction to the viewer counts; a zero direction faces nothing."""
    normals = ContainerModel().world_surface_normals(np.eye(4))
    for scale in (1e-6, 1.0, 1e3):
        assert facing_surface_of(normals, scale * np.array([0.0, 1.0, 0.0])) == 2
    assert facing_surface_of(normals, np.zeros(3)) is None


def test_a_viewer_above_the_container_faces_only_when_levelled() -> None:
    """Seen from 45 degrees above, no surface faces; the same direction with z zeroed (the
    idealised robot's test, level with the container) faces surface 1."""
    normals = ContainerModel().world_surface_normals(np.eye(4))
    up = np.array([1.0, 0.0, 1.0])
    assert facing_surface_of(normals, up) is None
    assert facing_surface_of(normals, np.array([up[0], up[1], 0.0])) == 1
    assert facing_surface_of(normals, up, max_angle=math.pi / 4 + 1e-9) == 1


def test_robot_with_container_carries_the_container_capsule_last() -> None:
    """The Gen3's capsules plus the container's, on the end effector, the last one."""
    cont = ContainerModel(width=0.3)
    robot = robot_with_container(cont)
    spec = robot.capsule_specs[-1]
    assert spec == cont.capsule_spec()
    assert spec.name == "container" and spec.link == "end_effector_link"
    assert robot_with_container().capsule_specs[-1] == ContainerModel().capsule_spec()
    assert len(robot.capsule_specs) == len(robot_with_container().capsule_specs)
    assert robot_with_container() is not robot_with_container()  # a fresh object each call


@pytest.mark.parametrize("j", [1, 2, 3, 4])
def test_facing_surface_of_agrees_with_the_normals_it_is_given(j: int) -> None:
    """A viewer straight along normal j sees surface j, whatever the container's pose."""
    rng = np.random.default_rng(j)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    normals = ContainerModel().world_surface_normals(
        np.block([[q, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
    )
    assert facing_surface_of(normals, 2.0 * normals[j - 1]) == j
