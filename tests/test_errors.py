"""The exception hierarchy: every proact error is a ProactError and keeps its standard base."""

from __future__ import annotations

import pytest

from proact import errors


@pytest.mark.parametrize(
    ("cls", "base"),
    [
        (errors.ConfigError, ValueError),
        (errors.RobotModelError, ValueError),
        (errors.GeometryError, ValueError),
        (errors.BodyModelError, ValueError),
        (errors.TaskGraphError, ValueError),
        (errors.ModelError, ValueError),
        (errors.PerceptionError, ValueError),
        (errors.PlanningError, RuntimeError),
        (errors.ScenarioError, errors.ConfigError),
    ],
)
def test_every_error_is_a_proact_error(cls: type[Exception], base: type[Exception]) -> None:
    assert issubclass(cls, errors.ProactError) and issubclass(cls, base)
    with pytest.raises(errors.ProactError, match="what went wrong"):
        raise cls("what went wrong")


def test_every_public_exception_class_derives_from_proact_error() -> None:
    classes = [v for v in vars(errors).values() if isinstance(v, type) and issubclass(v, Exception)]
    assert len(classes) >= 10
    assert all(issubclass(c, errors.ProactError) for c in classes)
