"""The Kinova Gen3 7-DOF arm: kinematics, Kinova's limits and a capsule model of its links.

Kinematics: `data/gen3.urdf`, proact's own URDF with the joint placements Kinova publishes for
the Gen3 7-DOF without vision module (kortex_description, ARM V12); it reproduces Kinova's
URDF to machine precision (tests/robot/test_fk_reference.py).

Limits (Kinova's published figures):
- position: joints 2, 4, 6 at +-2.24, +-2.57, +-2.09 rad; joints 1, 3, 5, 7 continuous.
- velocity and acceleration: Kinova's MoveIt hard limits for the 7-DOF arm
  (kortex_move_it_config, hard_joint_limits): 1.33 rad/s and 4.94 rad/s^2 for joints 1-4,
  1.16 rad/s and 9.5 rad/s^2 for joints 5-7. (The URDF velocity limits, 1.3963 and 1.2218 rad/s,
  are slightly above these; we take the lower, hard figures.)

Capsules: one per link, on the segment from the link's joint to the next joint (or the tool
flange), with radii that enclose the link shells. The figures come from the Gen3 user guide
outline drawings: the large actuators (joints 1-4) are about 100-110 mm across their housings,
the small ones (joints 5-7) about 80-90 mm, the base about 110 mm (mounting flange excluded),
the bracelet/interface module about 90 mm. Each radius is half the housing width plus about
5 mm of margin, so the capsules over-approximate the arm:

    link                      radius [m]
    base_link                 0.060
    shoulder_link             0.060
    half_arm_1_link           0.060
    half_arm_2_link           0.060
    forearm_link              0.055
    spherical_wrist_1_link    0.050
    spherical_wrist_2_link    0.050
    bracelet_link             0.050

The actuator housings around each joint axis lie inside the sphere swept by the capsule ends
(radius >= half-housing), so the joints are covered too.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

from proact.robot.model import EE_LINK, CapsuleSpec, Robot

__all__ = ["GEN3_A_MAX", "GEN3_CAPSULES", "GEN3_V_MAX", "gen3", "gen3_urdf_path"]

GEN3_V_MAX = (1.33, 1.33, 1.33, 1.33, 1.16, 1.16, 1.16)  # [rad/s]
GEN3_A_MAX = (4.94, 4.94, 4.94, 4.94, 9.5, 9.5, 9.5)  # [rad/s^2]

# Segment end points in each link's own frame [m]: from the link origin (its joint) to the
# origin of the next joint, as given by the URDF joint placements.
GEN3_CAPSULES: tuple[CapsuleSpec, ...] = (
    CapsuleSpec("base_link", (0.0, 0.0, 0.03), (0.0, 0.0, 0.15643), 0.060),
    CapsuleSpec("shoulder_link", (0.0, 0.0, 0.0), (0.0, 0.005375, -0.12838), 0.060),
    CapsuleSpec("half_arm_1_link", (0.0, 0.0, 0.0), (0.0, -0.21038, -0.006375), 0.060),
    CapsuleSpec("half_arm_2_link", (0.0, 0.0, 0.0), (0.0, 0.006375, -0.21038), 0.060),
    CapsuleSpec("forearm_link", (0.0, 0.0, 0.0), (0.0, -0.20843, -0.006375), 0.055),
    CapsuleSpec("spherical_wrist_1_link", (0.0, 0.0, 0.0), (0.0, 0.00017505, -0.10593), 0.050),
    CapsuleSpec("spherical_wrist_2_link", (0.0, 0.0, 0.0), (0.0, -0.10593, -0.00017505), 0.050),
    CapsuleSpec("bracelet_link", (0.0, 0.0, 0.0), (0.0, 0.0, -0.0615), 0.050),
)


def gen3_urdf_path() -> Path:
    """Path of proact's Gen3 URDF shipped with the package."""
    return Path(str(resources.files("proact.robot") / "data" / "gen3.urdf"))


@lru_cache(maxsize=1)
def _gen3_cached() -> Robot:
    return Robot.from_urdf(
        gen3_urdf_path(), GEN3_CAPSULES, v_max=GEN3_V_MAX, a_max=GEN3_A_MAX, ee_link=EE_LINK
    )


def gen3() -> Robot:
    """The Kinova Gen3 7-DOF (a fresh object each call; safe to modify via `with_capsules`)."""
    base = _gen3_cached()
    return base.with_capsules((), replace=False)
