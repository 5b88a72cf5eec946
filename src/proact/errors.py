"""The package's exceptions: every error proact raises on purpose is a `ProactError`.

Errors are raised at construction (loading a file, building a model), never discovered
mid-episode. Each message names the file or object and the fault.
"""

from __future__ import annotations


class ProactError(Exception):
    """Base class of every error raised on purpose by proact."""


class ConfigError(ProactError, ValueError):
    """A configuration file or value is invalid (names the file, the key and the expectation)."""


class RobotModelError(ProactError, ValueError):
    """A robot description (URDF, capsule list) is invalid, or a link or joint is unknown."""


class GeometryError(ProactError, ValueError):
    """Geometric input has the wrong shape or non-finite values."""


class BodyModelError(ProactError, ValueError):
    """A human body model or keypoint array is malformed (shape, names)."""


class TaskGraphError(ProactError, ValueError):
    """An AND/OR task graph is invalid (cycle, unknown part, unreachable goal, ...)."""


class ModelError(ProactError, ValueError):
    """A learned model file is corrupt, mismatched or was built for other features."""


class PerceptionError(ProactError, ValueError):
    """A perception source (recorded file, OpenPose JSON) is malformed."""


class PlanningError(ProactError, RuntimeError):
    """A motion planning problem is malformed (not raised for mere infeasibility)."""


class ScenarioError(ConfigError):
    """A scenario file is invalid."""
