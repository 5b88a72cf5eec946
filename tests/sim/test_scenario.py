"""Scenario files: every preset loads; a bad file gives one clear ScenarioError."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.errors import ScenarioError
from proact.sim import Scenario, load_scenario, preset_names


@pytest.mark.parametrize("name", preset_names())
def test_every_preset_loads(name: str) -> None:
    sc = Scenario.preset(name)
    assert isinstance(sc, Scenario)


def test_presets_include_demo_and_short() -> None:
    assert {"demo", "short"} <= set(preset_names())


def test_typo_key_names_file_and_key(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("system: proactive\nsafety: {controler: ssa}\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    msg = str(exc.value)
    assert str(f) in msg and "safety.controler" in msg and "unknown key" in msg


def test_bad_value_names_the_key(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("system: psychic\n")
    with pytest.raises(ScenarioError, match=r"key 'system'"):
        load_scenario(f)


def test_bad_blocks_and_rates_are_rejected(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("blocks: [1, 1, 13]\n")
    with pytest.raises(ScenarioError, match="blocks"):
        load_scenario(f)
    f.write_text("rates: {physics_dt: 0.003, control_dt: 0.02}\n")
    with pytest.raises(ScenarioError, match="whole multiple"):
        load_scenario(f)


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    f = tmp_path / "broken.yaml"
    f.write_text("system: [proactive\n")
    with pytest.raises(ScenarioError, match="invalid YAML"):
        load_scenario(f)


def test_unknown_preset_lists_the_presets() -> None:
    with pytest.raises(ScenarioError, match="demo"):
        Scenario.preset("no_such_preset")


def test_worker_params_layer_scene_defaults_under_the_scenario_keys() -> None:
    """Scene defaults apply to default and population workers; keys given in the file win."""
    from proact.sim.build import worker_params
    from proact.sim.scenario import SCENE_WORKER_DEFAULTS, WorkerConfig

    p = worker_params(WorkerConfig())
    assert p.insert_standoff == SCENE_WORKER_DEFAULTS["insert_standoff"]
    p = worker_params(WorkerConfig.model_validate({"params": {"posture": "proactive"}}))
    assert p.posture == "proactive"
    assert p.insert_standoff == SCENE_WORKER_DEFAULTS["insert_standoff"]
    p = worker_params(WorkerConfig.model_validate({"params": {"insert_standoff": 0.2}}))
    assert p.insert_standoff == 0.2
    a = worker_params(WorkerConfig(model="population", index=4, population_seed=1))
    b = worker_params(WorkerConfig(model="population", index=4, population_seed=1))
    c = worker_params(WorkerConfig(model="population", index=5, population_seed=1))
    assert a == b and a != c
    assert a.insert_standoff == SCENE_WORKER_DEFAULTS["insert_standoff"]


def test_study_variants_keep_the_population_members_own_parameters() -> None:
    """Regression: `vary` dumps and re-validates the scenario; with `params` as a full
    WorkerParams every key counted as given, so every population member became the default
    worker (stature 1.75 m, speed 1.0, insert_standoff 0.25) in every study."""
    from proact.human.population import sample_population
    from proact.sim.build import worker_params
    from proact.sim.scenario import SCENE_WORKER_DEFAULTS, vary

    pop = sample_population(50, np.random.default_rng(0))
    base = Scenario.preset("table1")
    for i in (0, 3, 7):
        sc = vary(base, {"worker": {"model": "population", "index": i}, "layout": {"seed": 9}})
        p = worker_params(sc.worker)
        assert p.stature == pop[i].stature and p.speed == pop[i].speed
        assert p.insert_standoff == SCENE_WORKER_DEFAULTS["insert_standoff"]
        again = Scenario.model_validate(sc.model_dump(mode="json"))
        assert worker_params(again.worker) == p
    assert (
        len(
            {
                worker_params(
                    vary(base, {"worker": {"model": "population", "index": i}}).worker
                ).stature
                for i in range(10)
            }
        )
        > 3
    )


def test_unknown_worker_parameter_is_named() -> None:
    from proact.sim.scenario import WorkerConfig

    with pytest.raises(ValueError, match="statue"):
        WorkerConfig.model_validate({"params": {"statue": 1.8}})
    with pytest.raises(ValueError, match="speed"):
        WorkerConfig.model_validate({"params": {"speed": -1.0}})


def test_part_lambdas_reach_the_spec_mirrored_for_a_left_hander() -> None:
    """`safety.part_lam` / `part_kappa` name parts as for a right-handed worker: a left-handed
    worker's free hand is the right one. Unknown parts are named."""
    from proact.sim.build import safety_spec
    from proact.sim.scenario import vary

    sc = vary(
        Scenario.preset("safety_upright"),
        {"safety": {"part_lam": {"l_hand": 0.3}, "part_kappa": {"head": 0.4}}},
    )
    right, left = safety_spec(sc, "right"), safety_spec(sc, "left")
    assert right.lam("l_hand") == 0.3 and right.lam("r_upper_arm") is None
    assert left.lam("r_hand") == 0.3 and left.rule("head").kappa == 0.4
    with pytest.raises(ScenarioError, match="nose"):
        vary(Scenario.preset("safety_upright"), {"safety": {"part_lam": {"nose": 0.2}}})


