"""Covering balls of one collision body: a few balls whose union contains the body (the sphere
broadphase's conservative model, :mod:`manipplan.collision.broadphase`).

A mesh is covered by balls each containing whole triangles (a ball holding a triangle's three
vertices holds the triangle); a primitive gets one enclosing ball. Robot meshes' balls are cached
per process and on disk (:mod:`manipplan._cache`, keyed by the mesh file's content).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .meshes import mesh_arrays

if TYPE_CHECKING:
    from ..robot import Robot
    from ..scene.model import Scene
    from .base import Body

# ball fitting: roughly one ball per this many metres of mesh extent
_BALL_SPACING = 0.035
_MAX_BALLS = 24
_BALL_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def cover_triangles(
    V: np.ndarray, F: np.ndarray, k: int, seed: int = 0, max_edge: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Centres (k', 3) and radii (k',) of balls whose union contains every triangle of (V, F).

    Triangles are clustered by centroid (k-means, farthest-point initialisation); each ball is
    centred on its triangles' bounding-box centre and reaches their farthest vertex.
    """
    V = np.asarray(V, dtype=float)
    F = np.asarray(F, dtype=np.int64)
    if max_edge is not None:
        # split long triangles (same surface) so that each fits a small ball
        from trimesh.remesh import subdivide_to_size

        V, F = subdivide_to_size(V, F, max_edge=max_edge, max_iter=20)
    tri = V[F]  # (T, 3, 3)
    cen = tri.mean(axis=1)
    k = max(1, min(k, len(F)))
    rng = np.random.default_rng(seed)
    # farthest-point init
    idx = [int(rng.integers(len(cen)))]
    d = np.linalg.norm(cen - cen[idx[0]], axis=1)
    for _ in range(k - 1):
        idx.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(cen - cen[idx[-1]], axis=1))
    C = cen[idx].copy()
    for _ in range(25):
        lab = np.argmin(((cen[:, None, :] - C[None]) ** 2).sum(-1), axis=1)
        newC = np.array([cen[lab == i].mean(axis=0) if np.any(lab == i) else C[i] for i in range(k)])
        if np.allclose(newC, C):
            break
        C = newC
    lab = np.argmin(((cen[:, None, :] - C[None]) ** 2).sum(-1), axis=1)
    centres, radii = [], []
    for i in range(k):
        pts = tri[lab == i].reshape(-1, 3)
        if len(pts) == 0:
            continue
        c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        centres.append(c)
        radii.append(float(np.linalg.norm(pts - c, axis=1).max()))
    return np.array(centres), np.array(radii)


def _coal_mesh(g) -> tuple[np.ndarray, np.ndarray] | None:  # noqa: ANN001
    import coal

    if not isinstance(g, coal.BVHModelBase):
        return None
    V = np.asarray(g.vertices(), dtype=float)
    F = np.empty((g.num_tris, 3), dtype=np.int64)
    for i in range(g.num_tris):
        t = g.tri_indices(i)
        F[i] = (t[0], t[1], t[2])
    return V, F


def _enclosing_ball(g) -> tuple[np.ndarray, float]:  # noqa: ANN001
    """Centre (local) and radius of a ball containing a coal primitive (as a solid)."""
    import coal

    if isinstance(g, coal.Box):
        return np.zeros(3), float(np.linalg.norm(g.halfSide))
    if isinstance(g, coal.Sphere):
        return np.zeros(3), float(g.radius)
    if isinstance(g, coal.Cylinder):
        return np.zeros(3), float(math.hypot(g.radius, g.halfLength))
    if isinstance(g, coal.Capsule):
        return np.zeros(3), float(g.halfLength + g.radius)
    if isinstance(g, coal.Cone):
        return np.zeros(3), float(math.hypot(g.radius, g.halfLength))
    # anything else: its local AABB
    g.computeLocalAABB()
    aabb = g.aabb_local
    lo, hi = np.asarray(aabb.min_), np.asarray(aabb.max_)
    return 0.5 * (lo + hi), float(np.linalg.norm(0.5 * (hi - lo)))


def _disk_key(go) -> str | None:  # noqa: ANN001 - pin.GeometryObject
    """The on-disk cache key of a robot mesh's balls (None: no mesh file to key it by)."""
    from .. import _cache

    mesh_path = getattr(go, "meshPath", "")
    digest = _cache.file_digest(mesh_path) if mesh_path else None
    if digest is None:
        return None
    return _cache.key("balls", digest, tuple(np.asarray(go.meshScale)), _BALL_SPACING, _MAX_BALLS,
                      getattr(go.geometry, "num_tris", 0))


def _fit_balls(go, body: Body, scene: Scene) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Covering balls of one body, computed: its mesh's triangles, or one enclosing ball."""
    mesh = _coal_mesh(go.geometry)
    if mesh is None and body.kind == "attached":
        att = next(a for a in scene.attached if a.name == body.name)
        mesh = mesh_arrays(att.shape) if att.shape.kind == "mesh" else None
    if mesh is not None and len(mesh[1]):
        V, F = mesh
        ext = float(np.ptp(V, axis=0).max()) if len(V) else 0.0
        k = int(np.clip(round(ext / _BALL_SPACING), 1, _MAX_BALLS))
        return _cover_cached(V, F, k)
    c, r = _enclosing_ball(go.geometry)
    return c[None], np.array([r])


def _cover_cached(V: np.ndarray, F: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`cover_triangles` of a mesh, on disk keyed by its vertices and triangles (an attached
    mesh object's balls, which have no robot file to key them by, are computed once)."""
    import hashlib

    from .. import _cache

    h = hashlib.blake2b(np.ascontiguousarray(V, dtype=float).tobytes(), digest_size=20)
    h.update(np.ascontiguousarray(F, dtype=np.int64).tobytes())
    disk = _cache.key("balls-mesh", h.digest(), k, _BALL_SPACING, _MAX_BALLS)
    hit = _cache.load_arrays("balls", disk)
    if hit is not None and "C" in hit and "R" in hit:
        return hit["C"], hit["R"]
    C, R = cover_triangles(V, F, k, max_edge=_BALL_SPACING)
    _cache.save_arrays("balls", disk, C=np.asarray(C, dtype=float), R=np.asarray(R, dtype=float))
    return C, R


def body_balls(robot: Robot, scene: Scene, body: Body, go) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Covering balls (centres (k, 3), radii (k,)) of one body in its geometry frame ``go``
    (a ``pin.GeometryObject``); robot meshes' balls cached per robot file and on disk."""
    if body.kind != "robot":
        return _fit_balls(go, body, scene)
    key = (str(robot.urdf_path), go.name, getattr(go, "meshPath", ""), tuple(np.asarray(go.meshScale)))
    hit = _BALL_CACHE.get(key)
    if hit is not None:
        return hit
    from .. import _cache

    disk = _disk_key(go)
    if disk is not None:
        hit_d = _cache.load_arrays("balls", disk)
        if hit_d is not None and "C" in hit_d and "R" in hit_d:
            _BALL_CACHE[key] = (hit_d["C"], hit_d["R"])
            return _BALL_CACHE[key]
    C, R = _fit_balls(go, body, scene)
    _BALL_CACHE[key] = (C, R)
    if disk is not None:
        _cache.save_arrays("balls", disk, C=np.asarray(C, dtype=float), R=np.asarray(R, dtype=float))
    return C, R
