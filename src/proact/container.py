"""The container the robot holds: its surfaces, holes, capsule model and mounting.

Frames: the container frame C has its origin at the box centre and its z axis along the
robot's tool axis (the end effector's z); the four side surfaces j = 1..4 have outward
normals at 0, 90, 180, 270 degrees about z: +x, +y, -x, -y. Block i (1..12) goes into hole
(i - 1) % 3 of surface ceil(i / 3); a surface's three holes lie along z on its face.

The robot "displays surface j" by turning the container so that n_j points at the worker
(see `proact.planning.goals`); `facing_surface_of(normals, to_viewer)` is the one test of
which surface faces a viewer (within `FACING_MAX_ANGLE`). The container is modelled, for
distances, as one capsule around its z axis that encloses the box;
`robot_with_container()` is the Gen3 carrying it (its last capsule).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.robot.gen3 import gen3
from proact.robot.model import CapsuleSpec, Robot

__all__ = [
    "FACING_MAX_ANGLE",
    "N_BLOCKS",
    "N_SURFACES",
    "ContainerModel",
    "container_turn_cost",
    "facing_surface_of",
    "robot_with_container",
    "surface_of_block",
]

N_SURFACES = 4
N_BLOCKS = 12
FACING_MAX_ANGLE = 0.35  # [rad] a surface faces the viewer when its normal is this close
FloatArray = NDArray[np.float64]


def surface_of_block(block: int) -> int:
    """Surface (1..4) of block (1..12): ceil(block / 3)."""
    if not 1 <= block <= N_BLOCKS:
        raise ValueError(f"block must be in 1..{N_BLOCKS}, got {block}")
    return (block - 1) // 3 + 1


def facing_surface_of(
    normals_world: FloatArray, to_viewer: FloatArray, max_angle: float = FACING_MAX_ANGLE
) -> int | None:
    """The surface (1..4) whose outward normal points at the viewer within `max_angle` [rad].

    `normals_world` (4, 3): the unit outward normals of surfaces 1..4 (world frame);
    `to_viewer` (3,): the direction from the container to the viewer, any length (a caller
    that wants the test level with the container zeroes its z first). None when no normal
    is that close, or when `to_viewer` is shorter than 1 nm (no direction).
    """
    n = float(np.linalg.norm(to_viewer))
    if n < 1e-9:
        return None
    cosines = normals_world @ (to_viewer / n)
    j = int(np.argmax(cosines))
    return j + 1 if cosines[j] >= np.cos(max_angle) else None


def robot_with_container(container: ContainerModel | None = None) -> Robot:
    """The Gen3 holding `container` (default `ContainerModel()`): its capsule appended last."""
    c = ContainerModel() if container is None else container
    return gen3().with_capsules([c.capsule_spec()])


@dataclass(frozen=True)
class ContainerModel:
    """A box of `width` x `width` cross-section and `length` along its axis [m].

    `mount_offset` [m] is the distance along the tool z axis from the end-effector frame to
    the container centre (gripper plus half the box).
    """

    width: float = 0.20  # [m] side of the square cross-section
    length: float = 0.24  # [m] along the axis
    mount_offset: float = 0.18  # [m] from end_effector_link origin to the box centre
    hole_spacing: float = 0.07  # [m] between holes along the axis

    @property
    def T_ee_container(self) -> FloatArray:
        """(4, 4) pose of the container frame in the end-effector frame."""
        T = np.eye(4)
        T[2, 3] = self.mount_offset
        return T

    def surface_normal(self, surface: int) -> FloatArray:
        """Outward unit normal (3,) of `surface` (1..4) in the container frame."""
        if not 1 <= surface <= N_SURFACES:
            raise ValueError(f"surface must be in 1..{N_SURFACES}, got {surface}")
        ang = (surface - 1) * np.pi / 2
        return np.array([np.cos(ang), np.sin(ang), 0.0])

    def surface_center(self, surface: int) -> FloatArray:
        """Centre (3,) of `surface` in the container frame."""
        return 0.5 * self.width * self.surface_normal(surface)

    def hole_position(self, block: int) -> FloatArray:
        """Position (3,) of block's hole in the container frame."""
        s = surface_of_block(block)
        k = (block - 1) % 3
        return self.surface_center(s) + np.array([0.0, 0.0, (k - 1) * self.hole_spacing])

    def hole_positions(self) -> FloatArray:
        """(12, 3) hole positions of blocks 1..12 in the container frame."""
        return np.stack([self.hole_position(i) for i in range(1, N_BLOCKS + 1)])

    def capsule_spec(self, link: str = "end_effector_link") -> CapsuleSpec:
        """One capsule enclosing the box, attached to `link` (the end effector)."""
        half_w = 0.5 * self.width
        corner = np.hypot(half_w, half_w)  # farthest point of the cross-section from the axis
        # Choose the axis half-length h so that a radius r = corner + margin covers the box
        # corners at +-length/2: need (length/2 - h)^2 + corner^2 <= r^2.
        r = corner + 0.01
        h = max(0.0, 0.5 * self.length - float(np.sqrt(max(r**2 - corner**2, 0.0))))
        z0 = self.mount_offset
        return CapsuleSpec(link, (0.0, 0.0, z0 - h), (0.0, 0.0, z0 + h), r, name="container")

    def world_surface_normals(self, T_world_container: ArrayLike) -> FloatArray:
        """(4, 3) outward normals of surfaces 1..4 in the world frame."""
        R = np.asarray(T_world_container, dtype=np.float64)[:3, :3]
        return np.stack([R @ self.surface_normal(j) for j in range(1, N_SURFACES + 1)])

    def world_hole_positions(self, T_world_container: ArrayLike) -> FloatArray:
        """(12, 3) hole positions in the world frame."""
        T = np.asarray(T_world_container, dtype=np.float64)
        return self.hole_positions() @ T[:3, :3].T + T[:3, 3]

    def facing_surface(
        self,
        T_world_container: ArrayLike,
        viewer: ArrayLike,
        *,
        max_angle: float = FACING_MAX_ANGLE,
    ) -> int | None:
        """The surface whose normal points at `viewer` (3,) within `max_angle` [rad], if any."""
        T = np.asarray(T_world_container, dtype=np.float64)
        to_viewer = np.asarray(viewer, dtype=np.float64) - T[:3, 3]
        return facing_surface_of(self.world_surface_normals(T), to_viewer, max_angle)


def container_turn_cost(a: int | str, b: int | str) -> float:
    """[rad] the container's turn from showing surface `a` to showing `b` (the angle between
    their outward normals); named sides other than 1..4 cost a quarter turn unless equal.

    The turn cost of `proact.policy.CollaborationPolicy`'s pre-positioning."""
    if a == b:
        return 0.0
    if not (isinstance(a, int) and isinstance(b, int) and 1 <= a <= 4 and 1 <= b <= 4):
        return float(np.pi / 2)
    return float(_turn_table()[a - 1, b - 1])


@lru_cache(maxsize=1)
def _turn_table() -> FloatArray:
    """(4, 4) [rad] angles between the container's surface normals (computed once)."""
    c = ContainerModel()
    n = np.stack([c.surface_normal(j) for j in range(1, 5)])
    table = np.arccos(np.clip(n @ n.T, -1.0, 1.0))
    table.flags.writeable = False
    return table
