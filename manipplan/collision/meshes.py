"""Mesh loading for scene obstacles (trimesh), cached by path and scale, and on disk by the file's
content (:mod:`manipplan._cache`): a scene with mesh obstacles does not import trimesh (~0.4 s)
once its meshes were read."""

from __future__ import annotations

from functools import cache

import numpy as np

from .._arrays import unique_sorted
from ..errors import SceneError


def cached_mesh_file(path: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, triangles) of a mesh file read before (same content), from the disk cache; only
    files that loaded with triangles and finite vertices are stored. None: not cached."""
    from .. import _cache

    hit = _cache.load_for_file("mesh", path, "V", "F")
    if hit is None or not len(hit["F"]):
        return None
    return np.asarray(hit["V"], dtype=float), np.asarray(hit["F"], dtype=np.int64)


@cache
def _load_file(path: str) -> tuple[np.ndarray, np.ndarray]:
    hit = cached_mesh_file(path)
    if hit is not None:
        return hit
    import trimesh

    try:
        # unprocessed first: trimesh's processing drops non-finite vertices and the triangles
        # using them without a word, which would plan around a mesh with holes
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise SceneError(f"cannot load mesh {path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SceneError(f"mesh {path} has no triangles")
    bad = int((~np.isfinite(np.asarray(mesh.vertices, dtype=float))).any(axis=1).sum())
    if bad:
        raise SceneError(f"mesh {path}: {bad} of its {len(mesh.vertices)} vertices are not finite numbers "
                         "(NaN or infinite); fix or re-export the file")
    mesh.process()  # merged duplicate vertices, as trimesh.load does by default
    V, F = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)
    if np.all(np.isfinite(V)):
        from .. import _cache

        _cache.save_for_file("mesh", path, V=V, F=F)
    return V, F


def mesh_arrays(shape) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - scene.model.Shape
    """(vertices (V,3) scaled, triangles (F,3)) of a mesh Shape (file or inline triangles)."""
    verts = getattr(shape, "mesh_vertices", None)
    tris = getattr(shape, "mesh_triangles", None)
    if verts is not None and tris is not None and len(verts):
        V, F = np.asarray(verts, dtype=float).reshape(-1, 3), np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    else:
        if not shape.mesh_path:
            raise SceneError("mesh shape has neither a file nor inline triangles")
        V, F = _load_file(str(shape.mesh_path))
    return V * np.asarray(shape.scale, dtype=float), F


_HULLS: dict[bytes, tuple[object, np.ndarray | None, np.ndarray | None]] = {}  # vertex digest -> (hull, points, triangles)
_HULLS_MAX = 512  # meshes kept (robot links and scene meshes); the oldest is dropped beyond


def _mesh_digest(V: np.ndarray) -> bytes:
    """A digest of a mesh's vertices ``V`` (its convex hull depends on nothing else)."""
    import hashlib

    return hashlib.blake2b(np.ascontiguousarray(V, dtype=float).tobytes(), digest_size=20).digest()


def spans_space(P: np.ndarray) -> bool:
    """True when the points (n, 3) are not (nearly) flat: their RMS spread across their thinnest
    direction exceeds ``FLAT_RATIO`` of the larger of their spread along the widest and their
    largest coordinate. qhull (through coal's ``convexHull``) crashes the process on points flatter
    than ~3e-8 of that instead of raising (measured: a 2 m plate 5e-8 m thick), so nothing
    flatter reaches it: such a mesh keeps no hull and is tested on its triangles (exact)."""
    P = np.asarray(P, dtype=float).reshape(-1, 3)
    if len(P) < 4 or not np.all(np.isfinite(P)):
        return False
    X = P - P.mean(axis=0)
    # RMS spreads from the covariance's eigenvalues (ascending): at FLAT_RATIO (1e-6, eigenvalue
    # ratio 1e-12) their round-off (~1e-16 of the largest) is far below what is decided
    lam = np.linalg.eigvalsh(X.T @ X / len(P))
    s = np.sqrt(np.maximum(lam, 0.0))
    scale = max(float(s[-1]), float(np.abs(P).max()))
    return bool(scale > 0.0 and s[0] > FLAT_RATIO * scale)


FLAT_RATIO = 1e-6  # spans_space: ~30 times the flatness at which qhull crashed


