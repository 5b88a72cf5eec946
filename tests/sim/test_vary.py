"""`vary`: the one validated way to change a scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from proact.errors import ScenarioError
from proact.sim import Scenario
from proact.sim.scenario import load_scenario, vary


def test_vary_merges_nested_changes_and_keeps_the_rest() -> None:
    """A nested mapping changes one key of a sub-config; every other field is the base's."""
    base = Scenario.preset("table1")
    sc = vary(base, {"worker": {"index": 3}, "time_limit": 30.0})
    assert sc.worker.index == 3 and sc.time_limit == 30.0
    assert sc.worker.model == base.worker.model and sc.safety == base.safety
    assert base.time_limit != 30.0  # the base is unchanged (frozen)


def test_vary_validates_again() -> None:
    """Validators run on the result: blocks are sorted, and a bad value is refused."""
    base = Scenario.preset("short")
    assert vary(base, {"blocks": [3, 1]}).blocks == [1, 3]
    with pytest.raises(ScenarioError, match=r"'short'.*time_limit"):
        vary(base, {"time_limit": -1.0})


def test_vary_names_the_scenario_and_a_misspelt_key() -> None:
    with pytest.raises(ScenarioError, match=r"scenario 'short'.*'worker\.indx'.*unknown key"):
        vary(Scenario.preset("short"), {"worker": {"indx": 3}})


def test_relative_layout_file_is_read_beside_the_scenario(tmp_path: Path) -> None:
    """load_scenario resolves a relative layout file against the scenario file's folder."""
    (tmp_path / "layout.yaml").write_text(
        "clusters: [[0.5, 0.3], [0.5, -0.3], [0.7, 0.3], [0.7, -0.3]]\n"
    )
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nlayout: {file: layout.yaml}\n")
    assert load_scenario(f).layout.file == tmp_path / "layout.yaml"
