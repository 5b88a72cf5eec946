"""The safety filters by name: `ControllerName` -> filter class, and `build_filter`.

A scenario names its controller (`proact.sim.scenario.SafetyConfig.controller`) and keeps
each controller's settings under the same name (`SafetyConfig.ssa`, `.robust_ssa`,
`.stop_in_zone`, `.iso_ssm`; `none` has no settings). Adding a filter is one entry in
`FILTERS`, one name in `ControllerName` and, if it has settings, one field of that name.
"""

from __future__ import annotations

from typing import Any, Literal, Protocol

from proact.control.base import SafetyFilter
from proact.control.baselines import NoFilter, SpeedSeparationMonitoring, StopInZone
from proact.control.ssa import SSA, RobustSSA
from proact.human.safety_spec import SafetySpec
from proact.robot import Robot

__all__ = ["FILTERS", "ControllerName", "FilterClass", "FilterSettings", "build_filter"]

ControllerName = Literal["none", "stop_in_zone", "iso_ssm", "ssa", "robust_ssa"]


class FilterClass(Protocol):
    """A safety filter's constructor: ``Filter(robot, spec, config)`` (None: its defaults)."""

    def __call__(self, robot: Robot, spec: SafetySpec, config: Any = None) -> SafetyFilter: ...


class FilterSettings(Protocol):
    """Which filter to build; its settings are the attribute of the same name, if any."""

    @property
    def controller(self) -> ControllerName: ...


FILTERS: dict[ControllerName, FilterClass] = {
    "none": NoFilter,
    "stop_in_zone": StopInZone,
    "iso_ssm": SpeedSeparationMonitoring,
    "ssa": SSA,
    "robust_ssa": RobustSSA,
}


def build_filter(cfg: FilterSettings, robot: Robot, spec: SafetySpec) -> SafetyFilter:
    """The filter `cfg.controller` for `robot` (with the container) and `spec`, configured by
    ``cfg.<controller>`` (e.g. `SafetyConfig.ssa`; a filter without settings gets its defaults)."""
    name = cfg.controller
    return FILTERS[name](robot, spec, getattr(cfg, name, None))