def test_part_d_min_reaches_the_spec_and_is_checked() -> None:
    """`safety.part_d_min` raises single avoided parts' d_min (mirrored for a left-handed
    worker); an unknown part, a value below `d_min` or a working-hand part is named."""
    from proact.sim.build import safety_spec
    from proact.sim.scenario import vary

    sc = vary(Scenario.preset("safety_upright"), {"safety": {"part_d_min": {"l_hand": 0.4}}})
    right, left = safety_spec(sc, "right"), safety_spec(sc, "left")
    assert right.d_min("l_hand") == 0.4 and left.d_min("r_hand") == 0.4
    assert right.d_min("torso") == sc.safety.d_min
    with pytest.raises(ScenarioError, match="nose"):
        vary(Scenario.preset("safety_upright"), {"safety": {"part_d_min": {"nose": 0.4}}})
    with pytest.raises(ScenarioError, match="below d_min"):
        vary(Scenario.preset("safety_upright"), {"safety": {"part_d_min": {"torso": 0.3}}})
    with pytest.raises(ScenarioError, match="working hand"):
        vary(Scenario.preset("safety_upright"), {"safety": {"part_d_min": {"r_hand": 0.4}}})


def test_an_empty_part_d_min_is_left_out_of_the_dump() -> None:
    """Without the option the scenario dumps as before the key existed (the identity
    fingerprints hold the dump); with it the dump carries it and loads back equal."""
    from proact.sim.scenario import vary

    sc = Scenario.preset("safety_upright")
    assert "part_d_min" not in sc.model_dump(mode="json")["safety"]
    opt = vary(sc, {"safety": {"part_d_min": {"head": 0.37}}})
    dump = opt.model_dump(mode="json")
    assert dump["safety"]["part_d_min"] == {"head": 0.37}
    assert Scenario.model_validate(dump) == opt


def test_part_margin_time_reaches_the_spec_and_is_checked() -> None:
    """`safety.part_margin_time` (with `margin_deadband`) sets avoided parts' speed margin
    (mirrored for a left-handed worker); an unknown or working-hand part or a time beyond
    1 s is named. The default is the free hand's (0.45 s, 0.6 m/s); switched off (empty) the
    dump has neither key (as before the keys existed); with it the dump loads back equal."""
    from proact.sim.build import safety_spec
    from proact.sim.scenario import vary

    base = Scenario.preset("safety_upright")
    sc = vary(base, {"safety": {"part_margin_time": {"l_hand": 0.45}, "margin_deadband": 0.2}})
    right, left = safety_spec(sc, "right"), safety_spec(sc, "left")
    assert right.rule("l_hand").margin_time == 0.45 and right.rule("l_hand").margin_deadband == 0.2
    assert left.rule("r_hand").margin_time == 0.45 and left.rule("head").margin_time is None
    for bad, match in (({"nose": 0.2}, "nose"), ({"r_forearm": 0.2}, "working hand"),
                       ({"head": 2.0}, "head")):  # fmt: skip
        with pytest.raises(ScenarioError, match=match):
            vary(base, {"safety": {"part_margin_time": bad}})
    assert base.safety.part_margin_time == {"l_forearm": 0.45, "l_hand": 0.45}
    assert base.safety.margin_deadband == 0.6
    from proact.sim.scenario import SafetyConfig

    dump = SafetyConfig(part_margin_time={}).model_dump(mode="json")
    assert "part_margin_time" not in dump and "margin_deadband" not in dump
    zero = vary(base, {"safety": {"part_margin_time": {"l_forearm": 0.0, "l_hand": 0.0}}})
    assert safety_spec(zero, "right").rule("l_hand").margin_time == 0.0  # zeros: no margin
    got = sc.model_dump(mode="json")
    assert got["safety"]["part_margin_time"] == {"l_forearm": 0.45, "l_hand": 0.45}
    assert Scenario.model_validate(got) == sc