def convex_hull(geometry):  # noqa: ANN001, ANN201 - coal geometry in, coal geometry out
    """The convex hull of a coal triangle mesh (``BVHModelBase``): the ``coal.Convex`` the mesh
    holds (its ``convex``, which the compiled checker reaches through the mesh), built once per
    mesh (cached by a digest of its vertices: Pinocchio hands out a new Python wrapper of the same
    coal mesh on every access, and every problem's geometry model copies the robot's, so neither
    object identity would find it); any other geometry is returned as it is. A mesh of at least
    ``HULL_CACHE_MIN_VERTICES`` vertices gets its hull from the compiled library
    (``mpn_mesh_set_hull``: qhull's, its points and triangles stored in the cache folder,
    ``hulls/``, and later rebuilt from them without qhull); a smaller one (or any without the
    library) from coal's ``buildConvexHull``.

    Not ``buildConvexRepresentation``: that wraps *every* mesh vertex in a Convex, and coal's
    hill-climbing support function then stops at interior vertices, so GJK over-estimates the
    distance (measured: 25.7 mm for a Robotiq finger tip touching a cylinder). Raises
    ``ValueError`` for a mesh qhull cannot hull (flat or degenerate)."""
    import coal

    if not isinstance(geometry, coal.BVHModelBase):
        return geometry
    V = np.asarray(geometry.vertices(), dtype=float)
    key = _mesh_digest(V)
    hit = _HULLS.get(key)
    if hit is not None:
        hull, P, T = hit
        if geometry.convex is None and P is not None:  # another mesh object with these vertices
            _set_mesh_hull(geometry, P, T)
        return hull if geometry.convex is None else geometry.convex
    if not spans_space(V):
        raise ValueError("no convex hull for this mesh: its vertices are flat")
    P = T = None
    made = _library_mesh_hull(geometry, V, key) if len(V) >= HULL_CACHE_MIN_VERTICES else None
    if made is not None:
        P, T = made
    else:
        try:
            geometry.buildConvexHull(False, "Qt")  # returns whether every vertex is on the hull
        except Exception as exc:  # noqa: BLE001 - qhull's errors for flat or degenerate meshes
            raise ValueError(f"no convex hull for this mesh: {exc}") from exc
    hull = geometry.convex
    if hull is None:
        raise ValueError("no convex hull for this mesh")
    if len(_HULLS) >= _HULLS_MAX:
        del _HULLS[next(iter(_HULLS))]
    _HULLS[key] = (hull, P, T)
    return hull


def _library_mesh_hull(geometry, V: np.ndarray, key: bytes) -> tuple[np.ndarray, np.ndarray] | None:  # noqa: ANN001
    """The mesh's hull made by the compiled library and set as its ``convex``: from the cache
    entry of its vertices (checked: the hull's points span the vertices' bounding box), else by
    qhull there (then stored). Its (points, triangles), or None without the library (or when it
    refuses: coal's Python API is tried then)."""
    from .. import _cache
    from .native import library

    lib = library()
    if lib is None:
        return None
    k = _cache.key("hulls", key)
    hit = _cache.load_arrays("hulls", k)
    if hit is not None and "P" in hit and "T" in hit:
        P = np.ascontiguousarray(hit["P"], dtype=np.float64).reshape(-1, 3)
        T = np.ascontiguousarray(hit["T"], dtype=np.int64).reshape(-1, 3)
        if len(P) >= 4 and len(T) >= 4 and np.array_equal(P.min(axis=0), V.min(axis=0)) \
                and np.array_equal(P.max(axis=0), V.max(axis=0)) and _set_mesh_hull(geometry, P, T):
            return P, T
    addr = int(geometry.id())
    if lib.mpn_mesh_set_hull(addr, 0, None, 0, None) != 0:
        return None
    made = _read_hull(lambda n, P, T: lib.mpn_mesh_hull_arrays(addr, n, P, T))
    if made is not None:
        _cache.save_arrays("hulls", k, P=made[0], T=made[1])
    return made


def _read_hull(arrays) -> tuple[np.ndarray, np.ndarray] | None:  # noqa: ANN001
    """(points (n, 3), triangles (m, 3)) of a hull the library holds: ``arrays(n, P, T)`` is its
    ``mpn_hull_arrays``-like call (sizes into n; with P and T, the arrays); None if it fails."""
    n = np.zeros(2, dtype=np.int64)
    if arrays(n.ctypes.data, None, None) != 0:
        return None
    P, T = np.zeros((int(n[0]), 3)), np.zeros((int(n[1]), 3), dtype=np.int64)
    if arrays(n.ctypes.data, P.ctypes.data, T.ctypes.data) != 0:
        return None
    return P, T


