"""Self pairs' cell tables (``mpn_tables.hpp``) on the Python side: which pairs get one, their
grids, and the tables themselves, kept per process and on disk.

A robot–robot pair of two meshes whose relative pose one or two group joints set (the library
reports them, with the pair's motion bound per joint: ``mpn_pair_joints``; or three, when one
side swept about its own revolute joint leaves two: ``_swept``, ``mpn_swept_joints``), and that the spheres
leave to coal at ``MIN_RATE`` of random states or more (``mpn_pair_flag_rates``), gets a grid over those
joints' values, cells small enough that the two bodies move relative to each other by at most
``HALF_CELL`` from a cell's centre. The library fills the table once (a hull distance per cell:
``mpn_pair_table_fill``); a state then skips the pair when the bound at its cell exceeds how far
it lies from the cell's centre. Tables are kept in this process and in the cache folder
(``tables/``), keyed by everything they are computed from: the library build, the kinematic
tables (held joints included), both hulls' vertices and placements, the pair's request and the
grid. A cache entry holds its own digest, checked at load.
"""

from __future__ import annotations

import hashlib
import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .models import NativeModel

# NativeModel's default; MANIPPLAN_PAIR_TABLES=off turns the tables off (to compare, or to rule them out)
ENABLED = os.environ.get("MANIPPLAN_PAIR_TABLES", "on").lower() not in ("off", "0", "no")
HALF_CELL = 0.016  # [m] the motion bound from a cell's centre to its corners
MAX_CELLS = 1 << 17  # per pair (bytes)
# a table only for a pair the spheres leave to coal at this fraction of RATE_STATES random states
# or more (others cost little without one; the MBM UR5's base / upper arm: 1.0, forearm / wrist 2:
# ~0.5)
MIN_RATE, RATE_STATES = 0.05, 256
SWEEP_STEPS = 32  # turned copies in a swept hull (its sagitta: 0.5 % of the radius)
MAX_PER_JOINT = 4096
MAX_KEPT_BYTES = 64 << 20  # the process's tables together; beyond, the cache starts again
_TABLES: dict[str, np.ndarray] = {}  # key -> filled cells (read-only)
_kept_bytes = [0]
_HULL_DIGESTS: dict[int, tuple[Any, bytes]] = {}  # id(hull) -> (hull, digest of its vertices)
_SWEPT: dict[str, tuple[Any, bytes]] = {}  # swept hulls (see _swept_hull)


def _grid(robot: Any, q: list[int], L: list[float]) -> tuple[list[float], list[float], list[int], list[int]] | None:  # noqa: ANN401
    """(lo, w, cells, periodic) per joint of a pair moved by joints q with bounds L, or None
    (a joint without finite limits that is not revolute)."""
    lo, w, n, per, span = [], [], [], [], []
    for j, b in zip(q, L, strict=True):
        a, z = float(robot.lower[j]), float(robot.upper[j])
        periodic = robot.joints[j].kind != "prismatic" and (bool(robot.continuous[j]) or z - a >= 2 * math.pi - 1e-9)
        s = 2 * math.pi if periodic else z - a
        if not (math.isfinite(s) and s > 0.0):
            return None
        want = 2.0 * HALF_CELL / (len(q) * b) if b > 0.0 else s
        k = max(1, min(MAX_PER_JOINT, math.ceil(s / want)))
        lo.append(0.0 if periodic else a)
        n.append(k)
        w.append(s / k)
        per.append(int(periodic))
        span.append(s)
    while math.prod(n) > MAX_CELLS:  # coarser, joint by joint (fewer states proven)
        i = int(np.argmax(n))
        n[i] = (n[i] + 1) // 2
        w[i] = span[i] / n[i]
    return lo, w, n, per


def _moving_joints(sm: Any, fa: int, fo: int) -> int:  # noqa: ANN401
    """How many configuration coordinates move two bodies on joints ``fa`` and ``fo`` relative to
    each other: the moving joints above one and not the other (as the library's pair terms)."""

    def above(k: int) -> set[int]:
        out = set()
        while k > 0:
            out.add(k)
            k = int(sm.parents[k])
        return out

    return len({int(sm.jq[k]) for k in above(fa) ^ above(fo) if int(sm.jtype[k]) != 0})


