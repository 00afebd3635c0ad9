"""Start-up helpers: import heavy third-party modules without what we never use from them.

``import toppra`` imports ``matplotlib.pyplot`` (about 0.35 s) for plotting methods manipplan
never calls. :func:`import_toppra` imports toppra with stand-ins for ``matplotlib`` and
``matplotlib.pyplot`` (unless matplotlib is already loaded), then removes them from
``sys.modules``: toppra keeps a proxy that imports the real pyplot on first use, so its plotting
still works for whoever calls it, and everybody else imports the real matplotlib as usual.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any


class _LazyModule(types.ModuleType):
    """Forwards attribute access to the real module of the same name, imported on first use."""

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401
        if name.startswith("__"):
            raise AttributeError(name)
        if sys.modules.get(self.__name__) is self:  # still standing in: nothing to forward to yet
            raise AttributeError(f"{self.__name__}.{name} (lazy stand-in, not loaded yet)")
        return getattr(importlib.import_module(self.__name__), name)


def import_toppra() -> types.ModuleType:
    """``toppra``, imported without loading matplotlib."""
    mod = sys.modules.get("toppra")
    if mod is not None:
        return mod
    stubs: dict[str, _LazyModule] = {}
    if "matplotlib" not in sys.modules:
        mpl, plt = _LazyModule("matplotlib"), _LazyModule("matplotlib.pyplot")
        mpl.__path__ = []  # type: ignore[attr-defined]  # a package
        mpl.pyplot = plt  # type: ignore[attr-defined]
        stubs = {"matplotlib": mpl, "matplotlib.pyplot": plt}
        sys.modules.update(stubs)
    try:
        import toppra
    finally:
        for name, stub in stubs.items():
            if sys.modules.get(name) is stub:
                del sys.modules[name]
    return toppra
