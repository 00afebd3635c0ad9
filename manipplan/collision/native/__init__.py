"""The compiled exact checker: the sphere broadphase and coal's narrowphase in one C++ call per
state, batch or segment walk (``mpnative.cpp`` beside this file, a C-ABI library loaded with
ctypes; no Python headers, no OMPL ABI).

It is compiled against the coal that ``pin`` ships (headers, ``libcoal.so`` and CMake configs under
``site-packages/cmeel.prefix``; Eigen's headers from ``cmeel-eigen``) with the machine's C++
compiler, into ``<cache>/native/mpnative-<key>.so`` (the cache folder of :mod:`manipplan._cache`),
``<key>`` hashing the source, coal's version and its library file. The narrowphase runs on pin's
own coal geometry objects (addresses from ``geometry.id()``, checked at load), with each pair's
collision request copied field by field, so its answers are ``pin.computeCollision``'s.

When it is built (``MANIPPLAN_NATIVE``):

* ``auto`` (default): use the library if it is in the cache; if not, build it in a background
  process (niced, once: a lock file and a ``.failed`` log keep other processes from repeating it)
  and check with numba + Python in the meantime. A warm start pays a ``dlopen``, nothing more.
* ``build``: build it now, in this process, if it is missing (tests, benchmarks).
* ``off``: never use it.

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
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ABI = 1
SOURCE = Path(__file__).with_name("mpnative.cpp")
# -O3: ~25 % faster than -O2 on the MBM states (vectorized sphere loops); no -ffast-math (coal's
# answers must not change) and no -march=native (the cache folder may be shared by other machines)
FLAGS = ("-O3", "-fno-math-errno", "-std=c++17", "-fPIC", "-shared", "-fvisibility=hidden", "-DNDEBUG",
         "-Wno-deprecated-declarations")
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
    return _Toolchain(prefix, mv.group(1) if mv else "unknown", eigen, defs)


def _key(tc: _Toolchain) -> str:
    lib = tc.prefix / "lib" / "libcoal.so"
    st = lib.stat()
    h = hashlib.sha256(SOURCE.read_bytes())
    for part in (ABI, FLAGS, tc.coal_version, str(tc.prefix), st.st_size, st.st_mtime_ns, tc.defs, sys.platform):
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
    return [cxx, *FLAGS, *(f"-D{d}" for d in tc.defs),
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
        if r.returncode != 0:
            Path(tmp).unlink(missing_ok=True)
            failed.write_text(" ".join(cmd) + "\n" + (r.stderr or r.stdout)[-20000:])
            first = next((ln for ln in (r.stderr or "").splitlines() if "error" in ln), (r.stderr or "").strip()[:300])
            raise NativeUnavailable(f"building the compiled checker failed (log: {failed}): {first}")
        os.replace(tmp, target)
        failed.unlink(missing_ok=True)
        return Status(True, str(target), f"built in {time.perf_counter() - t0:.1f} s")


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
        "mpn_check_batch": ([vp, p, i64, i64, p], i64),
        "mpn_segment": ([vp, p, p, i64, ctypes.c_double, p, i64, i64, p], i64),
        "mpn_counters": ([vp, p], None),
        "mpn_model_set_distance_pairs": ([vp, i64, p, p, p, p], i64),
        "mpn_distances": ([vp, p, p, i64, p], i64),
        "mpn_probe_hull": ([vp, p], i64),
        "mpn_model_add_hull": ([vp, vp, i64, p], i64),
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


def _p(a: np.ndarray) -> int:
    return a.ctypes.data


class _LibModel:
    """A model handle of the library: created with the robot's kinematic tables, freed with the
    Python object; ``_c`` hands the library a contiguous array (it copies what it keeps)."""

    def __init__(self, lib: ctypes.CDLL, kinematics: tuple[np.ndarray, ...], keep: object) -> None:
        self._lib = lib
        self._keep = [keep]  # pin's geometries live as long as this model
        self._arrs: list[np.ndarray] = []
        h = lib.mpn_model_new()
        if not h:
            raise NativeUnavailable("mpn_model_new failed")
        self._h = h
        parents, jplace, jtype, jaxis, jq = kinematics
        f, i = np.float64, np.int64
        self._ok(lib.mpn_model_set_kinematics(h, len(parents), self._c(parents, i), self._c(jplace, f),
                                              self._c(jtype, i), self._c(jaxis, f), self._c(jq, i)))

    def _c(self, a: np.ndarray, dtype: type) -> int:
        x = np.ascontiguousarray(a, dtype=dtype)
        self._arrs.append(x)
        return _p(x) if x.size else 0

    def _add_geom(self, go, probe: np.ndarray) -> None:  # noqa: ANN001 - pin.GeometryObject
        """Add pin's own coal object of ``go`` (by address, checked by reading its node type)."""
        g = go.geometry
        addr = int(g.id())
        if self._lib.mpn_probe(addr, _p(probe)) != 0 or int(probe[0]) != int(g.getNodeType()):
            raise NativeUnavailable(f"geometry {go.name}: its coal object cannot be read natively")
        self._ok(self._lib.mpn_model_add_geom(self._h, addr, int(go.parentJoint),
                                              self._c(go.placement.homogeneous, np.float64)))

    def _ok(self, r: int) -> None:
        if r < 0:
            raise NativeUnavailable(self._lib.mpn_last_error().decode(errors="replace"))

    def __del__(self) -> None:
        h, self._h = getattr(self, "_h", None), None
        if h:
            self._lib.mpn_model_free(h)