def _swept(model: NativeModel, sm: Any, go: Any, hull: Any) -> tuple[int, float, bytes] | None:  # noqa: ANN401
    """Side ``go`` (a mesh with ``hull``) swept about the group joint that turns it (its own
    joint, revolute): the hull of ``SWEEP_STEPS`` turned copies of its hull's vertices, in the
    joint's frame, placed on the joint's parent (the swept volume does not turn with the joint), so
    the pair no longer depends on that joint. Every turned copy lies within ``sag`` (the chord's
    sagitta at the largest radius) of that hull. Returns (its geometry index in the library, sag,
    digest of what it is made from), or None (not a revolute group joint, or no hull)."""
    j = int(go.parentJoint)
    if j <= 0 or int(sm.jtype[j]) != 1 or int(sm.jq[j]) < 0:
        return None
    V = np.asarray(hull.points(), dtype=np.float64).reshape(-1, 3)
    M = go.placement.homogeneous
    P = np.ascontiguousarray(V @ M[:3, :3].T + M[:3, 3])  # in the joint's frame
    a = np.asarray(sm.jaxis[j], dtype=np.float64)
    a = np.ascontiguousarray(a / np.linalg.norm(a))
    r = float(np.linalg.norm(P - np.outer(P @ a, a), axis=1).max())
    sag = r * (1.0 - math.cos(math.pi / SWEEP_STEPS)) * (1.0 + 1e-9) + 1e-9
    place = np.ascontiguousarray(sm.jplace[j], dtype=np.float64)
    made = _swept_hull(P, a)
    if made is None:
        return None
    swept, digest = made
    g = model._lib.mpn_model_add_geom(model._h, swept.addrs[0], int(sm.parents[j]), place.ctypes.data)
    model._ok(g)
    model._keep.append(swept)  # the library's hull lives as long as this model
    return int(g), sag, hashlib.sha256(digest + place.tobytes()).digest()


def _swept_hull(P: np.ndarray, a: np.ndarray) -> tuple[Any, bytes] | None:
    """(the hull as :class:`~manipplan.collision.meshes.LibraryHulls` of one, digest of P, a and
    the steps) of the ``SWEEP_STEPS`` copies of points ``P`` turned about the unit axis ``a``
    through the origin. qhull on all the copies costs ~40 ms (the MBM UR5's 14 swept sides:
    1.3 s), so each is built once: kept in this process, its vertices and triangles in the cache
    folder (``tables/``; the hull is rebuilt from them without qhull). None when qhull cannot
    hull the copies."""
    from ... import _cache
    from ..meshes import LibraryHulls

    digest = hashlib.sha256(P.tobytes() + a.tobytes() + repr(SWEEP_STEPS).encode()).digest()
    k = "swept-" + digest.hex()[:40]
    hit = _SWEPT.get(k)
    if hit is not None:
        return hit
    hull = None
    source = None  # points whose hull is the swept hull: its own vertices from an older entry
    saved = _cache.load_arrays("tables", k)
    if saved is not None and "pts" in saved and "digest" in saved:
        pts = np.ascontiguousarray(saved["pts"], dtype=np.float64)
        tris = np.ascontiguousarray(saved["tris"], dtype=np.int64) if "tris" in saved else None
        made_of = pts.tobytes() + (tris.tobytes() if tris is not None else b"")
        if pts.ndim == 2 and pts.shape[1] == 3 and hashlib.sha256(made_of).hexdigest() == str(saved["digest"]):
            if tris is None:
                source = pts  # an entry of the hull's vertices only (hulled again: a few ms)
            elif tris.ndim == 2 and tris.shape[1] == 3:
                try:
                    hull = LibraryHulls([pts], [tris])
                except ValueError:
                    hull = None
    if hull is None:
        try:
            hull = LibraryHulls([source if source is not None else _turned_copies(P, a)])
        except ValueError:
            return None
        pts, tris = hull.points[0], hull.triangles[0]
        _cache.save_arrays("tables", k, pts=pts, tris=tris,
                           digest=np.array(hashlib.sha256(pts.tobytes() + tris.tobytes()).hexdigest()))
    if len(_SWEPT) >= 256:
        _SWEPT.clear()
    _SWEPT[k] = (hull, digest)
    return _SWEPT[k]


