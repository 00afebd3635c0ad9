"""The library's models on the Python side: :class:`NativeModel` (one checker: the sphere
broadphase and coal's narrowphase per state, batch or segment walk), the ``_LibModel`` base they
share with :class:`~manipplan.collision.native.certifier.NativeCertifier`, and the tables they are
built from (coal requests field by field, pin's pairs, the kinematic tables once per robot)."""

from __future__ import annotations

import ctypes
import threading
from typing import Any

import numpy as np

from ..._arrays import unique_sorted
from . import NativeUnavailable, tables

# coal objects whose address (id()) was checked, kept alive so that the address stays theirs:
# robot meshes are shared by every problem's geometry model, so each is checked once per process
_VERIFIED: dict[int, Any] = {}
_VERIFIED_HULL: dict[int, tuple] = {}  # mesh address -> (mesh, its hull, the hull it holds)
_MAX_KEPT = 1024


def _p(a: np.ndarray) -> int:
    return a.ctypes.data


def _remember(cache: dict, key: int, value: Any) -> None:  # noqa: ANN401
    if len(cache) >= _MAX_KEPT:
        cache.clear()
    cache[key] = value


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

    def _verified(self, go: Any, g: Any) -> int:  # noqa: ANN401
        """The address of ``go``'s coal object, checked once per object (its node type read
        through the address: a guard against a binding whose id() is not the address)."""
        addr = int(g.id()) if hasattr(g, "id") else 0
        hit = _VERIFIED.get(addr)
        if hit is None:
            probe = np.zeros(2)
            if not addr or self._lib.mpn_probe(addr, _p(probe)) != 0 or int(probe[0]) != int(g.getNodeType()):
                raise NativeUnavailable(f"geometry {go.name}: its coal object cannot be read natively")
            _remember(_VERIFIED, addr, g)  # kept alive: the address stays this object's
        return addr

    def _verified_hull(self, go: Any, src: Any, hull: Any) -> None:  # noqa: ANN401
        """Check (once per mesh and hull) that the hull ``go``'s mesh holds is ``hull`` (coal's
        Python ConvexBase has no id(): the library reaches the hull through the mesh)."""
        addr = int(src.id())
        hit = _VERIFIED_HULL.get(addr)
        if hit is None or hit[1] is not hull:
            pts = np.asarray(hull.points()) if hasattr(hull, "points") else None
            probe = np.zeros(5)
            if pts is None or len(pts) == 0 or self._lib.mpn_probe_hull(addr, _p(probe)) != 0 \
                    or int(probe[0]) != int(hull.getNodeType()) or int(probe[1]) != len(pts) \
                    or not np.array_equal(probe[2:], pts[0]):
                raise NativeUnavailable(f"geometry {go.name}: its convex hull cannot be reached natively")
            # the mesh and the hull it holds now (a shared_ptr through its Python wrapper) stay alive:
            # if the mesh's hull were rebuilt later, the object the library points at remains
            hit = (src, hull, src.convex)
            _remember(_VERIFIED_HULL, addr, hit)
        # and as long as this model, whatever the cache drops; with the hull the mesh holds now
        # (the one the library will point at, should the mesh's hull have been rebuilt since)
        self._keep.append((hit, src.convex))

    def _add_pieces(self, gos: list, pieces_of: list[tuple[int, Any]]) -> int:
        """Hand the library the convex pieces ``pieces_of`` ((geometry index, ``ConvexPieces`` or
        None) per mesh; ``mpn_model_set_pieces``): their hulls (the library's own,
        ``mpn_hulls_new``) added as geometries placed as their meshes. Returns the meshes given
        pieces."""
        f, i = np.float64, np.int64
        owners, addrs, joints, Ms, centres, radii = [], [], [], [], [], []
        for k, pieces in pieces_of:
            if pieces is None:
                continue
            go = gos[k]
            self._keep.append(pieces)  # the library's hulls live as long as this model
            n = len(pieces.addrs)
            owners += [k] * n
            addrs += pieces.addrs
            joints += [int(go.parentJoint)] * n
            Ms += [go.placement.homogeneous] * n
            centres.append(pieces.centres)
            radii.append(pieces.radii)
        if not owners:
            return 0
        first = self._lib.mpn_model_add_geoms(self._h, len(addrs), self._c(np.array(addrs), i),
                                              self._c(np.zeros(len(addrs)), i), self._c(np.array(joints), i),
                                              self._c(np.array(Ms, dtype=f).reshape(len(addrs), 16), f))
        self._ok(first)
        self._ok(self._lib.mpn_model_set_pieces(self._h, len(owners), self._c(np.array(owners), i),
                                                self._c(first + np.arange(len(owners)), i),
                                                self._c(np.concatenate(centres), f), self._c(np.concatenate(radii), f)))
        return len(set(owners))

    def _ok(self, r: int) -> None:
        if r < 0:
            raise NativeUnavailable(self._lib.mpn_last_error().decode(errors="replace"))

    def __del__(self) -> None:
        h, self._h = getattr(self, "_h", None), None
        if h:
            self._lib.mpn_model_free(h)


