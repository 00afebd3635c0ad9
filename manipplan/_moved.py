"""Deprecated module paths: a moved module's old name keeps working, with a warning on import."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any


def moved(old: str, new: str) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Warn that module ``old`` is now ``new``; return the ``__getattr__`` and ``__dir__`` for
    ``old`` that forward every name to ``new`` (``__getattr__, __dir__ = moved(__name__, ...)``)."""
    target = importlib.import_module(new)
    warnings.warn(f"{old} is deprecated: import from {new} (same names)", DeprecationWarning, stacklevel=3)

    def getattr_(name: str) -> Any:  # noqa: ANN401
        return getattr(target, name)

    def dir_() -> list[str]:
        return dir(target)

    return getattr_, dir_
