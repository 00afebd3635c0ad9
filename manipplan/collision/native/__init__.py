"""The compiled exact checker: the sphere broadphase and coal's narrowphase in one C++ call per
state, batch or segment walk (``mpnative.cpp`` beside this file and the ``mpn_*.hpp`` parts it
includes, a C-ABI library loaded with ctypes; no OMPL ABI). Where this Python's headers are
installed, the same file is also a CPython extension module (``FAST_MODULE``, mpn_python.hpp):
the planner's per-state and per-motion calls (``check``, ``segment_between``) go through it,
without ctypes' argument conversion and copies (:func:`fast`; ``MANIPPLAN_NATIVE_FAST=0`` turns
it off, for A/B runs); without the headers the ctypes calls serve, with the same answers.

It is compiled against the coal that ``pin`` ships (headers, ``libcoal.so`` and CMake configs under
``site-packages/cmeel.prefix``; Eigen's headers from ``cmeel-eigen``) with the machine's C++
compiler, into ``<cache>/native/mpnative-<key>.so`` (the cache folder of :mod:`manipplan._cache`),
``<key>`` hashing the sources, coal's version and its library file (and this Python's ABI, when
the module is built in). The narrowphase runs on pin's
own coal geometry objects (addresses from ``geometry.id()``, checked at load), with each pair's
collision request copied field by field, so its answers are ``pin.computeCollision``'s.

When it is built (``MANIPPLAN_NATIVE``):

* ``auto`` (default): use the library if it is in the cache; if not, build it in a background
  process (niced, once: a lock file and a ``.failed`` log keep other processes from repeating it)
  and check with numba + Python in the meantime. A warm start pays a ``dlopen``, nothing more.
* ``build``: build it now, in this process, if it is missing (tests, benchmarks).
* ``off``: never use it.

The same library runs the certified validator's pair distances and its whole certified search
(:mod:`.certifier`); :mod:`.models` holds the checker's model and the tables both are built from.

``python -m manipplan.collision.native`` builds it (or says why it cannot) and prints the status.
:func:`status` tells which checker runs; reports name it (``collision_checking.narrowphase``).
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ABI = 17
SOURCE = Path(__file__).with_name("mpnative.cpp")  # the one translation unit the build compiles
# ... and the parts it includes (mpn_*.hpp beside it): the build key hashes them all
HEADERS = ("mpn_model.hpp", "mpn_setup.hpp", "mpn_check.hpp", "mpn_paths.hpp", "mpn_tables.hpp", "mpn_certify.hpp",
           "mpn_distance.hpp", "mpn_samples.hpp", "mpn_python.hpp")
FAST_MODULE = "manipplan_mpnative"  # the per-state calls' module in the same file (mpn_python.hpp)
# -O3: ~25 % faster than -O2 on the MBM states (vectorized sphere loops); no -ffast-math (coal's
# answers must not change) and no -march=native (the cache folder may be shared by other machines);
# -ffp-contract=off: no fused multiply-adds (aarch64's default), so the certified search's
# thresholds are the Python search's to the bit
FLAGS = ("-O3", "-fno-math-errno", "-ffp-contract=off", "-std=c++17", "-fPIC", "-shared", "-pthread",
         "-fvisibility=hidden", "-DNDEBUG", "-Wno-deprecated-declarations")
_DEFAULT_DEFS = ("COAL_HAS_OCTOMAP", "COAL_HAVE_OCTOMAP")


class NativeUnavailable(RuntimeError):
    """The compiled checker cannot be used (the message says why)."""


@dataclass(frozen=True)
class Status:
    available: bool
    path: str | None
    reason: str  # why not, or how it was obtained ("cached", "built in 12.3 s")


@dataclass(frozen=True)
class _Toolchain:
    prefix: Path  # the cmeel prefix holding coal's include/ and lib/
    coal_version: str
    eigen: Path | None
    defs: tuple[str, ...]
    python: Path | None = None  # the folder of this Python's Python.h (None: the library has no module)


def _mode() -> str:
    m = os.environ.get("MANIPPLAN_NATIVE", "auto").strip().lower()
    if m in ("0", "off", "no", "false", "none"):
        return "off"
    if m in ("build", "1", "yes", "true", "on"):
        return "build"
    return "auto"


def _toolchain() -> _Toolchain:
    spec = importlib.util.find_spec("coal")
    if spec is None or not spec.origin:
        raise NativeUnavailable("the coal Python package is not installed")
    for d in Path(spec.origin).resolve().parents:
        if (d / "include" / "coal" / "config.hh").is_file() and (d / "lib" / "libcoal.so").exists():
            prefix = d
            break
    else:
        raise NativeUnavailable(f"coal's C++ headers and libcoal.so not found above {spec.origin}")
    cfg = (prefix / "include" / "coal" / "config.hh").read_text(errors="replace")
    mv = re.search(r'#\s*define\s+COAL_VERSION\s+"([^"]+)"', cfg)
    eigen = next((p for p in (prefix / "include" / "eigen3", Path("/usr/include/eigen3"))
                  if (p / "Eigen" / "Core").is_file()), None)
    defs: tuple[str, ...] = _DEFAULT_DEFS
    targets = prefix / "lib" / "cmake" / "coal" / "coalTargets.cmake"
    if targets.is_file():  # the definitions coal was built with (they change class layouts)
        md = re.search(r'INTERFACE_COMPILE_DEFINITIONS\s+"([^"]*)"', targets.read_text(errors="replace"))
        if md:
            defs = tuple(x for x in md.group(1).split(";") if x and "$<" not in x)
    inc = sysconfig.get_paths().get("include")
    python = Path(inc) if inc and (Path(inc) / "Python.h").is_file() else None
    return _Toolchain(prefix, mv.group(1) if mv else "unknown", eigen, defs, python)


def sources() -> list[Path]:
    """The C++ files of the library: the translation unit, then the headers it includes."""
    return [SOURCE, *(SOURCE.with_name(n) for n in HEADERS)]


def _key(tc: _Toolchain) -> str:
    lib = tc.prefix / "lib" / "libcoal.so"
    st = lib.stat()
    h = hashlib.sha256()
    for f in sources():
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    # with the module, the file is built for this Python's ABI (its SOABI: version, build flags)
    py = (str(tc.python), sysconfig.get_config_var("SOABI") or sys.version) if tc.python else None
    for part in (ABI, FLAGS, tc.coal_version, str(tc.prefix), st.st_size, st.st_mtime_ns, tc.defs, sys.platform, py):
        h.update(repr(part).encode() + b"\0")
    return h.hexdigest()[:24]


def _folder() -> Path | None:
    from ... import _cache

    d = _cache.cache_dir()
    return None if d is None else d / "native"


def _compiler() -> str | None:
    for c in (os.environ.get("CXX"), "c++", "g++", "clang++"):
        if c and shutil.which(c):
            return c
    return None


def compile_command(tc: _Toolchain, out: Path) -> list[str]:
    cxx = _compiler()
    if cxx is None:
        raise NativeUnavailable("no C++ compiler (c++, g++ or clang++; or set CXX)")
    if tc.eigen is None:
        raise NativeUnavailable("Eigen's headers not found (pip install cmeel-eigen)")
    lib = tc.prefix / "lib"
    py = ["-DMPN_PYTHON", f"-I{tc.python}"] if tc.python else []
    return [cxx, *FLAGS, *(f"-D{d}" for d in tc.defs), *py,
            f"-I{tc.prefix / 'include'}", f"-I{tc.eigen}", str(SOURCE), "-o", str(out),
            f"-L{lib}", "-lcoal", f"-Wl,-rpath,{lib}"]


def build(force: bool = False) -> Status:
    """Compile the library into the cache (waits for a build another process is running)."""
    tc = _toolchain()
    folder = _folder()
    if folder is None:
        raise NativeUnavailable("the manipplan cache is off (MANIPPLAN_CACHE_DIR=off): nowhere to build")
    key = _key(tc)
    target = folder / f"mpnative-{key}.so"
    failed = target.with_suffix(".failed")
    folder.mkdir(parents=True, exist_ok=True)
    import fcntl

    with open(target.with_suffix(".lock"), "w") as lk:
        fcntl.flock(lk, fcntl.LOCK_EX)
        if target.exists() and not force:
            return Status(True, str(target), "cached")
        _remove_stale_tmp(folder)
        try:
            cmd = compile_command(tc, target)
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".so.tmp")
            os.close(fd)
        except (NativeUnavailable, OSError) as exc:
            # recorded like a failed compile, so that no later process starts another build
            failed.write_text(f"no build started: {exc}\n")
            raise NativeUnavailable(f"cannot build the compiled checker (log: {failed}): {exc}") from exc
        cmd[cmd.index(str(target))] = tmp
        t0 = time.perf_counter()
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        except (OSError, subprocess.TimeoutExpired) as exc:
            r = subprocess.CompletedProcess(cmd, 1, "", str(exc))
        without = ""
        if r.returncode != 0 and "-DMPN_PYTHON" in cmd:
            # the CPython module is an optional speed-up: without it, the ctypes calls serve
            plain = [c for c in cmd if c != "-DMPN_PYTHON" and c != f"-I{tc.python}"]
            try:
                r2 = subprocess.run(plain, capture_output=True, text=True, timeout=900)
            except (OSError, subprocess.TimeoutExpired) as exc:
                r2 = subprocess.CompletedProcess(plain, 1, "", str(exc))
            if r2.returncode == 0:
                log = target.with_suffix(".nomodule")  # why the module could not be built
                log.write_text(" ".join(cmd) + "\n" + (r.stderr or r.stdout)[-20000:])
                without = f" (without the CPython module; log: {log})"
                r = r2
        if r.returncode != 0:
            Path(tmp).unlink(missing_ok=True)
            failed.write_text(" ".join(cmd) + "\n" + (r.stderr or r.stdout)[-20000:])
            first = next((ln for ln in (r.stderr or "").splitlines() if "error" in ln), (r.stderr or "").strip()[:300])
            raise NativeUnavailable(f"building the compiled checker failed (log: {failed}): {first}")
        os.replace(tmp, target)
        failed.unlink(missing_ok=True)
        return Status(True, str(target), f"built in {time.perf_counter() - t0:.1f} s{without}")


def _remove_stale_tmp(folder: Path, age_s: float = 1800.0) -> None:
    """Delete ``*.so.tmp`` files left by builds that died (older than any build's 900 s timeout)."""
    now = time.time()
    for f in folder.glob("*.so.tmp"):
        try:
            if now - f.stat().st_mtime > age_s:
                f.unlink()
        except OSError:
            pass


def _spawn_background_build() -> None:
    """Start ``python -m manipplan.collision.native --background`` detached (and niced)."""
    try:
        subprocess.Popen([sys.executable, "-m", "manipplan.collision.native", "--background"],
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, close_fds=True)
    except OSError:
        pass


_STATE: dict[str, object] = {}


def _load(path: str) -> ctypes.CDLL:
    import coal  # noqa: F401 - libcoal.so from the same place as the Python bindings, loaded first

    lib = ctypes.CDLL(path)
    if lib.mpn_abi_version() != ABI:
        raise NativeUnavailable(f"{path}: ABI {lib.mpn_abi_version()}, expected {ABI}")
    vp, i64, p = ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p
    sigs = {
        "mpn_abi_version": ([], i64),
        "mpn_coal_version": ([], ctypes.c_char_p),
        "mpn_last_error": ([], ctypes.c_char_p),
        "mpn_probe": ([vp, p], i64),
        "mpn_model_new": ([], vp),
        "mpn_model_free": ([vp], None),
        "mpn_model_set_kinematics": ([vp, i64, p, p, p, p, p], i64),
        "mpn_model_set_spheres": ([vp, i64, p, p, p, p, p, p, i64, p, p, p, i64, p, p, p, ctypes.c_double], i64),
        "mpn_model_set_obstacles": ([vp, i64, p, p, p], i64),
        "mpn_model_add_geom": ([vp, vp, i64, p], i64),
        "mpn_model_set_pairs": ([vp, i64, p, p, p, i64, p, p, p, p, p, p], i64),
        "mpn_check": ([vp, p], i64),
        "mpn_fk": ([vp, p, i64, p], i64),
        "mpn_jacobians": ([vp, p, i64, i64, i64, p, p], i64),
        "mpn_jjt_eigenvalues": ([p, i64, i64, i64, i64, p], i64),
        "mpn_rnea": ([vp, p, p, p, i64, i64, p, p, i64, p], i64),
        "mpn_hulls_new": ([i64, p, p, p, p, p], vp),
        "mpn_hulls_free": ([vp], None),
        "mpn_hull_arrays": ([vp, i64, p, p, p], i64),
        "mpn_mesh_set_hull": ([vp, i64, p, i64, p], i64),
        "mpn_mesh_hull_arrays": ([vp, p, p, p], i64),
        "mpn_check_batch": ([vp, p, i64, i64, p], i64),
        "mpn_segment": ([vp, p, p, i64, ctypes.c_double, p, i64, i64, p], i64),
        "mpn_segment_pruned": ([vp, p, p, i64, i64, i64, p, p], i64),
        "mpn_segment_between": ([vp, p, p, i64, ctypes.c_double, i64, p, p, p], i64),
        "mpn_model_set_continuous": ([vp, i64, p], i64),
        "mpn_shortcut": ([vp, p, i64, i64, ctypes.c_double, p, i64, i64, i64, ctypes.c_double, ctypes.c_double, p,
                          i64, p], i64),
        "mpn_counters": ([vp, p], None),
        "mpn_model_set_distance_pairs": ([vp, i64, p, p, p, p], i64),
        "mpn_distances": ([vp, p, p, i64, p], i64),
        "mpn_probe_hull": ([vp, p], i64),
        "mpn_model_add_geoms": ([vp, i64, p, p, p, p], i64),
        "mpn_model_set_pair_hulls": ([vp, i64, p, p, ctypes.c_double], i64),
        "mpn_model_set_pieces": ([vp, i64, p, p, p, p], i64),
        "mpn_model_set_witnesses": ([vp, i64, p, p, i64, p, p, p], i64),
        "mpn_piece_bounds": ([vp, p, p, i64, p, p], i64),
        "mpn_cert_set_tables": ([vp, i64, i64, p, p, i64, p, p, p, i64, p, p, p, i64, p, p, p, p, p, p, p, p, p,
                                 p, p, p], i64),
        "mpn_certify": ([vp, i64, i64, p, p, p, ctypes.c_double, i64, p, p], i64),
        "mpn_clearance": ([vp, p, i64, p, p, p], i64),
        "mpn_clearance_start": ([vp, p, i64, p, p, p], i64),
        "mpn_certify_start": ([vp, i64, i64, p, p, p, ctypes.c_double, i64, p, p], i64),
        "mpn_join": ([vp], i64),
        "mpn_finished": ([vp], i64),
        "mpn_pair_joints": ([vp, p, p], i64),
        "mpn_model_set_pair_tables": ([vp, i64, i64, p, p, p, p, p, p, p, p, p], i64),
        "mpn_swept_joints": ([vp, i64, i64, i64, p, p], i64),
        "mpn_pair_table_fill": ([vp, i64, p], i64),
        "mpn_pair_table_proves": ([vp, p, p], i64),
        "mpn_pair_flag_rates": ([vp, p, i64, i64, p], i64),
        "mpn_sample_timed": ([p, p, p, p, i64, p, p, i64, i64, p, i64, ctypes.c_double, i64, p, p, p, p], i64),
    }
    for name, (args, res) in sigs.items():
        f = getattr(lib, name)
        f.argtypes, f.restype = args, res
    # the library runs on pin's coal objects through their id(): check that id() is the address
    b = coal.Box(1.0, 2.0, 3.0)
    out = np.zeros(2)
    if lib.mpn_probe(b.id(), out.ctypes.data) != 0 or int(out[0]) != int(b.getNodeType()) \
            or abs(out[1] - b.aabb_radius) > 1e-12:
        raise NativeUnavailable("coal's Python objects do not report their C++ address (geometry.id())")
    return lib


def _load_fast(path: str) -> object | None:
    """The library file's CPython module (``FAST_MODULE``, the per-state calls of mpn_python.hpp),
    imported from the file ctypes loaded (the same loaded object: one set of models), or None when
    the file was built without it (no Python headers) or for another ABI."""
    from importlib.machinery import ExtensionFileLoader
    from importlib.util import module_from_spec, spec_from_file_location

    try:
        loader = ExtensionFileLoader(FAST_MODULE, path)
        spec = spec_from_file_location(FAST_MODULE, path, loader=loader)
        if spec is None:
            return None
        mod = module_from_spec(spec)
        loader.exec_module(mod)
        if mod.abi() != ABI:
            return None
        mod.set_error(NativeUnavailable)
        return mod
    except (ImportError, AttributeError, OSError):
        return None


def fast() -> object | None:
    """The per-state calls' module (``check``, ``segment_between``) of the loaded library, or None
    (no library, or built without Python's headers: the ctypes calls serve)."""
    if library() is None:
        return None
    if "fast" not in _STATE:
        _STATE["fast"] = None if os.environ.get("MANIPPLAN_NATIVE_FAST", "1") == "0" else _load_fast(
            str(_STATE["status"].path))  # type: ignore[attr-defined]
    return _STATE["fast"]


def library() -> ctypes.CDLL | None:
    """The loaded library, or None (then :func:`status` says why). Decided once per process."""
    if "lib" in _STATE:
        return _STATE["lib"]  # type: ignore[return-value]
    lib, st = None, None
    mode = _mode()
    try:
        if mode == "off":
            raise NativeUnavailable("turned off (MANIPPLAN_NATIVE=off)")
        override = os.environ.get("MANIPPLAN_NATIVE_LIB")  # a given build (benchmarks, debugging)
        if override:
            _STATE["lib"], _STATE["status"] = _load(override), Status(True, override, "MANIPPLAN_NATIVE_LIB")
            return _STATE["lib"]  # type: ignore[return-value]
        tc = _toolchain()
        folder = _folder()
        if folder is None:
            raise NativeUnavailable("the manipplan cache is off (MANIPPLAN_CACHE_DIR=off)")
        target = folder / f"mpnative-{_key(tc)}.so"
        if target.exists():
            st = Status(True, str(target), "cached")
        elif mode == "build":
            st = build()
        else:
            failed = target.with_suffix(".failed")
            if failed.exists():
                raise NativeUnavailable(f"an earlier build failed (log: {failed}; rebuild with "
                                        "`python -m manipplan.collision.native`)")
            # no compiler or no Eigen: say so now, rather than start a build that cannot run
            compile_command(tc, target)
            _spawn_background_build()
            raise NativeUnavailable("not built yet: building it in the background for the next run "
                                    "(or now: `python -m manipplan.collision.native`)")
        lib = _load(str(st.path))
    except (NativeUnavailable, OSError) as exc:
        lib, st = None, Status(False, st.path if st else None, str(exc))
    _STATE["lib"], _STATE["status"] = lib, st
    return lib


def status() -> Status:
    library()
    return _STATE["status"]  # type: ignore[return-value]


def describe() -> str:
    """One line for reports: which exact checker runs."""
    st = status()
    if st.available:
        return "compiled (C++ sphere broadphase + coal narrowphase, one call per state/segment)"
    return f"numba sphere broadphase + coal per pair from Python (compiled checker unavailable: {st.reason})"


def for_checker(checker) -> NativeModel | None:  # noqa: ANN001
    """The compiled model of a sphere-broadphase checker, or None when the library is unavailable
    (:func:`status` says why) or cannot take this model (``checker.native_reason`` says why)."""
    lib = library()
    if lib is None:
        return None
    try:
        return NativeModel(lib, checker)
    except NativeUnavailable as exc:
        checker.native_reason = str(exc)
        return None


def certifier_for(robot, gm, pin_idx: np.ndarray, pair_geoms: tuple, hull_of: list, requests,  # noqa: ANN001
                  kinematics: tuple, geoms: tuple[list, list] | None = None) -> object | None:
    """The compiled certified search and pair distances of ``gm`` (see
    :class:`~manipplan.collision.native.certifier.NativeCertifier`), or None when the library is
    unavailable (:func:`status` says why); raises NativeUnavailable when it cannot take this model."""
    lib = library()
    if lib is None:
        return None
    from .certifier import NativeCertifier

    return NativeCertifier(lib, robot, gm, pin_idx, pair_geoms, hull_of, requests, kinematics, geoms)


def kinematics_for(robot) -> NativeKinematics | None:  # noqa: ANN001
    """The library's kinematics-only model of ``robot`` (batched Jacobians), kept per kinematic
    tables (rebuilt when held joint values change), or None: no library, or a robot the compiled
    FK does not take (mimic joints following planned ones, helical joints)."""
    from ...errors import BackendNotFound
    from ..kinematic_tables import kinematic_arrays

    lib = library()
    if lib is None:
        return None
    try:
        arrs = _kinematics(robot, kinematic_arrays)
    except BackendNotFound:
        return None
    cache = _STATE.setdefault("kin", {})
    hit = cache.get(id(arrs))  # type: ignore[union-attr]
    if hit is not None and hit[0] is arrs:
        return hit[1]  # type: ignore[no-any-return]
    try:
        km = NativeKinematics(lib, arrs, robot.dof)
    except NativeUnavailable:
        return None
    if len(cache) > 16:  # type: ignore[arg-type]
        cache.clear()  # type: ignore[union-attr]
    cache[id(arrs)] = (arrs, km)  # type: ignore[index]
    return km


def jjt_eigenvalues(Js: np.ndarray, threads: int = 1) -> np.ndarray | None:
    """(M, m) eigenvalues of ``J J^T``, ascending, of each (m, n) matrix of ``Js`` (M, m, n), by the
    library (``mpn_jjt_eigenvalues``, Eigen's symmetric solver: ``numpy.linalg.eigvalsh(Js @
    Js.transpose(0, 2, 1))`` to round-off), the rows split between ``threads`` threads; None
    without the library (or for m > 64, or if a matrix's solver did not converge)."""
    lib = library()
    J = np.ascontiguousarray(Js, dtype=np.float64)
    if lib is None or J.ndim != 3 or not 1 <= J.shape[1] <= 64 or J.shape[2] < 1:
        return None
    M, m, n = J.shape
    out = np.empty((M, m))
    if M and lib.mpn_jjt_eigenvalues(J.ctypes.data, M, m, n, max(1, int(threads)), out.ctypes.data) < 0:
        return None  # numpy's answer instead
    return out


from .models import (  # noqa: E402 - they need NativeUnavailable above
    NativeKinematics,
    NativeModel,
    _kinematics,
    _LibModel,
    _p,
    collision_request_table,
    distance_request_table,
    pair_geometries,
    request_fields_uniform,
)

__all__ = ["NativeKinematics", "NativeModel", "NativeUnavailable", "Status", "_LibModel", "_kinematics", "_p", "build",
           "certifier_for", "collision_request_table", "describe", "distance_request_table", "for_checker",
           "fast", "jjt_eigenvalues", "kinematics_for", "library", "pair_geometries", "request_fields_uniform", "status"]