class NativeModel(_LibModel):
    """One checker's model in the library: kinematics, spheres, obstacles, pin's geometries and
    pairs. ``check`` / ``check_batch`` / ``segment`` answer exactly as the Python path does.

    ``hull_pretest``: a pair with a triangle mesh on either side tests the meshes' convex hulls
    first (:meth:`_set_hulls`); the verdicts are the same, found faster."""

    def __init__(self, lib: ctypes.CDLL, checker, *, hull_pretest: bool = True,  # noqa: ANN001
                 pair_tables: bool | None = None) -> None:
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
        self.hull_pairs = 0
        self.piece_meshes = 0  # meshes with convex pieces (see _set_pieces)
        self.witness_pairs = 0  # world pairs with the collision witness (see _set_witnesses)
        self._piece_candidates: list[int] = []  # meshes with a hull pre-test (set by _set_hulls)
        if hull_pretest:
            try:
                self.hull_pairs = self._set_hulls(gm, g1, g2, checker)
            except NativeUnavailable:  # an optional speed-up: the checker answers the same without it
                self.hull_pairs = 0
            # optional speed-ups after the hulls (the checker answers the same without them): a
            # failure leaves them off
            if self.hull_pairs:
                try:
                    self.piece_meshes = self._set_pieces(list(gm.geometryObjects), self._piece_candidates, checker)
                except Exception:  # noqa: BLE001 - e.g. coal's bindings on an odd mesh
                    self.piece_meshes = 0
            try:
                self.witness_pairs = self._set_witnesses(checker, g1[: len(m.wp_g)], g2[: len(m.wp_g)], dreq[: len(m.wp_g), 0])
            except Exception:  # noqa: BLE001 - as above
                self.witness_pairs = 0
        self.table_pairs = 0  # self pairs with a cell table (tables.set_pair_tables)
        self.table_sp: list[int] = []  # their self-pair indices, per table
        self.table_swept: list[int] = []  # per table: 0, or the side (1/2) swept about its own joint
        if pair_tables is None:
            pair_tables = tables.ENABLED
        if pair_tables and self.hull_pairs:  # (the tables' cells are filled from the hulls)
            try:
                self.table_pairs = tables.set_pair_tables(self, checker, g1, g2, dreq, ireq)
            except Exception:  # noqa: BLE001 - an optional speed-up (the same verdicts without it)
                self.table_pairs = 0
        self.dof = int(checker.robot.dof)
        # persistent buffers and their addresses (``ndarray.ctypes.data`` costs ~1 µs a call)
        self._q = np.zeros(self.dof)
        self._qa = _p(self._q)
        self._a, self._d, self._scratch = np.zeros(self.dof), np.zeros(self.dof), np.zeros(self.dof)
        self._aa, self._da, self._sa = _p(self._a), _p(self._d), _p(self._scratch)
        self._orders: dict[int, tuple[np.ndarray, int]] = {}
        self._cnt = np.zeros(9, dtype=np.int64)  # mpn_counters writes 9 (since ABI 9)
        self._check = lib.mpn_check
        from . import fast

        # the per-state calls without ctypes (same verdicts: the same library functions), if built
        fm = fast()
        self._fast_check = getattr(fm, "check", None)
        self._fast_between = getattr(fm, "segment_between", None)
        self._seg = lib.mpn_segment
        self._pruned = lib.mpn_segment_pruned
        self._between = lib.mpn_segment_between
        self._checked = np.zeros(2, dtype=np.int64)  # states checked, states of the segment (between)
        self.steps = 0  # the last segment_between's step count
        self._checked_a = _p(self._checked)
        self._n_a = self._checked_a + self._checked.itemsize
        self._b = np.zeros(self.dof)
        self._ba = _p(self._b)
        cont = np.ascontiguousarray(np.asarray(checker.robot.continuous, dtype=np.uint8).reshape(-1))
        if len(cont) != self.dof:
            raise NativeUnavailable(f"{len(cont)} continuous-joint flags for {self.dof} joints")
        self._ok(lib.mpn_model_set_continuous(h, self.dof, _p(cont)))
        self.continuous = cont.astype(bool)
        self._arrs.clear()  # the library copied them

    def _set_hulls(self, gm, g1: np.ndarray, g2: np.ndarray, checker=None) -> int:  # noqa: ANN001 - pin.GeometryModel
        """Give every pair with a triangle mesh on either side the convex-hull pre-test
        (``mpn_model_set_pair_hulls``): the hulls (``meshes.convex_hull``, held by the meshes: the
        same objects the certified search bounds distances with) are added as geometries placed as
        their meshes, and a pair whose hulls are apart by more than its margin + 10 µm is free
        without the meshes' BVH traversal. Sound because a mesh lies inside its hull; the pad
        keeps GJK's tolerance (1e-6) from calling touching hulls apart. Returns the number of
        pairs with the pre-test (0 when no geometry is a mesh qhull can hull)."""
        import coal

        from ..certified.distances import _hull_of
        from ..meshes import convex_hull

        gos = list(gm.geometryObjects)
        gs = [go.geometry for go in gos]
        hulls = [_hull_of(g, coal, convex_hull) for g in gs]
        hk = [k for k, hull in enumerate(hulls) if hull is not None]
        if not hk or not len(g1):
            return 0
        for k in hk:
            self._verified_hull(gos[k], gs[k], hulls[k])
        f, i = np.float64, np.int64
        n0 = len(gos)
        addrs = np.array([int(gs[k].id()) for k in hk], dtype=i)
        joints = np.array([int(gos[k].parentJoint) for k in hk], dtype=i)
        M = np.array([gos[k].placement.homogeneous for k in hk], dtype=f).reshape(len(hk), 16)
        first = self._lib.mpn_model_add_geoms(self._h, len(hk), self._c(addrs, i), self._c(np.ones(len(hk), i), i),
                                              self._c(joints, i), self._c(M, f))
        self._ok(first)
        sub = np.arange(n0, dtype=i)
        sub[hk] = first + np.arange(len(hk))
        h1, h2 = sub[g1], sub[g2]
        none = (h1 == g1) & (h2 == g2)
        h1[none] = h2[none] = -1
        self._ok(self._lib.mpn_model_set_pair_hulls(self._h, len(g1), self._c(h1, i), self._c(h2, i), 1e-5))
        used = unique_sorted(np.concatenate([g1[~none], g2[~none]])) if len(g1) else np.zeros(0, dtype=i)
        self._piece_candidates = [int(k) for k in used if hulls[int(k)] is not None]
        return int((~none).sum())

    def _set_pieces(self, gos: list, meshes: list[int], checker=None) -> int:  # noqa: ANN001
        """Give the meshes ``meshes`` (geometry indices, each with a hull pre-test) their convex
        pieces (``meshes.convex_pieces``; a scene mesh's from the arrays it was built from):
        where a pair's hulls touch, its pieces are tested before the meshes (the same verdicts).
        Returns the meshes given pieces."""
        from ..meshes import convex_pieces
        from .pretests import scene_mesh_arrays

        return self._add_pieces(gos, [(k, convex_pieces(gos[k], scene_mesh_arrays(checker, k))) for k in meshes])

    def _set_witnesses(self, checker, g1: np.ndarray, g2: np.ndarray, margins: np.ndarray) -> int:  # noqa: ANN001
        """Give the world pairs of a robot mesh and a primitive obstacle the collision witness
        (``mpn_model_set_witnesses``): before the meshes' traversal, some of the mesh's outer
        vertices that triangles use (``pretests.witness_points``) are tested against the obstacle's exact
        signed distance, and one inside proves the collision. Only where the kernel's obstacle is
        the pair's very solid (a box, sphere, cylinder or capsule of the same size and pose; a mesh
        obstacle is a box around it there) and the margin is >= 0. Returns the pairs given it."""
        import coal

        from ..meshes import convex_hull, convex_pieces
        from .pretests import same_solid, scene_mesh_arrays, witness_points

        m, gm, bodies = checker.model, checker.geom_model, checker.bodies
        gos = list(gm.geometryObjects)
        verts: dict[int, np.ndarray] = {}
        solid: dict[tuple[int, int], bool] = {}  # (obstacle geometry, kernel obstacle) -> same solid
        pids, wg, wk = [], [], []
        for i in range(len(g1)):
            a, b = int(g1[i]), int(g2[i])
            if bodies[a].kind == "world":
                a, b = b, a
            if bodies[b].kind != "world" or bodies[a].kind == "world" or not margins[i] >= 0.0:
                continue
            k = int(m.wp_k[i])
            if (b, k) not in solid:
                solid[b, k] = same_solid(coal, gos[b], int(m.otype[k]), np.asarray(m.oinv[k]), np.asarray(m.oparam[k]))
            if not solid[b, k]:
                continue
            if a not in verts:
                verts[a] = witness_points(gos[a], convex_hull, convex_pieces, scene_mesh_arrays(checker, a))
            if not len(verts[a]):
                continue
            pids.append(i)
            wg.append(a)
            wk.append(k)
        if not pids:
            return 0
        owners = sorted({g for g in wg})
        V = np.concatenate([verts[g] for g in owners])
        own = np.concatenate([np.full(len(verts[g]), g, dtype=np.int64) for g in owners])
        f, i64 = np.float64, np.int64
        self._ok(self._lib.mpn_model_set_witnesses(self._h, len(own), self._c(own, i64), self._c(V, f), len(pids),
                                                   self._c(np.array(pids), i64), self._c(np.array(wg), i64),
                                                   self._c(np.array(wk), i64)))
        return len(pids)

    def check(self, q: np.ndarray) -> bool:
        """q (a sequence of ``dof`` values) is collision-free."""
        if self._fast_check is not None:
            return self._fast_check(self._h, self.dof, q)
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

    def segment_free(self, a: np.ndarray, d: np.ndarray, n: int, start_valid: bool = False) -> tuple[bool, int]:
        """(every state a + d * t / n, t = 0..n, is free; the states checked): the same verdict as
        :meth:`segment` over those states, with the states that the sphere tests' clearances and
        motion bounds prove free at a checked neighbour skipped (``mpn_segment_pruned``).
        ``start_valid``: the caller knows ``a`` is free (t = 0 is not checked)."""
        self._a[:] = a
        self._d[:] = d
        r = self._pruned(self._h, self._aa, self._da, self.dof, int(n), int(start_valid), self._sa, self._checked_a)
        if r < 0:
            self._ok(r)
        return r == 1, int(self._checked[0])

    def segment_between(self, a, b, resolution: float, start_valid: bool = False) -> tuple[bool, int]:  # noqa: ANN001
        """:meth:`segment_free` of the segment a -> b (sequences of ``dof`` values) at ``resolution``:
        the direction (the short way round continuous joints) and the number of steps,
        ``max(1, ceil(|d| / resolution))``, computed in the library (``mpn_segment_between``);
        that number is left in ``steps``."""
        if self._fast_between is not None:
            free, checked, self.steps = self._fast_between(self._h, self.dof, a, b, resolution, start_valid)
            return free, checked
        self._a[:] = a
        self._b[:] = b
        r = self._between(self._h, self._aa, self._ba, self.dof, float(resolution), int(start_valid), self._sa,
                          self._checked_a, self._n_a)
        if r < 0:
            self._ok(r)
        self.steps = int(self._checked[1])
        return r == 1, int(self._checked[0])

    def shortcut(self, path: np.ndarray, resolution: float, uniforms: np.ndarray, attempts: int, patience: int,
                 min_gain: float, time_limit: float) -> tuple[np.ndarray, int]:
        """(path shortened, states checked): ``manipplan.paths.shortcut``'s steps in one call of the
        library (``mpn_shortcut``), every new segment checked as :meth:`segment_between` checks it
        (start not assumed free); ``uniforms``: the draws in [0, 1), two per attempt (``attempts``
        < 0: as many as ``max(60, 10 x the reduced path's length)`` needs)."""
        P = np.ascontiguousarray(path, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != self.dof:
            raise ValueError(f"shortcut: expected a path of shape (n, {self.dof}), got {P.shape}")
        U = np.ascontiguousarray(uniforms, dtype=np.float64)
        cap = len(P) + len(U) // 2 + 1  # the reduced path grows by at most one row an attempt
        out = np.empty((cap, self.dof))
        cnt = np.zeros(3, dtype=np.int64)
        self._ok(self._lib.mpn_shortcut(self._h, _p(P), len(P), self.dof, float(resolution), _p(U), len(U),
                                        int(attempts), int(patience), float(min_gain), float(time_limit), _p(out),
                                        cap, _p(cnt)))
        return out[: int(cnt[0])].copy(), int(cnt[1])

    def counters(self) -> tuple[int, int, int]:
        """(states checked, exact pair calls, states the spheres cleared)."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[0]), int(self._cnt[1]), int(self._cnt[2])

    def hull_cleared(self) -> int:
        """Exact pair calls that the convex-hull pre-test decided (free) without the meshes."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[3])

    def witnessed(self) -> int:
        """Exact pair calls a witness vertex decided (in collision) without the meshes."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[5])

    def table_cleared(self) -> tuple[int, int]:
        """(self-pair tests a cell table decided, cells evaluated) (see :mod:`.tables`)."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[7]), int(self._cnt[8])

    def plane_cleared(self) -> int:
        """Hull tests that the pair's separating plane from its previous hull query decided (apart)
        without coal (of :meth:`hull_cleared`, and of the pruned walk's widened tests)."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[6])

    def piece_cleared(self) -> int:
        """Of :meth:`hull_cleared`, the calls that the meshes' convex pieces decided (the hulls
        touched)."""
        self._lib.mpn_counters(self._h, _p(self._cnt))
        return int(self._cnt[4])


def pair_geometries(gm, pin_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(first, second) geometry indices of the collision pairs ``pin_idx`` of ``gm``."""
    cps = list(gm.collisionPairs)
    return (np.array([int(cps[int(k)].first) for k in pin_idx], dtype=np.int64),
            np.array([int(cps[int(k)].second) for k in pin_idx], dtype=np.int64))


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


