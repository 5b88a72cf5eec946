"""Control: PD tracking of the planned reference and safety filters (SSA, robust SSA, baselines).

Interfaces live in `proact.control.base`: `RobotState`, `SafetyFilter.filter(state, human,
u_nominal, dt) -> (u, FilterInfo)`.
"""

from proact.control.base import (
    FilterInfo,
    FilterStats,
    FilterStatus,
    RobotState,
    SafetyFilter,
    acceleration_bounds,
    braking_control,
)
from proact.control.tracking import PDTracker, TrackingConfig

__all__ = [
    "FilterInfo",
    "FilterStats",
    "FilterStatus",
    "PDTracker",
    "RobotState",
    "SafetyFilter",
    "TrackingConfig",
    "acceleration_bounds",
    "braking_control",
]
