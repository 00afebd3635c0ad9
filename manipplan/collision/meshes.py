"""Mesh loading for scene obstacles (trimesh), cached by path and scale, and on disk by the file's
content (:mod:`manipplan._cache`): a scene with mesh obstacles does not import trimesh (~0.4 s)
once its meshes were read."""

from __future__ import annotations

from functools import cache

import numpy as np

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
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        raise SceneError(f"cannot load mesh {path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SceneError(f"mesh {path} has no triangles")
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


_HULLS: dict[bytes, object] = {}  # digest of a mesh's vertices -> its convex hull
_HULLS_MAX = 512  # meshes kept (robot links and scene meshes); the oldest is dropped beyond


def _mesh_digest(geometry) -> bytes:  # noqa: ANN001 - coal BVHModelBase
    """A digest of the mesh's vertices (its convex hull depends on nothing else)."""
    import hashlib

    return hashlib.blake2b(np.ascontiguousarray(geometry.vertices(), dtype=float).tobytes(),
                           digest_size=20).digest()


def convex_hull(geometry):  # noqa: ANN001, ANN201 - coal geometry in, coal geometry out
    """The convex hull of a coal triangle mesh (``BVHModelBase``) as a ``coal.Convex`` holding only
    the hull's vertices, built once per mesh (cached by a digest of its vertices:
    Pinocchio hands out a new Python wrapper of the same coal mesh on every access, and every
    problem's geometry model copies the robot's, so neither object identity would find it); any
    other geometry is returned as it is.

    Not ``buildConvexRepresentation``: that wraps *every* mesh vertex in a Convex, and coal's
    hill-climbing support function then stops at interior vertices, so GJK over-estimates the
    distance (measured: 25.7 mm for a Robotiq finger tip touching a cylinder). Raises
    ``ValueError`` for a mesh qhull cannot hull (flat or degenerate)."""
    import coal

    if not isinstance(geometry, coal.BVHModelBase):
        return geometry
    key = _mesh_digest(geometry)
    hull = _HULLS.get(key)
    if hull is not None:
        return hull
    try:
        geometry.buildConvexHull(False, "Qt")  # returns whether every vertex is on the hull
    except Exception as exc:  # noqa: BLE001 - qhull's errors for flat or degenerate meshes
        raise ValueError(f"no convex hull for this mesh: {exc}") from exc
    hull = geometry.convex
    if hull is None:
        raise ValueError("no convex hull for this mesh")
    if len(_HULLS) >= _HULLS_MAX:
        del _HULLS[next(iter(_HULLS))]
    _HULLS[key] = hull
    return hull