class NativeModel(_LibModel):
    """One checker's model in the library: kinematics, spheres, obstacles, pin's geometries and
    pairs. ``check`` / ``check_batch`` / ``segment`` answer exactly as the Python path does."""

    def __init__(self, lib: ctypes.CDLL, checker) -> None:  # noqa: ANN001 - SphereBroadphaseChecker
        m = checker.model
        gm, gd = checker.geom_model, checker.geom_data
        super().__init__(lib, (m.parents, m.jplace, m.jtype, m.jaxis, m.jq), gm)
        h, c = self._h, self._c
        f, i = np.float64, np.int64
        self._ok(lib.mpn_model_set_spheres(
            h, len(m.g_joint), c(m.g_joint, i), c(m.g_local, f), c(m.g_r, f), c(m.g_b0, i), c(m.g_b1, i),
            c(m.g_grp, i), len(m.b_joint), c(m.b_joint, i), c(m.b_local, f), c(m.b_r, f),
            len(m.r_joint), c(m.r_joint, i), c(m.r_local, f), c(m.r_r, f), float(m.gpad)))
        self._ok(lib.mpn_model_set_obstacles(h, len(m.otype), c(m.otype, i), c(m.oinv, f), c(m.oparam, f)))
        probe = np.zeros(2)
        for go in gm.geometryObjects:
            self._add_geom(go, probe)
        pids = np.asarray(checker._pid_to_pin, dtype=np.int64)
        info = checker._pair_info  # pin pair index -> (first, second, is_world)
        g1 = np.array([info[int(k)][0] for k in pids], dtype=np.int64)
        g2 = np.array([info[int(k)][1] for k in pids], dtype=np.int64)
        dreq, ireq = collision_request_table(gd.collisionRequests, pids)
        self._ok(lib.mpn_model_set_pairs(h, len(m.wp_g), c(m.wp_g, i), c(m.wp_k, i), c(m.wp_pad, f),
                                         len(m.sp_a), c(m.sp_a, i), c(m.sp_b, i), c(g1, i), c(g2, i),
                                         c(dreq, f), c(ireq, i)))
        self.dof = int(checker.robot.dof)
        # persistent buffers and their addresses (``ndarray.ctypes.data`` costs ~1 µs a call)
        self._q = np.zeros(self.dof)
        self._qa = _p(self._q)
        self._a, self._d, self._scratch = np.zeros(self.dof), np.zeros(self.dof), np.zeros(self.dof)
        self._aa, self._da, self._sa = _p(self._a), _p(self._d), _p(self._scratch)
        self._orders: dict[int, tuple[np.ndarray, int]] = {}
        self._cnt = np.zeros(3, dtype=np.int64)
        self._check = lib.mpn_check
        self._seg = lib.mpn_segment
        self._arrs.clear()  # the library copied them

    def check(self, q: np.ndarray) -> bool:
        self._q[:] = q
        r = self._check(self._h, self._qa)
        if r < 0:
            self._ok(r)
        return r == 1

    def check_batch(self, Q: np.ndarray) -> np.ndarray:
        """Free (True) or not, per row of Q (n, dof)."""
        Q = np.ascontiguousarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.dof:
            # the library reads len(Q) * dof values: any other shape would be read out of bounds
            raise ValueError(f"check_batch: expected configurations of shape (n, {self.dof}), got {Q.shape}")
        out = np.zeros(len(Q), dtype=np.uint8)
        self._ok(self._lib.mpn_check_batch(self._h, _p(Q), len(Q), self.dof, _p(out)))
        return out.astype(bool)

    def segment(self, a: np.ndarray, d: np.ndarray, n: float, order: np.ndarray, start: int = 0) -> int:
        """Index in ``order`` of the first state a + d * order[i] / n in collision, else len(order)
        (``order``: a float64 array that is not modified afterwards, e.g. broadphase._segment_order's)."""
        self._a[:] = a
        self._d[:] = d
        hit = self._orders.get(id(order))
        if hit is None or hit[0] is not order:
            if len(self._orders) > 256:
                self._orders.clear()
            hit = self._orders[id(order)] = (order, _p(order))
        r = self._seg(self._h, self._aa, self._da, self.dof, float(n), hit[1], start, len(order), self._sa)
        if r < 0:
            self._ok(r)
        return int(r)

    def counters(self) -> tuple[int, int, int]:
        """(states checked, exact pair calls, states the spheres cleared)."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[0]), int(self._cnt[1]), int(self._cnt[2])


class NativeDistances(_LibModel):
    """coal's distances of single pairs of a pin geometry model, as ``pin.computeDistance`` after
    ``pin.updateGeometryPlacements`` gives them, in one C++ call per configuration."""

    def __init__(self, lib: ctypes.CDLL, robot, gm, gd, pin_idx: np.ndarray,  # noqa: ANN001
                 meshes=None, pair_geoms: tuple[np.ndarray, np.ndarray] | None = None) -> None:  # noqa: ANN001
        """``meshes``: the model ``gm`` was copied from with its meshes replaced by their convex
        hulls (coal's Python ConvexBase has no id(): the hull is reached through its mesh)."""
        from ...errors import BackendNotFound
        from ..broadphase import kinematic_arrays

        try:
            kin = _kinematics(robot, kinematic_arrays)
        except BackendNotFound as exc:
            raise NativeUnavailable(str(exc)) from exc
        super().__init__(lib, kin, gm)
        h, c = self._h, self._c
        f, i = np.float64, np.int64
        probe = np.zeros(5)
        for k, go in enumerate(gm.geometryObjects):
            g = go.geometry
            if hasattr(g, "id"):
                self._add_geom(go, probe)
                continue
            M = c(go.placement.homogeneous, f)
            src = meshes.geometryObjects[k].geometry if meshes is not None else None
            pts = np.asarray(g.points()) if hasattr(g, "points") else None
            if src is None or not hasattr(src, "id") or pts is None or len(pts) == 0 \
                    or lib.mpn_probe_hull(int(src.id()), _p(probe)) != 0 \
                    or int(probe[0]) != int(g.getNodeType()) or int(probe[1]) != len(pts) \
                    or not np.array_equal(probe[2:], pts[0]):
                raise NativeUnavailable(f"geometry {go.name}: its coal object cannot be reached natively")
            # hold the hull the mesh holds now (a shared_ptr through its Python wrapper): if the
            # mesh's hull were rebuilt later, the object the library points at stays alive
            self._keep.append(src.convex)
            self._ok(lib.mpn_model_add_hull(h, int(src.id()), int(go.parentJoint), M))
        pin_idx = np.asarray(pin_idx, dtype=np.int64)
        g1, g2 = pair_geoms if pair_geoms is not None else pair_geometries(gm, pin_idx)
        dreq, ireq = distance_request_table(gd.distanceRequests, pin_idx)
        self._ok(lib.mpn_model_set_distance_pairs(h, len(pin_idx), c(g1, i), c(g2, i), c(dreq, f), c(ireq, i)))
        self._q = np.zeros(int(robot.dof))
        self._pairs = np.zeros(max(1, len(pin_idx)), dtype=np.int64)
        self._out = np.zeros(max(1, len(pin_idx)))
        self._qa, self._pa, self._oa = _p(self._q), _p(self._pairs), _p(self._out)
        self._dist = lib.mpn_distances
        self._arrs.clear()  # the library copied them

    def distances(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """Distance [m] of each listed pair (indices into the ``pin_idx`` given) at q."""
        n = len(pairs)
        if n > len(self._pairs):  # a pair listed more than once
            return np.concatenate([self.distances(q, pairs[k:k + len(self._pairs)])
                                   for k in range(0, n, len(self._pairs))])
        self._q[:] = q
        self._pairs[:n] = pairs
        r = self._dist(self._h, self._qa, self._pa, n, self._oa)
        if r < 0:
            self._ok(r)
        return self._out[:n].copy()


def pair_geometries(gm, pin_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(first, second) geometry indices of the collision pairs ``pin_idx`` of ``gm``."""
    cps = list(gm.collisionPairs)
    return (np.array([int(cps[int(k)].first) for k in pin_idx], dtype=np.int64),
            np.array([int(cps[int(k)].second) for k in pin_idx], dtype=np.int64))


def distances_for(robot, gm, gd, pin_idx: np.ndarray, meshes=None,  # noqa: ANN001
                  pair_geoms: tuple[np.ndarray, np.ndarray] | None = None) -> NativeDistances | None:
    """Compiled per-pair distances of ``gm`` (requests from ``gd``), or None when unavailable
    (``meshes``: see :class:`NativeDistances`; ``pair_geoms``: :func:`pair_geometries`, if known)."""
    lib = library()
    if lib is None:
        return None
    try:
        return NativeDistances(lib, robot, gm, gd, pin_idx, meshes, pair_geoms)
    except NativeUnavailable:
        return None


def _read(r, names: tuple[str, ...]) -> tuple:  # noqa: ANN001 - a coal request
    # Two of the fields are marked deprecated in coal 3 (still honoured by its C++): reading them
    # warns (ignored by Python's default filters, filtered in pytest's config). Not inside
    # warnings.catch_warnings(): that costs ~1 ms a time (it invalidates the warning registries).
    return tuple(getattr(r, n) for n in names)


_COLL_D = ("security_margin", "break_distance", "gjk_tolerance", "epa_tolerance")
_COLL_I = ("num_max_contacts", "enable_contact", "gjk_max_iterations", "epa_max_iterations", "gjk_variant",
           "gjk_convergence_criterion", "gjk_convergence_criterion_type", "gjk_initial_guess",
           "enable_cached_gjk_guess")
_DIST_D = ("rel_err", "abs_err", "gjk_tolerance", "epa_tolerance")
_DIST_I = ("enable_nearest_points", "enable_signed_distance", "gjk_max_iterations", "epa_max_iterations",
           "gjk_variant", "gjk_convergence_criterion", "gjk_convergence_criterion_type", "gjk_initial_guess",
           "enable_cached_gjk_guess")


def _ints(vals: tuple) -> list[int]:
    return [int(bool(v)) if isinstance(v, bool) else int(v) for v in vals]


def collision_request_table(reqs, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(dreq (n, 5), ireq (n, 9)) of the collision requests ``reqs[idx]`` for mpn_model_set_pairs.

    Reading ~13 fields of each of ~150 requests through boost.python costs milliseconds per
    checker, so the fields are read from the first request and only ``security_margin`` from
    each: the requests manipplan sets (``CoalChecker``: padding on world pairs, 0 on self pairs,
    the same GJK settings everywhere) differ in nothing else, which ``request_fields_uniform``
    checks (tests/test_native.py calls it on every checker it builds)."""
    n = len(idx)
    dreq = np.zeros((n, 5))
    ireq = np.zeros((n, len(_COLL_I)), dtype=np.int64)
    if n:
        r0 = reqs[int(idx[0])]
        dreq[:, :4] = _read(r0, _COLL_D)
        ireq[:] = _ints(_read(r0, _COLL_I))
        dreq[:, 0] = [reqs[int(k)].security_margin for k in idx]
    return dreq, ireq


def distance_request_table(reqs, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(dreq (n, 4), ireq (n, 9)) of the distance requests ``reqs[idx]`` (all alike: the first
    one's fields; see :func:`collision_request_table`)."""
    n = len(idx)
    dreq = np.zeros((n, len(_DIST_D)))
    ireq = np.zeros((n, len(_DIST_I)), dtype=np.int64)
    if n:
        r0 = reqs[int(idx[0])]
        dreq[:] = _read(r0, _DIST_D)
        ireq[:] = _ints(_read(r0, _DIST_I))
    return dreq, ireq


def request_fields_uniform(reqs, idx: np.ndarray, distance: bool = False) -> list[str]:  # noqa: ANN001
    """The fields (other than ``security_margin``) in which some of ``reqs[idx]`` differ from the
    first: what the request tables above would get wrong (empty = none)."""
    names = (_DIST_D + _DIST_I) if distance else (_COLL_D[1:] + _COLL_I)
    rows = [_read(reqs[int(k)], names) for k in idx]
    return [n for j, n in enumerate(names) if any(r[j] != rows[0][j] for r in rows)]


_KIN: dict[int, tuple] = {}


def _kinematics(robot, build):  # noqa: ANN001, ANN202 - kinematic_arrays, once per robot model
    key = id(robot.model)
    hit = _KIN.get(key)
    # the held joints' values are baked into the tables (their constant transforms)
    stamp = (tuple(robot.joint_names), tuple(np.asarray(robot.home, dtype=float)),
             np.asarray(robot.to_pin(robot.home), dtype=float).tobytes())
    if hit is not None and hit[0] is robot.model and hit[1] == stamp:
        return hit[2]
    arrs = build(robot)
    if len(_KIN) > 16:
        _KIN.clear()
    _KIN[key] = (robot.model, stamp, arrs)
    return arrs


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