# a mesh with fewer vertices is hulled by coal's buildConvexHull at every start-up: measured, qhull
# takes 0.4-1.7 ms up to 1,200 vertices (reading a cache entry ~0.7-1 ms), 10-32 ms at 20,000
# (the MBM UR5's Robotiq meshes)
HULL_CACHE_MIN_VERTICES = 2000


def _set_mesh_hull(geometry, P: np.ndarray, T: np.ndarray | None) -> bool:  # noqa: ANN001
    """Give the mesh the hull of points P and triangles T (made by the library before); False
    when the library refuses (or is absent)."""
    from .native import library

    lib = library()
    if lib is None or T is None:
        return False
    P = np.ascontiguousarray(P, dtype=np.float64)
    T = np.ascontiguousarray(T, dtype=np.int64)
    return bool(lib.mpn_mesh_set_hull(int(geometry.id()), len(P), P.ctypes.data, len(T), T.ctypes.data) == 0)


PIECE_DEPTH = 3  # a mesh's convex pieces: 2**PIECE_DEPTH of them
PIECE_MIN_TRIS = 200  # meshes with fewer triangles get none (their BVH test is cheap already)
_PIECES: dict[tuple, ConvexPieces | None] = {}  # (file digest, scale, sizes) or (mesh digest,) -> pieces


class LibraryHulls:
    """Convex hulls made and owned by the compiled library (``mpn_hulls_new``), freed with this
    object: hull k of the points ``hull_points[k]``, qhull's hull ("Qt"), or, with
    ``triangles[k]`` (indices into those points: a hull the library made before, e.g. read back
    from the cache), rebuilt without qhull (~25 us against ~0.2 ms for a point-cloud BVH and a
    qhull run through coal's Python API). ``addrs[k]``: hull k's address (a coal geometry for the
    library's models, ``mpn_model_add_geoms`` with ``from_mesh`` 0); ``points[k]`` /
    ``triangles[k]``: its vertices and triangles (what the cache stores). Raises
    ``NativeUnavailable`` without the library, ``ValueError`` for points qhull cannot hull (flat or
    degenerate) or malformed triangles."""

    def __init__(self, hull_points: list[np.ndarray], triangles: list[np.ndarray] | None = None) -> None:
        import weakref

        from .native import NativeUnavailable, library, status

        lib = library()
        if lib is None:
            raise NativeUnavailable(status().reason)
        pts = [np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 3) for p in hull_points]
        if any(len(p) < 4 or not np.all(np.isfinite(p)) for p in pts):
            raise ValueError("a hull of fewer than 4 points")  # (qhull would crash on none)
        if triangles is None and not all(spans_space(p) for p in pts):
            raise ValueError("no convex hull of flat points")
        tris = [np.ascontiguousarray(t, dtype=np.int64).reshape(-1, 3) for t in triangles] if triangles is not None \
            else [np.zeros((0, 3), dtype=np.int64)] * len(pts)
        if len(tris) != len(pts):
            raise ValueError(f"{len(pts)} hulls, {len(tris)} triangle lists")
        k = len(pts)
        p0 = np.r_[0, np.cumsum([len(p) for p in pts])].astype(np.int64)
        t0 = np.r_[0, np.cumsum([len(t) for t in tris])].astype(np.int64)
        P = np.ascontiguousarray(np.concatenate(pts)) if k else np.zeros((1, 3))
        T = np.ascontiguousarray(np.concatenate(tris)) if k and t0[-1] else np.zeros((1, 3), dtype=np.int64)
        addrs = np.zeros(max(k, 1), dtype=np.int64)
        h = lib.mpn_hulls_new(k, p0.ctypes.data, P.ctypes.data, t0.ctypes.data, T.ctypes.data, addrs.ctypes.data)
        if not h:
            raise ValueError(f"no convex hull: {lib.mpn_last_error().decode(errors='replace')}")
        weakref.finalize(self, lib.mpn_hulls_free, h)
        self.addrs = [int(a) for a in addrs[:k]]
        if triangles is not None:
            self.points, self.triangles = pts, tris
        else:  # qhull's hulls: read them back
            self.points, self.triangles = [], []
            for i in range(k):
                made = _read_hull(lambda n, P, T, i=i: lib.mpn_hull_arrays(h, i, n, P, T))
                if made is None:
                    raise ValueError(f"no convex hull: {lib.mpn_last_error().decode(errors='replace')}")
                self.points.append(made[0])
                self.triangles.append(made[1])


