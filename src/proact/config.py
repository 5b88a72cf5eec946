"""Typed, validated configuration loaded from YAML.

Every configuration is a frozen pydantic model deriving from `Config`, which rejects
unknown keys. `load_config(path, Model)` reads YAML and turns any fault into one
`ConfigError` that names the file, the key (as a dotted path) and what was expected::

    class PlannerConfig(Config):
        horizon: int = Field(20, gt=0)

    cfg = load_config("planner.yaml", PlannerConfig)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Self, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from proact.errors import ConfigError

__all__ = [
    "Config",
    "ConfigT",
    "config_from_mapping",
    "format_validation_error",
    "load_config",
    "read_yaml",
    "writable_folder",
]


class Config(BaseModel):
    """Base of all proact configs: frozen, unknown keys rejected, values validated.

    Change a config with `with_changes` (validated), never with pydantic's
    ``model_copy(update=...)``, which skips validation and accepts misspelt keys.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    def with_changes(self, changes: Mapping[str, Any], *, source: str | None = None) -> Self:
        """This config with nested `changes` merged in and validated again.

        A mapping merges into a mapping-valued field key by key (``{"worker": {"index": 3}}``
        changes one key of `worker`); any other value replaces the field. An unknown key or a
        bad value raises `ConfigError` naming `source` (default: the class name) and the key.
        """
        doc = self.model_dump()
        _merge_into(doc, changes)
        return config_from_mapping(doc, type(self), source=source or type(self).__name__)


def _merge_into(doc: dict[str, Any], changes: Mapping[str, Any]) -> None:
    for k, v in changes.items():
        if isinstance(v, Mapping) and isinstance(doc.get(k), dict):
            _merge_into(doc[k], v)
        else:
            doc[k] = v


ConfigT = TypeVar("ConfigT", bound=BaseModel)


def format_validation_error(exc: ValidationError, source: str) -> str:
    """One readable message per fault: `source: key 'a.b': expectation (got value)`."""
    lines = []
    for err in exc.errors():
        key = ".".join(str(part) for part in err["loc"]) or "<root>"
        if err["type"] == "extra_forbidden":
            what = "unknown key"
        elif err["type"] == "missing":
            what = "required key is missing"
        else:
            what = err["msg"]
        got = err.get("input")
        got_txt = "" if err["type"] in ("missing", "extra_forbidden") else f" (got {got!r})"
        lines.append(f"{source}: key '{key}': {what}{got_txt}")
    return "\n".join(lines)


def config_from_mapping(
    data: Mapping[str, Any] | None, model: type[ConfigT], *, source: str = "<config>"
) -> ConfigT:
    """Validate a mapping into `model`; faults raise `ConfigError` naming `source` and key."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"{source}: expected a mapping of keys to values at the top level, "
            f"got {type(data).__name__}"
        )
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, except that a key given twice in one mapping is an error
    (PyYAML would silently keep the last value, hiding a copy-paste slip)."""


def _construct_mapping_strict(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:  # the keys written here (merged `<<` keys may be overridden)
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            continue  # unhashable keys fail in construct_mapping with PyYAML's own message
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"duplicate key {key!r} (first given at line {seen[key] + 1})",
                key_node.start_mark,
            )
        seen[key] = key_node.start_mark.line
    loader.flatten_mapping(node)
    return loader.construct_mapping(node, deep=True)


_StrictLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
    _construct_mapping_strict,
)


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file; a missing file, a syntax error or a key given twice in one mapping
    raises `ConfigError` naming the file (and the line)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a YAML file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8); expected YAML"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read file ({exc.strerror})") from None
    try:
        return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass: no object tags
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{path}: invalid YAML{where}: {problem}") from None


def load_config(path: str | Path, model: type[ConfigT]) -> ConfigT:
    """Load and validate a YAML file into the config class `model`."""
    return config_from_mapping(read_yaml(path), model, source=str(path))


def writable_folder(path: str | Path, key: str = "--out") -> Path:
    """Create the folder `path` (and its parents) if missing and check that files can be
    written in it; return it. Raises `ConfigError` naming `key` and the path when it is a
    file, cannot be created or is not writable, so that the fault shows before a long run."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{key} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".proact-write-check-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"{key} {path}: cannot write there ({exc.strerror or exc})") from None
    return path
