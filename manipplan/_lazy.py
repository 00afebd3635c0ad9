"""Start-up helpers: import heavy third-party modules without what we never use from them.

``import toppra`` imports ``matplotlib.pyplot`` (about 0.35 s) for plotting methods manipplan
never calls, ``scipy.interpolate`` (about 0.3 s: it brings in scipy.linalg, scipy.optimize and
scipy.special) for its spline path classes, which manipplan does not use either (its path is
:class:`manipplan.timing.spline.PiecewiseCubic`), and ``scipy.sparse`` (~0.13 s) for its ECOS
solver wrapper (manipplan uses the seidel solver), and with them scipy's package (~30 ms).
:func:`import_toppra` imports toppra with stand-ins for those modules (each unless already
loaded), then removes them from
``sys.modules``: toppra keeps proxies that import the real module on first use (its plotting,
``SplineInterpolator``, ``SimplePath``, ECOS still work for whoever calls them), and everybody
else imports the real modules as usual.
"""

from __future__ import annotations

import importlib
import os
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


class _LazyName:
    """Stands for ``module.name`` (a class or function): imports the module on first use."""

    def __init__(self, module: str, name: str) -> None:
        self._where = (module, name)

    def _target(self) -> Any:  # noqa: ANN401
        module, name = self._where
        return getattr(importlib.import_module(module), name)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:  # noqa: ANN401
        return self._target()(*args, **kwargs)

    def __getattr__(self, attr: str) -> Any:  # noqa: ANN401 - e.g. BPoly.from_derivatives
        if attr.startswith("__"):
            raise AttributeError(attr)
        return getattr(self._target(), attr)

    def __repr__(self) -> str:
        return f"<lazy {'.'.join(self._where)}>"


class _LazyNamesModule(types.ModuleType):
    """A stand-in whose every public attribute is a :class:`_LazyName` (``from m import X``)."""

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401
        if name.startswith("__"):
            raise AttributeError(name)
        return _LazyName(self.__name__, name)


def import_toppra() -> types.ModuleType:
    """``toppra``, imported without loading matplotlib or scipy (see the module docstring)."""
    mod = sys.modules.get("toppra")
    if mod is not None:
        return mod
    stubs: dict[str, types.ModuleType] = {}
    if "matplotlib" not in sys.modules:
        mpl, plt = _LazyModule("matplotlib"), _LazyModule("matplotlib.pyplot")
        mpl.__path__ = []  # type: ignore[attr-defined]  # a package
        mpl.pyplot = plt  # type: ignore[attr-defined]
        stubs = {"matplotlib": mpl, "matplotlib.pyplot": plt}
    for name in ("scipy.interpolate", "scipy.sparse"):  # toppra's spline paths, its ECOS wrapper
        if name not in sys.modules:
            stubs[name] = _LazyNamesModule(name)
    if "scipy" not in sys.modules:  # nor scipy's package (~30 ms): toppra uses only those two
        sp = _LazyModule("scipy")
        sp.__path__ = []  # type: ignore[attr-defined]  # a package
        for name in ("interpolate", "sparse"):
            if f"scipy.{name}" in stubs:
                setattr(sp, name, stubs[f"scipy.{name}"])
        stubs["scipy"] = sp
    sys.modules.update(stubs)
    try:
        import toppra
    finally:
        for name, stub in stubs.items():
            if sys.modules.get(name) is stub:
                del sys.modules[name]
    return toppra


class _AttachingLoader:
    """Wraps a package's loader: once the package has run, binds an already loaded submodule as
    its attribute (what loading the submodule normally does)."""

    def __init__(self, inner: Any, attr: str, fullname: str) -> None:  # noqa: ANN401
        self._inner, self._attr, self._fullname = inner, attr, fullname

    def create_module(self, spec: Any) -> Any:  # noqa: ANN401
        return self._inner.create_module(spec)

    def exec_module(self, module: types.ModuleType) -> None:
        self._inner.exec_module(module)
        sub = sys.modules.get(self._fullname)
        if sub is not None and not hasattr(module, self._attr):
            setattr(module, self._attr, sub)

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401 - get_code, get_source, resources, ...
        return getattr(self._inner, name)


class _AttachOnImport:
    """A one-shot ``sys.meta_path`` finder: the next import of ``package`` gets an
    :class:`_AttachingLoader` binding ``package.attr`` to the preloaded ``package.attr``."""

    def __init__(self, package: str, attr: str) -> None:
        self._package, self._attr = package, attr

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> Any:  # noqa: ANN401
        if fullname != self._package:
            return None
        import importlib.machinery

        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = _AttachingLoader(spec.loader, self._attr, f"{fullname}.{self._attr}")
        return spec