class ConvexPieces(LibraryHulls):
    """Convex pieces of a triangle mesh that hold all its triangles between them: the triangles
    split in halves by their centroids' median along the longest extent, ``PIECE_DEPTH`` times,
    and each part's convex hull (of its triangles' vertices). Tighter than the mesh's one hull
    (measured on the MBM UR5: of the states where base_link's and upper_arm_link's hulls overlap
    but the meshes do not, 94 % have every pair of pieces apart; forearm/wrist_2: 98 %), so a
    hull pre-test that fails can still prove the meshes apart without their BVH traversal.

    The hulls are :class:`LibraryHulls` (the compiled library's); ``centres`` (k, 3), ``radii``
    (k,): each piece's bounding sphere, in the mesh's frame."""

    def __init__(self, hull_points: list[np.ndarray], triangles: list[np.ndarray] | None = None) -> None:
        super().__init__(hull_points, triangles)
        counts = np.array([len(V) for V in self.points])
        if not len(counts):
            self.centres, self.radii = np.zeros((0, 3)), np.zeros(0)
            return
        P = np.concatenate(self.points)
        starts = np.r_[0, np.cumsum(counts)[:-1]]
        C = 0.5 * (np.minimum.reduceat(P, starts, axis=0) + np.maximum.reduceat(P, starts, axis=0))
        d = np.linalg.norm(P - np.repeat(C, counts, axis=0), axis=1)
        self.centres = C
        self.radii = np.maximum.reduceat(d, starts) * (1.0 + 1e-9) + 1e-9

    def hull_points(self) -> list[np.ndarray]:
        return list(self.points)


def _split_halves(C: np.ndarray, idx: np.ndarray, depth: int) -> list[np.ndarray]:
    if depth == 0 or len(idx) < 2:
        return [idx]
    P = C[idx]
    ax = int(np.argmax(P.max(axis=0) - P.min(axis=0)))
    o = idx[np.argsort(P[:, ax], kind="stable")]
    h = len(o) // 2
    return _split_halves(C, o[:h], depth - 1) + _split_halves(C, o[h:], depth - 1)


def piece_points(V: np.ndarray, F: np.ndarray, depth: int = PIECE_DEPTH) -> list[np.ndarray]:
    """The vertex sets of a mesh's pieces (see :class:`ConvexPieces`): every triangle's three
    vertices are in one of them."""
    C = V[F].mean(axis=1)
    return [V[unique_sorted(F[grp])] for grp in _split_halves(C, np.arange(len(F)), depth)]


def _loader_versions() -> tuple[str, str]:
    import coal
    import pinocchio as pin

    return str(getattr(pin, "__version__", "?")), str(getattr(coal, "__version__", "?"))


def _pieces_from_entry(hit: dict[str, np.ndarray], g) -> ConvexPieces | None:  # noqa: ANN001
    """The pieces of a disk entry (their hulls' points ``P`` split by the counts ``n``, with their
    triangles ``T`` split by ``m`` when the entry has them), or None for an entry that is not this
    mesh's (corrupt, or their points' bounding box is not the mesh's: computed again)."""
    P = np.asarray(hit["P"], dtype=float).reshape(-1, 3)
    n = np.asarray(hit["n"], dtype=np.int64)
    if n.min() < 4 or int(n.sum()) != len(P) or not np.all(np.isfinite(P)):
        return None
    box = g.aabb_local
    if not np.all(np.asarray(box.min_) <= np.asarray(box.max_)):  # not computed for pin's meshes
        g.computeLocalAABB()  # coal's, over the mesh's vertices (no array of them in Python)
        box = g.aabb_local
    lo, hi = np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)
    if not (np.allclose(P.min(axis=0), lo, rtol=0.0, atol=1e-12) and np.allclose(P.max(axis=0), hi, rtol=0.0, atol=1e-12)):
        return None
    tris = None
    if "T" in hit and "m" in hit:
        T = np.asarray(hit["T"], dtype=np.int64).reshape(-1, 3)
        m = np.asarray(hit["m"], dtype=np.int64)
        if len(m) == len(n) and int(m.sum()) == len(T) and m.min() >= 4:
            tris = np.split(T, np.cumsum(m)[:-1])
    try:
        return ConvexPieces(np.split(P, np.cumsum(n)[:-1]), tris)
    except ValueError:
        return None


