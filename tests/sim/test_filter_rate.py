"""The safety filter's rate setting (`RatesConfig.filter_substeps`, `System.filter_substeps`)."""

from __future__ import annotations

import numpy as np
import pytest

from proact.control import RobotState
from proact.errors import ConfigError
from proact.sim import Scenario
from proact.sim.build import Episode, build_episode
from proact.sim.episode import run
from proact.sim.scenario import RatesConfig, vary
from proact.sim.system import SimRobot, SubSteppedRobot


def test_filter_substeps_must_divide_the_physics_steps() -> None:
    assert RatesConfig(filter_substeps=5).filter_substeps == 5
    with pytest.raises(ConfigError, match="filter_substeps"):
        vary(Scenario.preset("short"), {"rates": {"filter_substeps": 4}})


def _episode(k: int, seed: int = 3, limit: float = 1.5) -> Episode:
    sc = vary(Scenario.preset("short"), {"rates": {"filter_substeps": k}, "time_limit": limit})
    return build_episode(sc, np.random.default_rng(seed))


def test_the_filter_runs_k_times_a_tick_and_the_default_is_unchanged() -> None:
    """k = 3: the filter counts three ticks per control tick; k = 1 is the default episode."""
    ep3 = _episode(3)
    log3 = run(ep3, seed=3)
    n = len(log3["t"])
    assert ep3.system.safety.stats.ticks == 3 * n
    ep1, ep_default = (
        _episode(1),
        build_episode(
            vary(Scenario.preset("short"), {"time_limit": 1.5}), np.random.default_rng(3)
        ),
    )
    log1, log_d = run(ep1, seed=3), run(ep_default, seed=3)
    for key in ("q", "dq", "u"):
        np.testing.assert_array_equal(log1[key], log_d[key])


def test_sub_steps_integrate_the_same_motion_as_one_command() -> None:
    """k commands of u for control_dt / k each move the arm as one command of u (the physics
    steps are the same)."""
    a, b = _episode(1), _episode(1)
    ra = SimRobot(a.world, 0.03, 15)
    rb = SimRobot(b.world, 0.03, 15)
    assert isinstance(rb, SubSteppedRobot)
    u = np.linspace(-1.0, 1.0, a.world.robot.dof)
    ra.command(u)
    for _ in range(5):
        rb.command_for(u, 5)
    sa, sb = ra.read(), rb.read()
    assert isinstance(sa, RobotState)
    np.testing.assert_allclose(sa.q, sb.q, atol=1e-12)
    np.testing.assert_allclose(sa.dq, sb.dq, atol=1e-12)
    with pytest.raises(ValueError, match="do not divide"):
        rb.command_for(u, 4)
