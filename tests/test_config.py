"""Config loading: unknown keys, bad values, missing files, bad YAML give one clear ConfigError."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import Field, ValidationError

from proact.config import Config, config_from_mapping, load_config, read_yaml
from proact.errors import ConfigError, ProactError


class Inner(Config):
    gain: float = Field(1.0, gt=0)


class Planner(Config):
    horizon: int = Field(20, gt=0)
    name: str = "cfs"
    inner: Inner = Inner()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "planner.yaml"
    path.write_text(text)
    return path


def test_valid_file_loads_with_defaults(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, "horizon: 5\ninner:\n  gain: 2.5\n"), Planner)
    assert cfg == Planner(horizon=5, inner=Inner(gain=2.5))
    assert cfg.name == "cfs"


def test_empty_file_gives_the_defaults(tmp_path: Path) -> None:
    assert load_config(_write(tmp_path, ""), Planner) == Planner()


def test_configs_are_frozen() -> None:
    cfg = Planner()
    with pytest.raises(ValidationError):
        cfg.horizon = 3  # type: ignore[misc]


def test_unknown_key_names_file_and_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "horizon: 5\nhorizn: 7\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path, Planner)
    assert str(exc.value) == f"{path}: key 'horizn': unknown key"


def test_nested_unknown_key_is_a_dotted_path(tmp_path: Path) -> None:
    path = _write(tmp_path, "inner:\n  gian: 1.0\n")
    with pytest.raises(ConfigError, match=r"planner\.yaml: key 'inner\.gian': unknown key"):
        load_config(path, Planner)


def test_bad_value_names_key_expectation_and_value(tmp_path: Path) -> None:
    path = _write(tmp_path, "horizon: -3\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path, Planner)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: key 'horizon': ")
    assert "greater than 0" in msg and "(got -3)" in msg


def test_several_faults_are_all_reported(tmp_path: Path) -> None:
    path = _write(tmp_path, "horizon: x\ninner:\n  gain: 0\nfoo: 1\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path, Planner)
    lines = str(exc.value).splitlines()
    assert len(lines) == 3
    assert any("'horizon'" in ln and "integer" in ln for ln in lines)
    assert any("'inner.gain'" in ln for ln in lines)
    assert any("'foo': unknown key" in ln for ln in lines)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.yaml"
    with pytest.raises(ConfigError, match=r"absent\.yaml: file not found"):
        load_config(path, Planner)


def test_invalid_yaml_names_file_and_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "horizon: 5\ninner: [1, 2\n")
    with pytest.raises(ConfigError, match=r"planner\.yaml: invalid YAML at line \d+, column \d+"):
        read_yaml(path)


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    path = _write(tmp_path, "- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"expected a mapping of keys to values.*got list"):
        load_config(path, Planner)


def test_config_from_mapping_names_the_source() -> None:
    with pytest.raises(ConfigError, match=r"scenario 'a': key 'horizon'"):
        config_from_mapping({"horizon": 0}, Planner, source="scenario 'a'")


def test_config_error_is_a_proact_error_and_a_value_error() -> None:
    assert issubclass(ConfigError, ProactError) and issubclass(ConfigError, ValueError)


def test_duplicate_key_names_file_key_and_lines(tmp_path: Path) -> None:
    """A key given twice in one mapping is an error, not a silent override."""
    path = _write(tmp_path, "horizon: 5\ninner:\n  gain: 1.0\nhorizon: 7\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path, Planner)
    msg = str(exc.value)
    assert str(path) in msg and "duplicate key 'horizon' (first given at line 1)" in msg
    assert "line 4" in msg


def test_same_key_in_different_mappings_is_fine(tmp_path: Path) -> None:
    class Two(Config):
        a: Inner = Inner()
        b: Inner = Inner()

    cfg = load_config(_write(tmp_path, "a:\n  gain: 2\nb:\n  gain: 3\n"), Two)
    assert (cfg.a.gain, cfg.b.gain) == (2, 3)


def test_yaml_anchors_and_merge_keys_still_work(tmp_path: Path) -> None:
    class Two(Config):
        a: Inner = Inner()
        b: Inner = Inner()

    text = "a: &base\n  gain: 2\nb:\n  <<: *base\n"
    cfg = load_config(_write(tmp_path, text), Two)
    assert cfg.b.gain == 2


def test_merged_keys_may_be_overridden(tmp_path: Path) -> None:
    """`<<: *base` then an explicit key: the explicit value wins (YAML's rule), no error."""

    class Two(Config):
        a: Inner = Inner()
        b: Inner = Inner()

    cfg = load_config(_write(tmp_path, "a: &base\n  gain: 2\nb:\n  <<: *base\n  gain: 5\n"), Two)
    assert (cfg.a.gain, cfg.b.gain) == (2, 5)


def test_with_changes_merges_nested_keys_and_validates() -> None:
    """`with_changes` merges nested mappings key by key and validates the result; an unknown
    key or a bad value is a ConfigError naming the key (model_copy would accept both)."""
    from pydantic import Field

    from proact.config import Config

    class Inner(Config):
        a: int = Field(1, ge=0)
        b: str = "x"

    class Outer(Config):
        inner: Inner = Inner()
        n: float = 0.5

    cfg = Outer()
    changed = cfg.with_changes({"inner": {"a": 3}, "n": 2.0})
    assert changed == Outer(inner=Inner(a=3, b="x"), n=2.0)
    assert cfg == Outer()  # unchanged: configs are frozen
    with pytest.raises(ConfigError, match=r"key 'inner.c': unknown key"):
        cfg.with_changes({"inner": {"c": 1}})
    with pytest.raises(ConfigError, match=r"variant: key 'inner.a'"):
        cfg.with_changes({"inner": {"a": -1}}, source="variant")
