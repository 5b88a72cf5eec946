"""Safety specification: the paper's default, mirroring, YAML loading and validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from proact.errors import ConfigError
from proact.human.body import PARTS
from proact.human.safety_spec import (
    FOREARM_MAX_APPROACH_SPEED,
    HAND_MAX_APPROACH_SPEED,
    PartRule,
    SafetySpec,
    mirror_part,
)

SPECS = Path(__file__).parents[2] / "src" / "proact" / "human" / "specs"


def test_default_is_the_papers_right_handed_spec() -> None:
    """Right forearm and hand allowed, every other part avoided, d_min = 0.35 m everywhere."""
    spec = SafetySpec.default()
    assert spec.allowed_parts == ("r_forearm", "r_hand")
    assert set(spec.avoided_parts) == set(PARTS) - {"r_forearm", "r_hand"}
    assert all(spec.d_min(p) == pytest.approx(0.35) for p in PARTS)
    assert spec.max_approach_speed("r_hand") == HAND_MAX_APPROACH_SPEED
    assert spec.max_approach_speed("r_forearm") == FOREARM_MAX_APPROACH_SPEED
    assert spec.max_approach_speed("head") is None


def test_iso_ts_15066_speed_figures_match_the_documented_formula() -> None:
    """Caps are F / sqrt(m k): hand 280 N, 0.6 kg, 75 N/mm; forearm 320 N, 2 kg, 40 N/mm."""
    v_hand = 280.0 / (0.6 * 75e3) ** 0.5
    v_forearm = 320.0 / (2.0 * 40e3) ** 0.5
    assert v_hand == pytest.approx(1.32, abs=0.01)
    assert v_forearm == pytest.approx(1.13, abs=0.01)
    assert HAND_MAX_APPROACH_SPEED <= v_hand
    assert FOREARM_MAX_APPROACH_SPEED <= v_forearm


def test_left_handed_default_is_the_mirror_image() -> None:
    spec = SafetySpec.default("left")
    assert spec.allowed_parts == ("l_forearm", "l_hand")
    assert spec.handedness == "left"
    assert spec.mirrored() == SafetySpec.default("right")
    for p in PARTS:
        assert spec.rule(p) == SafetySpec.default().rule(mirror_part(p))


def test_bad_handedness_is_rejected() -> None:
    with pytest.raises(ConfigError, match="handedness"):
        SafetySpec.default("both")


def test_parts_left_out_get_the_default_rule() -> None:
    """A spec listing only some parts covers all parts; the rest get `default_rule`."""
    spec = SafetySpec(
        rules={"r_hand": PartRule(avoid=False)}, default_rule=PartRule(avoid=True, d_min=0.5)
    )
    assert set(spec.rules) == set(PARTS)
    assert spec.allowed_parts == ("r_hand",)
    assert spec.d_min("head") == 0.5


def test_shipped_yaml_files_equal_the_built_in_defaults() -> None:
    assert SafetySpec.from_yaml(SPECS / "paper_right.yaml") == SafetySpec.default("right")
    assert SafetySpec.from_yaml(SPECS / "paper_left.yaml") == SafetySpec.default("left")


@pytest.mark.parametrize(
    ("text", "key", "what"),
    [
        ("rules:\n  r_hnd: {avoid: false}\n", "rules", "r_hnd"),
        ("rules:\n  head: {avoid: true, d_min: -0.1}\n", "rules.head.d_min", "greater than 0"),
        ("rules:\n  head: {avoid: true, d_min: abc}\n", "rules.head.d_min", "number"),
        ("rules:\n  head: {avoid: true, dmin: 0.3}\n", "rules.head.dmin", "unknown key"),
        ("rules:\n  head: {avoid: true, max_approach_speed: 0.5}\n", "rules.head", "allowed"),
        ("default_rule: {avoid: true, d_min: 0}\n", "default_rule.d_min", "greater than 0"),
        ("handedness: both\n", "handedness", "right"),
    ],
)
def test_bad_yaml_names_file_and_key(tmp_path: Path, text: str, key: str, what: str) -> None:
    """Unknown parts and bad values raise ConfigError naming the file, the key and the fault."""
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        SafetySpec.from_yaml(path)
    msg = str(err.value)
    assert str(path) in msg
    assert f"'{key}'" in msg
    assert what in msg


def test_unknown_part_lookup_raises() -> None:
    with pytest.raises(ConfigError, match="unknown body part"):
        SafetySpec.default().d_min("tail")


def test_spec_is_frozen() -> None:
    spec = SafetySpec.default()
    with pytest.raises(ValueError, match="frozen"):
        spec.handedness = "left"  # type: ignore[misc]


def test_part_lambda_kappa_only_on_avoided_parts_and_speeds_in_the_default() -> None:
    """`lam` / `kappa` belong to avoided parts (an allowed part has no index): ConfigError
    naming the part; the paper's spec states every part's speed envelope (body 1.0 m/s,
    forearms and hands 2.0 m/s), mirrored with the spec."""
    from proact.human.safety_spec import BODY_SPEED, LIMB_SPEED, part_speed

    spec = SafetySpec.default()
    with pytest.raises(ConfigError, match="r_hand"):
        spec.with_changes({"rules": {"r_hand": {"lam": 0.2}}})
    with pytest.raises(ConfigError, match="r_forearm"):
        spec.with_changes({"rules": {"r_forearm": {"kappa": 0.2}}})
    got = spec.with_changes({"rules": {"head": {"lam": 0.3, "kappa": 0.4}}})
    assert got.lam("head") == 0.3 and got.rule("head").kappa == 0.4 and got.lam("torso") is None
    assert {p: spec.rule(p).speed for p in PARTS} == {p: part_speed(p) for p in PARTS}
    assert spec.rule("head").speed == BODY_SPEED and spec.rule("l_hand").speed == LIMB_SPEED
    assert SafetySpec.default("left").rule("r_hand").speed == LIMB_SPEED
