"""Control: PD tracking of the planned reference and safety filters (SSA, robust SSA, baselines).

Interfaces live in `proact.control.base`: `RobotState`, `SafetyFilter.filter(state, human,
u_nominal, dt) -> (u, FilterInfo)`. Every filter is built as ``Filter(robot, spec, config)``;
`proact.control.registry` names them (`FILTERS`, `build_filter(settings, robot, spec)`).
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
from proact.control.baselines import (
    NoFilter,
    NoFilterConfig,
    SpeedSeparationMonitoring,
    SSMConfig,
    StopInZone,
    StopInZoneConfig,
)
from proact.control.registry import FILTERS, ControllerName, build_filter
from proact.control.safety_index import SafetyIndex
from proact.control.ssa import SSA, RobustSSA, RobustSSAConfig, SSAConfig, solve_projection
from proact.control.tracking import PDTracker, TrackingConfig

__all__ = [
    "FILTERS",
    "SSA",
    "ControllerName",
    "FilterInfo",
    "FilterStats",
    "FilterStatus",
    "NoFilter",
    "NoFilterConfig",
    "PDTracker",
    "RobotState",
    "RobustSSA",
    "RobustSSAConfig",
    "SSAConfig",
    "SSMConfig",
    "SafetyFilter",
    "SafetyIndex",
    "SpeedSeparationMonitoring",
    "StopInZone",
    "StopInZoneConfig",
    "TrackingConfig",
    "acceleration_bounds",
    "braking_control",
    "build_filter",
    "solve_projection",
]