def convex_pieces(go, arrays: tuple[np.ndarray, np.ndarray] | None = None) -> ConvexPieces | None:  # noqa: ANN001
    """The convex pieces of ``go``'s triangle mesh (:class:`ConvexPieces`), or None (not a mesh,
    fewer than ``PIECE_MIN_TRIS`` triangles, a piece qhull cannot hull, or no compiled library).
    Cached per process and on disk (the pieces' hull vertices and triangles, keyed by the mesh
    file's content, scale, size and pin's and coal's versions; an entry whose points do not span
    the mesh's bounding box is recomputed; an entry without triangles is hulled again). A mesh
    without a file (a scene's) is keyed by its vertices and triangles: ``arrays``, the (V, F) it
    was built from (``mesh_arrays`` of its shape; used when V is the mesh's vertices and F has
    as many triangles), else read from the mesh (~2 us a triangle)."""
    import coal

    from .. import _cache

    g = go.geometry
    if not isinstance(g, coal.BVHModelBase) or g.num_tris < PIECE_MIN_TRIS:
        return None
    path = getattr(go, "meshPath", "")
    digest = _cache.file_digest(path) if path else None
    mem = (digest, tuple(np.asarray(go.meshScale)), int(g.num_vertices), int(g.num_tris)) if digest else None
    if mem is not None and mem in _PIECES:
        return _PIECES[mem]
    disk = None
    if mem is not None:
        # the file as pin's loader reads it (its versions: a new loader may read the file otherwise)
        disk = _cache.key("pieces", *mem, PIECE_DEPTH, _loader_versions())
        hit = _cache.load_arrays("pieces", disk)
        if hit is not None and "P" in hit and "n" in hit:
            if not len(hit["n"]):  # stored: this mesh has no pieces
                _PIECES[mem] = None
                return None
            pieces = _pieces_from_entry(hit, g)
            if pieces is not None:
                if "T" not in hit:  # an entry of hull points only: stored again with the triangles
                    _save_pieces(disk, pieces)
                _PIECES[mem] = pieces
                return pieces
    V = np.asarray(g.vertices(), dtype=float)
    if arrays is not None and len(arrays[1]) == g.num_tris and np.array_equal(np.asarray(arrays[0], dtype=float), V):
        F = np.ascontiguousarray(arrays[1], dtype=np.int64)
    else:
        F = np.empty((g.num_tris, 3), dtype=np.int64)
        for i in range(g.num_tris):
            t = g.tri_indices(i)
            F[i] = (t[0], t[1], t[2])
    if mem is None:
        import hashlib

        h = hashlib.blake2b(V.tobytes(), digest_size=20)
        h.update(F.tobytes())
        mem = (h.hexdigest(),)
        if mem in _PIECES:
            return _PIECES[mem]
    from .native import NativeUnavailable

    try:
        pieces: ConvexPieces | None = ConvexPieces(piece_points(V, F))
    except NativeUnavailable:  # no library: nothing would use the pieces
        return None
    except ValueError:  # a flat or degenerate piece: the mesh is tested with its one hull
        pieces = None
    if len(_PIECES) >= _HULLS_MAX:
        del _PIECES[next(iter(_PIECES))]
    _PIECES[mem] = pieces
    if disk is not None:
        _save_pieces(disk, pieces)
    return pieces


def _save_pieces(k: str, pieces: ConvexPieces | None) -> None:
    """The disk entry ``k`` of a mesh's pieces (none: an entry saying so)."""
    from .. import _cache

    pts = pieces.points if pieces is not None else []
    tris = pieces.triangles if pieces is not None else []
    _cache.save_arrays("pieces", k, P=np.concatenate(pts) if pts else np.zeros((0, 3)),
                       n=np.array([len(p) for p in pts], dtype=np.int64),
                       T=np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64),
                       m=np.array([len(t) for t in tris], dtype=np.int64))
