"""Robot models: any URDF arm via pinocchio, and the Kinova Gen3."""

from proact.robot.distance import PairDistances, min_distance_and_gradient, pair_distances
from proact.robot.gen3 import gen3, gen3_urdf_path
from proact.robot.ik import IKResult, solve_ik
from proact.robot.model import CapsuleSpec, Robot

__all__ = [
    "CapsuleSpec",
    "IKResult",
    "PairDistances",
    "Robot",
    "gen3",
    "gen3_urdf_path",
    "min_distance_and_gradient",
    "pair_distances",
    "solve_ik",
]
