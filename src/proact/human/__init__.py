"""The human side: body geometry, safety specification, human estimates, simulated workers."""

from proact.human.body import KEYPOINTS, PARTS, BodyModel
from proact.human.estimate import HumanEstimate

__all__ = ["KEYPOINTS", "PARTS", "BodyModel", "HumanEstimate"]
