"""The manipplan exception tree.

Every error raised on purpose by manipplan derives from :class:`ManipplanError`, carries a
human-readable message with the evidence (file, key path, joint or link names, valid choices,
what to do next), and is mapped from backend exceptions at one boundary
(``raise SceneError(...) from exc``).
"""

from __future__ import annotations


class ManipplanError(Exception):
    """Base class of all manipplan errors."""


class RobotError(ManipplanError):
    """A robot model or robot config is missing, malformed, or asked for something it lacks."""


class SceneError(ManipplanError):
    """A scene file (manipplan or MoveIt format) is malformed or refers to unknown things."""


class PlanningError(ManipplanError):
    """A planning problem cannot be built (bad planner name, bad parameter, ...)."""


class TimingError(ManipplanError):
    """A path cannot be time-parameterized under the given limits."""


class BackendNotFound(ManipplanError):
    """An optional backend (e.g. ray) is not installed."""
