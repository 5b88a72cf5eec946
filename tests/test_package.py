"""Package-level checks: the public entry points import and the version is set."""

import proact
from proact.errors import ConfigError, ProactError


def test_version_is_a_string() -> None:
    assert isinstance(proact.__version__, str) and proact.__version__.count(".") == 2


def test_config_error_is_a_proact_error() -> None:
    assert issubclass(ConfigError, ProactError)
