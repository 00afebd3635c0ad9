"""numba for manipplan's kernels, with their disk cache in the user's cache folder.

numba caches compiled kernels next to their source (``__pycache__``) by default. A fresh
``pip install .`` (a new virtualenv, CI, a reinstall that replaces the package folder) starts
without that cache, and the first ``manipplan plan`` then compiles every kernel (~5-8 s). Kernels
made with :func:`njit` here are cached in ``<manipplan cache>/numba/`` instead
(:func:`manipplan._cache.cache_dir`: ``$MANIPPLAN_CACHE_DIR``, ``$XDG_CACHE_HOME/manipplan`` or
``~/.cache/manipplan``), in a folder named after the source file and a hash of its contents and
of ``collision/_kernels.py`` (whose helpers the other kernels call and numba inlines), so that:

* any installation of the same sources (another virtualenv, a reinstall) finds the compiled
  kernels, whatever the install path and file times;
* a changed source gets a new folder, never a stale kernel (numba's own index also checks the
  numba version, the Python version, the signature and the CPU, and our source stamp is the
  file's content hash).

``NUMBA_CACHE_DIR`` (numba's own setting) wins when set; ``MANIPPLAN_CACHE_DIR=off``, or a cache
folder that cannot be created or written, falls back to numba's default locations. Functions
outside the manipplan package are not affected.
"""

from __future__ import annotations

import hashlib
import os
from functools import cache
from pathlib import Path
from typing import Any

_PACKAGE = Path(__file__).resolve().parent
_SHARED = _PACKAGE / "collision" / "_kernels.py"  # helpers inlined into the other kernels


@cache
def _digest(path: str) -> str:
    h = hashlib.sha256()
    for p in dict.fromkeys((path, str(_SHARED))):
        try:
            h.update(Path(p).read_bytes())
        except OSError:
            h.update(b"?" + p.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


@cache
def _root() -> Path | None:
    """The manipplan cache folder, read once per process (kernels are decorated at import)."""
    from ._cache import cache_dir

    return cache_dir()


def numba_cache_folder(py_file: str) -> Path | None:
    """Where the kernels of ``py_file`` (a manipplan source file) are cached, or None."""
    root = _root()
    if root is None:
        return None
    try:
        rel = Path(py_file).resolve().relative_to(_PACKAGE)
    except ValueError:
        return None
    name = "_".join(rel.with_suffix("").parts)
    return root / "numba" / f"{name}-{_digest(str(Path(py_file).resolve()))}"


@cache
def _locator_class() -> type | None:
    from ._lazy import before_numba

    before_numba()
    try:
        from numba.core import caching, config
    except ImportError:  # pragma: no cover - numba missing
        return None
    base = getattr(caching, "_CacheLocator", None)
    if base is None:  # pragma: no cover - a numba without that (internal) class
        return None

    class ManipplanCacheLocator(base):  # type: ignore[misc, valid-type]
        """Caches manipplan's kernels under the user's manipplan cache folder (see module doc)."""

        def __init__(self, py_func: Any, py_file: str, folder: Path) -> None:  # noqa: ANN401
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(folder)

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self) -> str:
            return _digest(str(Path(self._py_file).resolve()))

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:  # noqa: ANN401
            if config.CACHE_DIR or not os.path.isfile(py_file):
                return None
            folder = numba_cache_folder(py_file)
            if folder is None:
                return None
            self = cls(py_func, py_file, folder)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    return ManipplanCacheLocator


@cache
def install_cache_locator() -> bool:
    """Put manipplan's cache locator first in numba's list (once); whether it is installed."""
    cls = _locator_class()
    if cls is None:
        return False
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)  # numba >= / < 0.68
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):  # pragma: no cover - another numba layout
        return False
    if cls not in classes:
        classes.insert(0, cls)
    return True


def njit(*args: Any, **kwargs: Any) -> Any:  # noqa: ANN401
    """``numba.njit`` with manipplan's kernel cache location (use for manipplan's kernels)."""
    install_cache_locator()
    import numba

    return numba.njit(*args, **kwargs)
