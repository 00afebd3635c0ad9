"""The certified validator's compiled side: coal's distances of single checked pairs (on the
meshes and on their convex hulls) and the whole certified search (``mpn_certify``: the
breadth-first bisection of :mod:`manipplan.collision.certified.search`, with the same sphere and
motion bounds, one call for every segment of a path or every piece of a spline).

One library model holds the geometry model twice: pin's own coal objects (geometry ``k``) and
their convex hulls (geometry ``n + k``: the hull a mesh holds, the object itself for primitives
and meshes without a hull); distance pair ``p`` is checked pair ``p`` on the meshes, ``P + p``
the same pair on the hulls. Its answers are ``pin.computeDistance``'s on those models.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ..._pending import Pending
from . import NativeUnavailable
from .models import _LibModel, _p, distance_request_table

HEAD = 7  # values per curve before its configuration in mpn_certify's output (see mpnative.cpp)


class NativeCertifier(_LibModel):
    """Compiled pair distances and certified search of the geometry model ``gm`` (pairs: the
    collision pairs ``pin_idx`` of ``gm``; ``pair_geoms``: their geometries, first and second).

    ``hull_of[k]``: the convex hull of geometry k (``meshes.convex_hull``, held by the mesh), or
    None where the geometry is its own bound. ``requests``: pin's distance requests of a
    GeometryData of ``gm`` (their GJK settings are copied; ``rel_err = abs_err = 0``).
    ``kinematics``: the kinematic tables of the sphere model the bounds use.
    Calls are serialized by a lock (they share the model's scratch)."""

    def __init__(self, lib: ctypes.CDLL, robot: Any, gm: Any, pin_idx: np.ndarray,  # noqa: ANN401
                 pair_geoms: tuple[np.ndarray, np.ndarray], hull_of: list, requests: Any,  # noqa: ANN401
                 kinematics: tuple[np.ndarray, ...], geoms: tuple[list, list] | None = None) -> None:
        super().__init__(lib, kinematics, gm)
        f, i = np.float64, np.int64
        gos, gs = geoms if geoms is not None else (list(gm.geometryObjects), None)
        gs = gs if gs is not None else [go.geometry for go in gos]
        n = len(gos)
        addrs = np.array([self._verified(go, g) for go, g in zip(gos, gs, strict=True)], dtype=np.int64)
        joints = np.array([int(go.parentJoint) for go in gos], dtype=np.int64)
        M = np.array([go.placement.homogeneous for go in gos], dtype=float).reshape(n, 16)
        hk = [k for k, h in enumerate(hull_of) if h is not None]
        for k in hk:
            self._verified_hull(gos[k], gs[k], hull_of[k])
        # geometry k: pin's object; n + j: the hull of mesh hk[j]; the others are their own hull
        rows = (np.r_[addrs, addrs[hk]], np.r_[np.zeros(n, dtype=np.int64), np.ones(len(hk), dtype=np.int64)],
                np.r_[joints, joints[hk]], np.concatenate([M, M[hk]]))
        self._ok(lib.mpn_model_add_geoms(self._h, len(rows[0]), *(self._c(x, f if x.dtype == f else i) for x in rows)))
        hidx = np.arange(n, dtype=np.int64)
        hidx[hk] = n + np.arange(len(hk))
        P = len(pin_idx)
        g1, g2 = (np.asarray(x, dtype=np.int64) for x in pair_geoms)
        dreq, ireq = distance_request_table(requests, np.asarray(pin_idx, dtype=np.int64))
        dreq[:, 0] = dreq[:, 1] = 0.0  # rel_err, abs_err: exact distances
        self._ok(lib.mpn_model_set_distance_pairs(
            self._h, 2 * P, self._c(np.r_[g1, hidx[g1]], i), self._c(np.r_[g2, hidx[g2]], i),
            self._c(np.r_[dreq, dreq], f), self._c(np.r_[ireq, ireq], i)))
        self.P = P
        self.piece_meshes = self._set_pieces(gos, hk)
        self.dof = int(robot.dof)
        self.lock = threading.Lock()
        self.searches = False  # the certified search's tables are set (set_tables)
        self._q = np.zeros(self.dof)
        self._pairs = np.zeros(max(1, 2 * P), dtype=np.int64)
        self._out = np.zeros(max(1, 2 * P))
        self._qa, self._pa, self._oa = _p(self._q), _p(self._pairs), _p(self._out)
        self._dist = lib.mpn_distances
        self._cnt = np.zeros(2, dtype=np.int64)
        self._job: _Job | None = None  # a clearance profile running on the library's thread
        self._arrs.clear()  # the library copied them

    def _set_pieces(self, gos: list, meshes: list[int]) -> int:
        """The convex pieces (``meshes.convex_pieces``) of the meshes among ``meshes`` that come
        from a file (a robot's: cached; a scene mesh keeps its hull bound only), for the search's
        piece bounds (``piece_bound``). Returns the meshes given pieces (0 if any step fails: an
        optional refinement of the hull bounds)."""
        from ..meshes import convex_pieces

        try:
            return self._add_pieces(gos, [(k, convex_pieces(gos[k])) for k in meshes
                                          if getattr(gos[k], "meshPath", "")])
        except NativeUnavailable:
            return 0

    def piece_bounds(self, q: np.ndarray, pairs: np.ndarray, stop: np.ndarray) -> np.ndarray:
        """Per listed pair (indices into ``pin_idx``): a lower bound on its mesh distance at q
        from its meshes' convex pieces (at least its hull distance; -inf where neither mesh has
        pieces), or, once a couple of pieces comes within ``stop``, that couple's distance: the
        compiled search's ``piece_bound``."""
        n = len(pairs)
        out = np.empty(n)
        pa = np.ascontiguousarray(pairs, dtype=np.int64)
        st = np.ascontiguousarray(stop, dtype=np.float64)
        if st.shape != (n,):
            raise ValueError(f"piece_bounds: {n} pairs, {st.shape} stops")
        with self._locked():
            self._q[:] = q
            self._ok(self._lib.mpn_piece_bounds(self._h, self._qa, _p(pa) if n else 0, n, _p(st) if n else 0,
                                                _p(out) if n else 0))
        return out

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """The model's lock, once a clearance profile started here has finished (its result is
        kept for its caller)."""
        with self.lock:
            if self._job is not None:
                self._job.join_locked()
            yield

    def set_tables(self, t: Any, m: Any, hull_exact: np.ndarray) -> None:  # noqa: ANN401
        """Give the search its tables: ``t`` the certified PairTables, ``m`` the sphere model
        (balls of the side bodies, obstacles), ``hull_exact`` (P,) pairs whose hull distance is exact."""
        f, i, c = np.float64, np.int64, self._c
        P, dof = len(t.pa), self.dof
        if P != self.P:
            raise NativeUnavailable(f"certified tables: {P} pairs, the model has {self.P}")
        with self._locked():  # not while a clearance profile reads the tables
            self._set_tables(t, m, hull_exact, f, i, c, P, dof)
        self._arrs.clear()
        self.searches = True

    def _set_tables(self, t: Any, m: Any, hull_exact: np.ndarray, f: type, i: type, c: Any, P: int,  # noqa: ANN401
                    dof: int) -> None:
        self._ok(self._lib.mpn_cert_set_tables(
            self._h, dof, len(m.g_b0), c(m.g_b0, i), c(m.g_b1, i), len(m.b_r), c(m.b_joint, i), c(m.b_local, f),
            c(m.b_r, f), len(m.otype), c(m.otype, i), c(m.oinv, f), c(m.oparam, f), P, c(t.pa, i), c(t.pb, i),
            c(t.pw, i), c(t.pad, f), c(t.no_ub, i), c(hull_exact, i), c(t.mask_a, f), c(t.mask_b, f),
            c(t.Wmax, f), c(t.Qm, f), c(t.gj, i), c(t.anc, i)))

    def distances(self, q: np.ndarray, pairs: np.ndarray, hull: bool = False) -> np.ndarray:
        """coal's distance [m] of each listed pair (indices into ``pin_idx``) at q, on the meshes
        or (``hull``) on their convex hulls."""
        n = len(pairs)
        if n > len(self._pairs):  # a pair listed more than once
            return np.concatenate([self.distances(q, pairs[k:k + len(self._pairs)], hull)
                                   for k in range(0, n, len(self._pairs))])
        with self._locked():
            self._q[:] = q
            self._pairs[:n] = pairs
            if hull:
                self._pairs[:n] += self.P
            r = self._dist(self._h, self._qa, self._pa, n, self._oa)
            if r < 0:
                self._ok(r)
            return self._out[:n].copy()

    def certify(self, kind: int, A: np.ndarray, D: np.ndarray, absd: np.ndarray, tol: float,
                budget: int) -> tuple[np.ndarray, int, int]:
        """One search over K curves (``mpn_certify``): kind 0, lines ``A[k] + s D[k]``; kind 1,
        cubic pieces (``A`` the (4, K, dof) PPoly coefficients, ``D`` the K + 1 breakpoints).
        ``absd`` (K, dof): each joint's motion bound per unit s. Returns (out (K, HEAD + dof),
        hull distances, mesh distances): per curve status (0 certified, 1 contact, 2 budget,
        -1 skipped), pair, clearance, s, the refusal's min_clearance, the smallest bound met while
        alive, configurations evaluated, then the configuration refused."""
        A, D, absd, out = self._certify_arrays(kind, A, D, absd)
        with self._locked():
            self._cnt[:] = 0
            self._ok(self._lib.mpn_certify(*self._certify_args(kind, A, D, absd, tol, budget, out, self._cnt)))
            return out, int(self._cnt[0]), int(self._cnt[1])

    def certify_start(self, kind: int, A: np.ndarray, D: np.ndarray, absd: np.ndarray, tol: float,
                      budget: int) -> Pending[tuple[np.ndarray, int, int]]:
        """:meth:`certify` on the library's own thread (``mpn_certify_start``): returns at once a
        call that waits for the search and returns what :meth:`certify` would (its ``ready()``:
        the search has finished). Meanwhile the caller's Python runs; any other call on this model
        waits for the search first."""
        A, D, absd, out = self._certify_arrays(kind, np.array(A, dtype=np.float64, copy=True),
                                               np.array(D, dtype=np.float64, copy=True),
                                               np.array(absd, dtype=np.float64, copy=True))  # its own copies
        cnt = np.zeros(2, dtype=np.int64)
        job = _Job(self, (A, D, absd, out, cnt), lambda: (out, int(cnt[0]), int(cnt[1])))
        with self._locked():
            self._ok(self._lib.mpn_certify_start(*self._certify_args(kind, A, D, absd, tol, budget, out, cnt)))
            self._job = job
        return Pending(job.result, job.ready)

    def _certify_args(self, kind: int, A: np.ndarray, D: np.ndarray, absd: np.ndarray, tol: float, budget: int,
                      out: np.ndarray, cnt: np.ndarray) -> tuple:
        """The arguments of ``mpn_certify`` / ``mpn_certify_start`` (the arrays as the library reads them)."""
        return (self._h, int(kind), len(absd), _p(A) if A.size else 0, _p(D) if D.size else 0,
                _p(absd) if absd.size else 0, float(tol), int(budget), _p(out), _p(cnt))

    def _certify_arrays(self, kind: int, A: np.ndarray, D: np.ndarray,
                        absd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The search's inputs as the library reads them, and its output array."""
        if not self.searches:
            raise NativeUnavailable("the certified search's tables are not set")
        f = np.float64
        A = np.ascontiguousarray(A, dtype=f)
        D = np.ascontiguousarray(D, dtype=f)
        absd = np.ascontiguousarray(absd, dtype=f)
        K = len(absd)
        dof = self.dof
        if absd.shape != (K, dof) or (kind == 0 and (A.shape != (K, dof) or D.shape != (K, dof))) \
                or (kind == 1 and (A.shape != (4, K, dof) or D.shape != (K + 1,))):
            # the library reads these sizes: any other shape would be read out of bounds
            raise ValueError(f"certify: inconsistent shapes {A.shape}, {D.shape}, {absd.shape} (dof {dof})")
        return A, D, absd, np.zeros((K, HEAD + dof))

    def clearance_start(self, Q: np.ndarray) -> Callable[[], tuple[np.ndarray, np.ndarray, int, int]]:
        """:meth:`clearance` of Q on the library's own thread (``mpn_clearance_start``): returns
        at once a call that waits for it and returns what :meth:`clearance` would. Meanwhile
        the caller's Python runs (the thread does not need the interpreter); any other call on
        this model waits for the profile first."""
        Q, out, arg = self._clearance_arrays(np.array(Q, dtype=np.float64, order="C", copy=True))  # its own copy
        cnt = np.zeros(2, dtype=np.int64)
        job = _Job(self, (Q, out, arg, cnt), lambda: (out, arg, int(cnt[0]), int(cnt[1])))
        with self._locked():
            self._ok(self._lib.mpn_clearance_start(self._h, _p(Q) if Q.size else 0, len(Q), _p(out) if len(Q) else 0,
                                                   _p(arg) if len(Q) else 0, _p(cnt)))
            self._job = job
        return Pending(job.result, job.ready)

    def _clearance_arrays(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.searches:
            raise NativeUnavailable("the certified search's tables are not set")
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.dof:
            raise ValueError(f"clearance: expected configurations of shape (n, {self.dof}), got {Q.shape}")
        return Q, np.empty(len(Q)), np.empty(len(Q), dtype=np.int64)

    def clearance(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
        """``CertifiedValidator.clearance_profile`` compiled (``mpn_clearance``): per row of Q the
        clearance [m] and closest world pair (-1: none), plus the hull and mesh distances asked."""
        Q, out, arg = self._clearance_arrays(Q)
        with self._locked():
            self._cnt[:] = 0
            self._ok(self._lib.mpn_clearance(self._h, _p(Q) if Q.size else 0, len(Q), _p(out) if len(Q) else 0,
                                             _p(arg) if len(Q) else 0, _p(self._cnt)))
            return out, arg, int(self._cnt[0]), int(self._cnt[1])


class _Job:
    """A call running on the library's thread (:meth:`NativeCertifier.clearance_start`,
    :meth:`NativeCertifier.certify_start`): the arrays it reads and writes (``arrays``) stay alive
    with it; :meth:`wait` joins it once (under the model's lock); :meth:`result` then returns
    ``answer()`` (what the synchronous call would return)."""

    def __init__(self, owner: NativeCertifier, arrays: tuple, answer: Callable[[], Any]) -> None:
        self.owner, self.arrays, self.answer = owner, arrays, answer
        self._rc: int | None = None
        self._err = ""

    def wait(self) -> None:
        with self.owner.lock:
            self.join_locked()

    def join_locked(self) -> None:
        """Join the library's thread (the owner's lock held by the caller)."""
        o = self.owner
        if self._rc is None:
            self._rc = int(o._lib.mpn_join(o._h))
            if self._rc < 0:
                self._err = o._lib.mpn_last_error().decode(errors="replace")
        if o._job is self:
            o._job = None

    def ready(self) -> bool:
        """The call returned (:meth:`result` would not wait; ``mpn_finished``, a poll), read under
        the owner's lock (a call holding it joins this job first)."""
        with self.owner.lock:
            return self._rc is not None or bool(self.owner._lib.mpn_finished(self.owner._h))

    def result(self) -> Any:  # noqa: ANN401 - the answer of the call it runs
        self.wait()
        if self._rc is not None and self._rc < 0:
            raise NativeUnavailable(self._err)
        return self.answer()
