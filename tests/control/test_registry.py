"""The safety-filter registry: every controller a scenario can name is registered and builds."""

from __future__ import annotations

from typing import get_args

import pytest

from proact.control import FILTERS, ControllerName, SafetyFilter, build_filter
from proact.human.safety_spec import SafetySpec
from proact.sim.scenario import ControllerName as ScenarioControllerName
from proact.sim.scenario import SafetyConfig
from tests.control.scenes import container_robot

ROBOT = container_robot()
SPEC = SafetySpec.default()


def test_every_controller_name_is_registered() -> None:
    """The scenario's names are the registry's, one entry each."""
    assert ScenarioControllerName is ControllerName
    assert sorted(get_args(ControllerName)) == sorted(FILTERS)


@pytest.mark.parametrize("name", get_args(ControllerName))
def test_every_controller_builds_with_the_scenarios_settings(name: str) -> None:
    """`build_filter` gives the registered class, configured from `SafetyConfig.<name>`."""
    cfg = SafetyConfig(controller=name)  # type: ignore[arg-type]
    filt = build_filter(cfg, ROBOT, SPEC)
    assert isinstance(filt, SafetyFilter) and type(filt) is FILTERS[name]
    assert filt.robot is ROBOT and filt.spec is SPEC
    settings = getattr(cfg, name, None)
    if settings is not None:
        assert filt.config == settings


def test_a_changed_setting_reaches_the_filter() -> None:
    cfg = SafetyConfig(controller="ssa").with_changes({"ssa": {"lam": 0.3}})
    assert build_filter(cfg, ROBOT, SPEC).config.lam == 0.3  # type: ignore[attr-defined]
