"""The benchmark runner's error type."""

from __future__ import annotations

from ..errors import ManipplanError


class BenchError(ManipplanError):
    """A benchmark batch is misconfigured (suite file, problems, planners, database)."""