class NativeKinematics(_LibModel):
    """A model of the library holding only a robot's kinematic tables: batched frame Jacobians
    (``mpn_jacobians``) for the manipulability profile, one call for all samples instead of one
    ``pin.computeFrameJacobian`` call per sample, and batched inverse dynamics (``mpn_rnea``) for
    the torque checks. Calls are serialized by a lock (its FK scratch)."""

    def __init__(self, lib: ctypes.CDLL, kinematics: tuple[np.ndarray, ...], dof: int) -> None:
        super().__init__(lib, kinematics, None)
        self.dof = int(dof)
        self.nj = len(kinematics[0])
        self.lock = threading.Lock()
        self._arrs.clear()  # the library copied them

    def jacobians(self, Q: np.ndarray, frame_joint: int, local: np.ndarray) -> np.ndarray:
        """(M, 6, dof) world-aligned Jacobians (pin's LOCAL_WORLD_ALIGNED: linear rows, then
        angular; the planned joints' columns) of the point ``local`` (3,) of joint ``frame_joint``'s
        frame at each row of Q (M, dof)."""
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.dof:
            raise ValueError(f"jacobians: expected configurations of shape (M, {self.dof}), got {Q.shape}")
        loc = np.ascontiguousarray(local, dtype=np.float64).reshape(3)
        out = np.empty((len(Q), 6, self.dof))
        if len(Q):
            with self.lock:
                self._ok(self._lib.mpn_jacobians(self._h, _p(Q), len(Q), self.dof, int(frame_joint), _p(loc), _p(out)))
        return out

    def inverse_dynamics(self, Q: np.ndarray, QD: np.ndarray, QDD: np.ndarray, inertia: np.ndarray,
                         gravity: np.ndarray, threads: int = 1) -> np.ndarray:
        """(M, dof) generalized forces of the planned joints (RNEA, ``mpn_rnea``: pinocchio's
        ``rnea`` torques to round-off) for the rows of Q, QD, QDD (M, dof), the held joints at rest
        at the values in the tables, the rows split between ``threads`` threads. ``inertia``
        (nj, 13): per joint, mass, centre of mass (3) and rotational inertia about it (3 x 3,
        row-major) in its frame; ``gravity`` (3,) [m/s^2]."""
        A = [np.ascontiguousarray(X, dtype=np.float64) for X in (Q, QD, QDD)]
        if any(X.ndim != 2 or X.shape != A[0].shape or X.shape[1] != self.dof for X in A):
            raise ValueError(f"inverse_dynamics: expected q, qd, qdd of one shape (M, {self.dof}), got "
                             f"{[X.shape for X in A]}")
        inert = np.ascontiguousarray(inertia, dtype=np.float64)
        g = np.ascontiguousarray(gravity, dtype=np.float64).reshape(3)
        if inert.shape != (self.nj, 13):
            raise ValueError(f"inverse_dynamics: expected inertias of shape ({self.nj}, 13), got {inert.shape}")
        out = np.empty((len(A[0]), self.dof))
        if len(out):
            with self.lock:
                self._ok(self._lib.mpn_rnea(self._h, _p(A[0]), _p(A[1]), _p(A[2]), len(out), self.dof, _p(inert),
                                            _p(g), max(1, int(threads)), _p(out)))
        return out


_KIN: dict[int, tuple] = {}


def _kinematics(robot, build):  # noqa: ANN001, ANN202 - kinematic_arrays, once per kinematic tree
    """``build(robot)`` (the kinematic tables), kept per loaded model (``Robot.model_source``: the
    robots of one URDF, e.g. one per MBM problem, share it; their own ``model`` is a copy whose
    inertias may change, which the tables do not hold), group and held joint values."""
    model = getattr(robot, "model_source", None) or robot.model
    key = id(model)
    hit = _KIN.get(key)
    # the held joints' values are baked into the tables (their constant transforms)
    stamp = (tuple(robot.joint_names), tuple(np.asarray(robot.home, dtype=float)),
             np.asarray(robot.to_pin(robot.home), dtype=float).tobytes())
    if hit is not None and hit[0] is model and hit[1] == stamp:
        return hit[2]
    arrs = build(robot)
    if len(_KIN) > 16:
        _KIN.clear()
    _KIN[key] = (model, stamp, arrs)
    return arrs