def _turned_copies(P: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The ``SWEEP_STEPS`` copies of points ``P`` (n, 3) turned about the unit axis ``a`` through
    the origin by equal steps of a full turn, stacked (SWEEP_STEPS n, 3)."""
    A = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])  # A v = a x v
    copies = []
    for th in np.linspace(0.0, 2 * math.pi, SWEEP_STEPS, endpoint=False):
        R = np.eye(3) + math.sin(th) * A + (1 - math.cos(th)) * (A @ A)  # Rodrigues: about a by th
        copies.append(P @ R.T)
    return np.ascontiguousarray(np.vstack(copies))


def _hull_digest(hull: Any) -> bytes:  # noqa: ANN401
    hit = _HULL_DIGESTS.get(id(hull))
    if hit is None or hit[0] is not hull:
        if len(_HULL_DIGESTS) >= 1024:
            _HULL_DIGESTS.clear()
        hit = (hull, hashlib.sha256(np.ascontiguousarray(hull.points(), dtype=np.float64).tobytes()).digest())
        _HULL_DIGESTS[id(hull)] = hit  # the hull stays alive: its id stays its own
    return hit[1]


def _load(k: str, size: int) -> np.ndarray | None:
    from ... import _cache

    hit = _cache.load_arrays("tables", k)
    if hit is None or "cells" not in hit or "digest" not in hit:
        return None
    cells = np.ascontiguousarray(hit["cells"], dtype=np.uint8)
    if cells.shape != (size,) or hashlib.sha256(cells.tobytes()).hexdigest() != str(hit["digest"]):
        return None  # a damaged entry: computed again
    return cells


def _save(k: str, cells: np.ndarray) -> None:
    from ... import _cache

    _cache.save_arrays("tables", k, cells=cells, digest=np.array(hashlib.sha256(cells.tobytes()).hexdigest()))


def set_pair_tables(model: NativeModel, checker: Any, g1: np.ndarray, g2: np.ndarray, dreq: np.ndarray,  # noqa: ANN401
                    ireq: np.ndarray) -> int:
    """Give ``model``'s robot–robot self pairs of two meshes moved by one or two joints their cell
    tables (``g1``, ``g2``, ``dreq``, ``ireq``: each pair id's geometries and request fields, as
    the library got them). Returns the number of pairs given one."""
    import coal

    from ...collision.certified.distances import _hull_of
    from ...collision.meshes import convex_hull
    from . import status

    lib, h = model._lib, model._h
    sm = checker.model
    ns, nw = len(sm.sp_a), len(sm.wp_g)
    if ns == 0:
        return 0
    q = np.zeros((ns, 2), dtype=np.int64)
    L = np.zeros((ns, 2))
    model._ok(lib.mpn_pair_joints(h, q.ctypes.data, L.ctypes.data))
    robot, bodies, gos = checker.robot, checker.bodies, checker.geom_model.geometryObjects
    # how often the spheres leave each pair to coal, at seeded random states within the limits
    lo_, hi_ = np.asarray(robot.lower, dtype=float), np.asarray(robot.upper, dtype=float)
    S = np.random.default_rng(0).uniform(lo_, hi_, (RATE_STATES, int(robot.dof)))
    rates = np.zeros(ns)
    model._ok(lib.mpn_pair_flag_rates(h, S.ctypes.data, len(S), int(robot.dof), rates.ctypes.data))
    base = hashlib.sha256(repr((status().path, HALF_CELL)).encode())
    for a in (sm.parents, sm.jplace, sm.jtype, sm.jaxis, sm.jq):
        base.update(np.ascontiguousarray(a).tobytes())
    rows, keys = [], []
    for i in range(ns):
        pid = nw + i
        a, b = int(g1[pid]), int(g2[pid])
        if q[i, 0] == -1 or rates[i] < MIN_RATE or bodies[a].kind != "robot" or bodies[b].kind != "robot":
            continue
        hulls = [_hull_of(gos[g].geometry, coal, convex_hull) for g in (a, b)]
        if hulls[0] is None or hulls[1] is None:
            continue
        qi, Li, sw = q[i], L[i], (0, -1, 0.0, b"")
        if qi[0] == -2:  # more than two joints: one side swept about its own joint, if that leaves two
            for side, g in ((2, b), (1, a)):
                other = gos[a if side == 2 else b]
                if _moving_joints(sm, int(other.parentJoint), int(sm.parents[int(gos[g].parentJoint)])) > 2:
                    continue  # (the library's answer below; this only spares building the hull)
                found = _swept(model, sm, gos[g], hulls[side - 1])
                if found is None:
                    continue
                qs, Ls = np.zeros(2, dtype=np.int64), np.zeros(2)
                model._ok(lib.mpn_swept_joints(h, i, side, found[0], qs.ctypes.data, Ls.ctypes.data))
                if qs[0] >= 0:
                    qi, Li, sw = qs, Ls, (side, *found)
                    break
            if sw[0] == 0:
                continue
        joints = [int(x) for x in qi if x >= 0]
        grid = _grid(robot, joints, [float(x) for x in Li[: len(joints)]])
        if grid is None:
            continue
        key = base.copy()
        for g, hull in zip((a, b), hulls, strict=True):
            key.update(_hull_digest(hull))
            key.update(repr((int(gos[g].parentJoint), gos[g].placement.homogeneous.tolist())).encode())
        key.update(repr((dreq[pid].tolist(), ireq[pid].tolist(), joints, grid, sw[0], sw[2], SWEEP_STEPS)).encode())
        key.update(sw[3])
        k = key.hexdigest()[:40]
        cells = _TABLES.get(k)
        filled = cells is not None
        if cells is None:
            cells = _load(k, math.prod(grid[2]))
            filled = cells is not None
            if cells is not None:
                cells.flags.writeable = False
            if cells is None:
                cells = np.zeros(math.prod(grid[2]), dtype=np.uint8)
        lo, w, n, per = grid
        pad = 2 - len(joints)
        rows.append((i, joints + [-1] * pad, lo + [0.0] * pad, w + [1.0] * pad, n + [1] * pad, per + [0] * pad,
                     cells.ctypes.data, [sw[0], sw[1]], sw[2]))
        keys.append((k, cells, filled))
    if not rows:
        return 0
    c, f, i64 = model._c, np.float64, np.int64
    sp, qi, lo, w, n, per, buf, sws, sag = (list(x) for x in zip(*rows, strict=True))
    model._ok(lib.mpn_model_set_pair_tables(
        h, len(rows), int(robot.dof), c(np.array(sp), i64), c(np.array(qi), i64), c(np.array(lo), f),
        c(np.array(w), f), c(np.array(n), i64), c(np.array(per, dtype=np.uint8), np.uint8), c(np.array(buf), i64),
        c(np.array(sws), i64), c(np.array(sag), f)))
    model.table_sp = [int(r[0]) for r in rows]
    model.table_swept = [int(r[7][0]) for r in rows]
    for t, (k, cells, filled) in enumerate(keys):
        model._keep.append(cells)
        if filled:
            if k not in _TABLES:
                _remember(k, cells)
            continue
        model._ok(lib.mpn_pair_table_fill(h, t, cells.ctypes.data))
        cells.flags.writeable = False
        _remember(k, cells)
        _save(k, cells)
    return len(rows)


def _remember(k: str, cells: np.ndarray) -> None:
    if _kept_bytes[0] + cells.nbytes > MAX_KEPT_BYTES:
        _TABLES.clear()
        _kept_bytes[0] = 0
    _TABLES[k] = cells
    _kept_bytes[0] += cells.nbytes


def proofs(model: NativeModel, q: np.ndarray) -> np.ndarray:
    """Per table of ``model`` (its self pair: ``model.table_sp``), whether it proves the pair apart
    at configuration ``q`` (tests check each proof against coal)."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    out = np.zeros(len(model.table_sp), dtype=np.uint8)
    if len(out):
        model._ok(model._lib.mpn_pair_table_proves(model._h, q.ctypes.data, out.ctypes.data))
    return out.astype(bool)