_ONE_SHOT = {"on": False}
#: seconds of a one-shot process without automatic cyclic garbage collection (see below)
GC_PAUSE_S = 2.0


_GC_PAUSED: dict[str, bool | None] = {"on": None}  # None: never paused (pauses once per process)


def _resume_gc() -> None:
    import gc

    if _GC_PAUSED["on"]:
        _GC_PAUSED["on"] = False
        gc.freeze()  # what start-up made (modules, classes, the robot's tables) is never rescanned
        gc.enable()


def one_shot_process() -> None:
    """Mark this process as a one-shot command (``manipplan plan`` ...).

    * The first numba kernel made through :func:`manipplan._numba.njit` then calls
      :func:`preload_cython_blas` first.
    * Python's cyclic garbage collector pauses for the first :data:`GC_PAUSE_S` seconds: start-up
      allocates about a million long-lived objects (modules, classes, pydantic schemas, the
      robot's tables), and the collector's passes over them cost 0.1-0.2 s of a ~1 s process
      while freeing next to nothing (memory is reclaimed by reference counting as usual). A
      timer then freezes what exists (:func:`gc.freeze`: never rescanned) and turns the collector
      back on, so a long command (a benchmark, a long planning budget) collects as usual.
    * OpenBLAS (numpy's BLAS) runs on one thread (``OPENBLAS_NUM_THREADS=1`` unless set, and only
      if numpy is not imported yet): manipplan's linear algebra is on small matrices, and the
      thread pool numpy's import starts (its threads spin after each call) cost a ``manipplan
      plan`` process ~60 ms of its ~0.45 s on 2 cores while giving nothing; benchmark workers
      inherit it (several workers share the cores anyway).
    * pydantic's plugins are off (``PYDANTIC_DISABLE_PLUGINS=__all__`` unless set): the models it
      validates here are manipplan's own file schemas, and looking for plugins scans the entry
      points of every installed distribution (~10 ms) when the first schema is built.
    """
    import gc
    import threading

    _ONE_SHOT["on"] = True
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    if gc.isenabled() and _GC_PAUSED["on"] is None:
        _GC_PAUSED["on"] = True
        gc.disable()
        os.register_at_fork(after_in_child=_resume_gc)  # a forked child has no timer thread
        t = threading.Timer(GC_PAUSE_S, _resume_gc)
        t.daemon = True
        t.start()


def before_numba() -> None:
    """Called before numba is first imported for a manipplan kernel (see :func:`one_shot_process`):
    a process that never runs a numba kernel (the compiled checker answers) loads no scipy."""
    if _ONE_SHOT["on"]:
        preload_cython_blas()


def preload_cython_blas() -> bool:
    """Load ``scipy.linalg.cython_blas`` alone, without running ``scipy/linalg/__init__``.

    numba's first compile or cache load imports all its implementation registries, among them
    ``numba.np.arraymath``, which checks that BLAS is there by ``import scipy.linalg.cython_blas``:
    that runs ``scipy.linalg``'s ``__init__`` (~0.15-0.25 s: scipy's array-API layer, every
    decomposition module), of which numba uses nothing but the one extension module. Loaded
    first, the extension module satisfies the check by itself (Python takes a module already in
    ``sys.modules`` without importing its parent package); a later ``import scipy.linalg`` runs
    the real package as usual and finds ``scipy.linalg.cython_blas`` bound on it.

    For one-shot processes (the ``manipplan`` command); does nothing when scipy.linalg or numba's
    registries are already loaded, or when the module cannot be found or loaded (numba then
    imports it the normal way). Returns whether it loaded the module.
    """
    name = "scipy.linalg.cython_blas"
    if any(m in sys.modules for m in ("scipy.linalg", name, "numba.np.arraymath")):
        return False
    try:
        import importlib.machinery
        import importlib.util

        import scipy

        pkg = importlib.machinery.PathFinder.find_spec("scipy.linalg", list(scipy.__path__))
        if pkg is None or not pkg.submodule_search_locations:
            return False
        spec = importlib.machinery.PathFinder.find_spec(name, list(pkg.submodule_search_locations))
        if spec is None or spec.loader is None:
            return False
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    except Exception:  # noqa: BLE001 - an optimisation only: numba imports it the normal way
        sys.modules.pop(name, None)
        return False
    sys.meta_path.insert(0, _AttachOnImport("scipy.linalg", "cython_blas"))
    return True
