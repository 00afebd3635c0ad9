"""The sphere broadphase: exact collision checking made cheap, a conservative sphere test in front
of coal (``make_checker(robot, scene, "coal")``; formerly ``manipplan.collision.fast``).

Every robot collision mesh is covered by a few spheres, each containing whole triangles (a ball
holding a triangle's three vertices holds the triangle), plus one bounding sphere per geometry.
A compiled kernel (numba) computes forward kinematics and tests the spheres against the world
obstacles (as solids, with padding) and against each other for the checked self pairs. A pair
the spheres clear is certainly free under coal; only the pairs they cannot clear go to coal's
exact narrowphase (``pin.computeCollision`` on that pair). So the answer is exactly coal's,
at a fraction of the cost: most states far from obstacles never reach the narrowphase.

Whole segments are checked in one kernel call (the motion validator's inner loop in compiled
code), and the narrowphase runs on flagged states in bisection order with early exit.

When the compiled checker (:mod:`manipplan.collision.native`) is available, the same sphere test
and coal's narrowphase on the same pin geometry objects run in C++, one call per state, batch or
segment (no Python per pair); ``checker.native`` is then set, else ``checker.native_reason`` says
why not and the numba kernels + ``pin.computeCollision`` per pair answer (the same answers). The
numba kernels are imported only then (numba is not loaded when the compiled checker answers).

This module holds the checker; the balls of one body are made in :mod:`.sphere_cover`, the
kernels' arrays in :mod:`.sphere_model`, the FK tables in :mod:`.kinematic_tables` (their names
stay importable from here).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

from ..errors import BackendNotFound
from .base import Capabilities
from .coal_backend import CoalChecker
from .kinematic_tables import kinematic_arrays
from .sphere_cover import (
    _BALL_CACHE,
    _BALL_SPACING,
    _MAX_BALLS,
    _coal_mesh,
    _enclosing_ball,
    cover_triangles,
)
from .sphere_model import SphereModel, build_sphere_model

_WARM = {"done": False}


def _warm_up(checker: SphereBroadphaseChecker) -> None:
    """Compile (or load from numba's disk cache) the kernels once per process, here rather than
    inside the first planning call's time budget (a fresh compile takes ~3 s)."""
    if _WARM["done"]:
        return
    q = np.ascontiguousarray(checker.robot.home, dtype=float)
    checker._k.flag_states(q[None], *checker._args)
    checker._k.flag_one(q, *checker._args, checker._pair_buf)
    order = _segment_order(2)
    checker._k.segment_first_flag(q, np.zeros_like(q), 2.0, order, 0, *checker._args, checker._pair_buf)
    _WARM["done"] = True


@functools.cache
def _segment_order(n: int) -> np.ndarray:
    """:func:`manipplan.paths.segment_order` (interior coarse to fine, the end n, the start 0) as
    floats for the kernel."""
    from ..paths import segment_order

    out = segment_order(n).astype(float)
    out.setflags(write=False)
    return out


class SphereBroadphaseChecker(CoalChecker):
    """coal's exact answers, with a compiled sphere broadphase deciding most pairs.

    ``n_exact`` counts narrowphase pair tests; ``n_broadphase_free`` counts states decided
    without any.
    """

    backend = "coal"
    broadphase = "spheres"
    capabilities = Capabilities(segment=True, batch=True, distance=True, contacts=True)

    def __init__(self, robot, scene) -> None:  # noqa: ANN001
        super().__init__(robot, scene)
        self._held_version = getattr(robot, "held_version", 0)
        self.model = self._build()
        self._args = self.model.args()
        self._n_exact = 0
        self._n_free = 0
        self.record: list[np.ndarray] | None = None  # set to [] to keep every checked state
        self._pair_buf = np.empty(max(1, len(self.model.wp_g) + len(self.model.sp_a)), dtype=np.int64)
        self.native_reason: str | None = None
        self.native = self._native_model()
        if self.native is None:
            _warm_up(self)

    @functools.cached_property
    def _k(self) -> ModuleType:
        """The numba kernels (:mod:`._kernels`), imported on first use: with the compiled checker
        ready they never run, and a ``manipplan plan`` process does not import numba for them."""
        try:
            from . import _kernels
        except ImportError as exc:  # pragma: no cover - numba missing
            raise BackendNotFound("the fast checker needs numba: pip install numba") from exc
        return _kernels

    def _sync(self) -> bool:
        """Rebuild the tables (sphere model, kinematic tables, compiled model) if a held joint
        value changed since they were built (``Robot.set_fixed_joints``): the held joints'
        transforms, the rigid groups' bounds and the dropped static pairs depend on them.
        True if it rebuilt."""
        v = getattr(self.robot, "held_version", 0)
        if v == self._held_version:
            return False
        self._held_version = v
        self.model = self._build()
        self._args = self.model.args()
        self._pair_buf = np.empty(max(1, len(self.model.wp_g) + len(self.model.sp_a)), dtype=np.int64)
        self.native_reason = None
        self.native = self._native_model()
        return True

    def _native_model(self):  # noqa: ANN202 - native.NativeModel | None
        from . import native

        m = native.for_checker(self)
        if m is None and self.native_reason is None:
            self.native_reason = native.status().reason
        return m

    @property
    def narrowphase(self) -> str:
        """Which exact checker answers, for reports."""
        if self.native is not None:
            return "compiled (C++ sphere broadphase + coal narrowphase, one call per state/segment)"
        return f"numba sphere broadphase + coal per pair from Python ({self.native_reason})"

    @property
    def n_exact(self) -> int:
        return self._n_exact + (self.native.counters()[1] if self.native is not None else 0)

    @property
    def n_broadphase_free(self) -> int:
        return self._n_free + (self.native.counters()[2] if self.native is not None else 0)

    # ------------------------------------------------------------------ construction
    def _build(self) -> SphereModel:
        """The kernels' arrays (:func:`.sphere_model.build_sphere_model`); keeps the tested
        pairs' pin indices (``_pid_to_pin``: kernel pair id -> pin collision pair)."""
        model, pairs = build_sphere_model(self)
        self._wp_pin, self._sp_pin = pairs.world_pin, pairs.self_pin
        self._pid_to_pin = pairs.pid_to_pin
        self.static_pairs_dropped = pairs.static_dropped
        return model

    # ------------------------------------------------------------------ queries
    def flags(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(counts, pair ids) of the pairs the broadphase cannot clear, per row of Q."""
        with self._lock:
            return self._flags(Q)

    def _flags(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._sync()
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
        if self.record is not None:
            self.record.append(Q.copy())
        return self._k.flag_states(Q, *self._args)

    def _exact(self, q: np.ndarray, pair_ids: np.ndarray) -> bool:
        """True iff the flagged pairs are all free under coal."""
        pin = self._pin
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geom_model, self.geom_data, self.robot.to_pin(q))
        for pid in pair_ids:
            self._n_exact += 1
            if pin.computeCollision(self.geom_model, self.geom_data, int(self._pid_to_pin[pid])):
                return False
        return True

    # The queries below use scratch shared by the checker (the pair buffer, pin's Data and
    # GeometryData, the compiled model's buffers; ctypes releases the GIL): one lock per checker
    # makes concurrent calls from several threads safe (they run one at a time).
    def is_valid(self, q: np.ndarray) -> bool:
        with self._lock:
            self.n_checks += 1
            if self._held_version != getattr(self.robot, "held_version", 0):
                self._sync()
            nat = self.native
            if nat is not None:
                if self.record is not None:
                    self.record.append(np.array(q, dtype=float)[None])
                f = nat._fast_check  # the library's module call, without NativeModel.check's frame
                return f(nat._h, nat.dof, q) if f is not None else nat.check(q)
            q = np.ascontiguousarray(q, dtype=float)
            if self.record is not None:
                self.record.append(q[None].copy())
            buf = self._pair_buf
            c = self._k.flag_one(q, *self._args, buf)
            if c == 0:
                self._n_free += 1
                return True
            return self._exact(q, buf[:c].copy())

    def indexed_calls(self) -> tuple[Callable[[Any], bool], Callable[[Any, Any, float], bool]] | None:
        """``(is_valid(state), segment_valid(a, b, resolution))`` for a planner whose states hold
        exactly ``robot.dof`` values read as ``state[0]`` .. ``state[dof - 1]`` (the OMPL wheel's
        RealVectorState: a slice of it, a new list, costs ~2 us a state): the compiled library's
        module reads them itself (``indexed``, mpn_python.hpp). ``segment_valid`` assumes ``a``
        valid (a motion's start, as OMPL's motion validators do). Counted in ``n_checks`` and under
        the checker's lock, as :meth:`is_valid` / :meth:`segment_valid`; after a held joint changed
        (``Robot.set_fixed_joints``) both go through those methods, which rebuild the model. None
        without the library's module, or while states are recorded (``record``)."""
        with self._lock:
            self._sync()
            nat = self.native
            if nat is None or nat._fast_check is None or nat._fast_between is None or self.record is not None:
                return None
            check, between, h, dof, lock = nat._fast_check, nat._fast_between, nat._h, nat.dof, self._lock
            robot, version = self.robot, self._held_version
            held = hasattr(robot, "held_version")

        def values(state: Any) -> list[float]:  # noqa: ANN401
            return [float(state[i]) for i in range(dof)]

        def is_valid(state: Any) -> bool:  # noqa: ANN401
            if held and robot.held_version != version:
                return self.is_valid(values(state))
            with lock:
                self.n_checks += 1
                return check(h, dof, state, True)

        def segment_valid(a: Any, b: Any, resolution: float) -> bool:  # noqa: ANN401
            if held and robot.held_version != version:
                return self.segment_valid(values(a), values(b), resolution, start_valid=True)
            with lock:
                free, checked, _ = between(h, dof, a, b, resolution, True, True)
                self.n_checks += checked
                return free

        # the closures hold `nat`'s handle: keep the model alive as long as they are
        is_valid.model = segment_valid.model = nat  # type: ignore[attr-defined]
        return is_valid, segment_valid

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        with self._lock:
            self.n_checks += len(Q)
            self._sync()
            if self.native is not None:
                if self.record is not None:
                    self.record.append(Q.copy())
                return self.native.check_batch(Q)
            counts, pairs = self._flags(Q)
            out = counts == 0
            self._n_free += int(out.sum())
            for m in np.flatnonzero(~out):
                out[m] = self._exact(Q[m], pairs[m, : counts[m]])
            return out

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float, *, start_valid: bool = False) -> bool:
        """Every configuration on a→b at ``resolution`` (both ends included) is valid.

        The kernel walks the segment in bisection order and stops at the first state the
        spheres cannot clear; only that state goes to the narrowphase, then the walk goes on.
        ``start_valid``: the caller knows ``a`` is valid (as OMPL's motion validators assume of a
        motion's start), so the compiled walk need not check it again.
        """
        with self._lock:
            return self._segment_valid(a, b, resolution, start_valid)

    def shortcut_path(self, path: np.ndarray, resolution: float, uniforms: np.ndarray, attempts: int,
                      patience: int, min_gain: float, time_limit: float) -> np.ndarray | None:
        """:func:`manipplan.paths.shortcut` of ``path`` in one call of the compiled library
        (``NativeModel.shortcut``: the same path, each new segment checked as :meth:`segment_valid`
        checks it), or None without the library or while states are recorded (``record``)."""
        with self._lock:
            self._sync()
            if self.native is None or self.record is not None:
                return None
            out, checked = self.native.shortcut(path, resolution, uniforms, attempts, patience, min_gain, time_limit)
            self.n_checks += checked
            return out

    def _segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float, start_valid: bool = False) -> bool:
        self._sync()
        if self.native is not None and self.record is None:
            # direction and step count in the library: the same formula as below, no arrays here
            free, checked = self.native.segment_between(a, b, resolution, start_valid)
            self.n_checks += checked
            return free
        a = np.ascontiguousarray(a, dtype=float)
        d = np.ascontiguousarray(self.robot.distance(a, b), dtype=float)
        n = max(1, math.ceil(math.sqrt(float(d.dot(d))) / resolution))  # = np.linalg.norm(d), ~3 us less a call
        if self.record is not None:
            self.record.append(a + d * (_segment_order(n)[:, None] / n))
        if self.native is not None:  # states proved free by a checked neighbour's clearance are skipped
            free, checked = self.native.segment_free(a, d, n, start_valid)
            self.n_checks += checked
            return free
        order = _segment_order(n)
        i, total = 0, len(order)
        buf = self._pair_buf
        while i < total:
            j, c = self._k.segment_first_flag(a, d, float(n), order, i, *self._args, buf)
            self._n_free += j - i
            self.n_checks += min(j + 1, total) - i
            if j >= total:
                return True
            q = a + d * (order[j] / n)
            if self.robot._any_continuous:
                q = self.robot.wrap(q)
            if not self._exact(q, buf[:c]):
                return False
            i = j + 1
        return True


FastCoalChecker = SphereBroadphaseChecker  # the name before the module was named for what it is

__all__ = ["_BALL_CACHE", "_BALL_SPACING", "_MAX_BALLS", "FastCoalChecker", "SphereBroadphaseChecker", "SphereModel",
           "_coal_mesh", "_enclosing_ball", "_segment_order", "_warm_up", "cover_triangles", "kinematic_arrays"]
