"""Deprecated module paths: a moved module's old name keeps working, with a warning on import."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any


def moved(old: str, new: str) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """Warn that module ``old`` is now ``new``; return the ``__getattr__``, ``__dir__`` and
    ``__all__`` for ``old`` that forward every name to ``new``
    (``__getattr__, __dir__, __all__ = moved(__name__, ...)``; ``__all__``: ``new``'s public names,
    so ``from old import *`` gives what it gave before)."""
    target = importlib.import_module(new)
    warnings.warn(f"{old} is deprecated: import from {new} (same names)", DeprecationWarning, stacklevel=3)

    def getattr_(name: str) -> Any:  # noqa: ANN401
        return getattr(target, name)

    def dir_() -> list[str]:
        return dir(target)

    public = list(getattr(target, "__all__", [n for n in vars(target) if not n.startswith("_")]))
    return getattr_, dir_, public
