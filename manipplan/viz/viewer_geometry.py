"""Geometry of the HTML viewer: the robot's and the scene's shapes as three.js-ready entries
(primitives, or base64 float32 meshes decimated to a triangle budget), poses as position +
quaternion (xyzw), and world bounding boxes. Rotations through pinocchio and scipy."""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation


def b64(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def mesh_entry(V: np.ndarray, F: np.ndarray) -> dict[str, Any]:
    V = np.asarray(V, dtype=float).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    idx = "<u2" if len(V) < 65536 else "<u4"
    return {"kind": "mesh", "v": b64(V, "<f4"), "f": b64(F, idx), "index": "u16" if idx == "<u2" else "u32",
            "ntris": int(len(F))}


def decimate(V: np.ndarray, F: np.ndarray, max_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a triangle mesh to at most ``max_triangles`` by vertex clustering.

    Vertices are snapped to a grid (coarser until the budget holds), each cell's vertices merge
    into their mean, and triangles that collapse or repeat are dropped. Crude but robust and
    dependency-free; good enough for a viewer (the checker keeps the full mesh).
    """
    V = np.asarray(V, dtype=float).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) <= max_triangles or len(V) == 0:
        return V, F
    lo = V.min(axis=0)
    ext = float(np.max(V.max(axis=0) - lo)) or 1.0
    best = None
    for cells in (512, 384, 256, 192, 128, 96, 64, 48, 32, 24, 16, 12, 8, 6, 4, 3, 2):
        h = ext / cells
        key = np.floor((V - lo) / h).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = np.asarray(inv).reshape(-1)
        G = inv[F]
        keep = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])
        G = G[keep]
        if len(G):
            _, first = np.unique(np.sort(G, axis=1), axis=0, return_index=True)
            G = G[np.sort(first)]
        best = (inv, G)
        if len(G) <= max_triangles:
            break
    assert best is not None
    inv, G = best
    n = int(inv.max()) + 1
    Vn = np.zeros((n, 3))
    np.add.at(Vn, inv, V)
    Vn /= np.bincount(inv, minlength=n)[:, None]
    used = np.unique(G.reshape(-1))
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Vn[used], remap[G]


def coal_shape(geom: Any, gobj: Any) -> tuple[dict[str, Any] | None, tuple[np.ndarray, np.ndarray] | None]:
    """(primitive description, None) or (None, (V, F)) of a coal geometry, or (None, None)."""
    kind = type(geom).__name__
    if kind == "Box":
        return {"kind": "box", "size": (2.0 * np.asarray(geom.halfSide, dtype=float)).tolist()}, None
    if kind == "Sphere":
        return {"kind": "sphere", "radius": float(geom.radius)}, None
    if kind in ("Cylinder", "Capsule", "Cone"):
        return {"kind": kind.lower(), "radius": float(geom.radius), "length": 2.0 * float(geom.halfLength)}, None
    if kind == "Ellipsoid":
        return {"kind": "ellipsoid", "radii": np.asarray(geom.radii, dtype=float).tolist()}, None
    if hasattr(geom, "num_tris") and hasattr(geom, "vertices") and int(geom.num_tris) > 0:
        V = np.asarray(geom.vertices(), dtype=float).reshape(-1, 3)
        n = int(geom.num_tris)
        F = np.empty((n, 3), dtype=np.int64)
        for i in range(n):
            tr = geom.tri_indices(i)
            F[i] = (tr[0], tr[1], tr[2])
        return None, (V, F)
    if hasattr(geom, "points"):  # ConvexBase
        try:
            import trimesh

            hull = trimesh.convex.convex_hull(np.asarray(geom.points(), dtype=float).reshape(-1, 3))
            return None, (np.asarray(hull.vertices), np.asarray(hull.faces))
        except Exception:  # noqa: BLE001 - fall through to the mesh file
            pass
    mesh_path = str(getattr(gobj, "meshPath", "") or "")
    if mesh_path and Path(mesh_path).is_file():
        try:
            import trimesh

            m: Any = trimesh.load(mesh_path, force="mesh")
            scale = np.asarray(getattr(gobj, "meshScale", (1.0, 1.0, 1.0)), dtype=float)
            return None, (np.asarray(m.vertices) * scale, np.asarray(m.faces))
        except Exception:  # noqa: BLE001
            pass
    return None, None


def scene_shape(shape: Any) -> tuple[dict[str, Any] | None, tuple[np.ndarray, np.ndarray] | None]:
    """A :class:`manipplan.scene.model.Shape` as a primitive description or a mesh."""
    if shape.kind == "box":
        return {"kind": "box", "size": [float(v) for v in shape.size]}, None
    if shape.kind == "sphere":
        return {"kind": "sphere", "radius": float(shape.radius)}, None
    if shape.kind in ("cylinder", "capsule"):
        return {"kind": shape.kind, "radius": float(shape.radius), "length": float(shape.length)}, None
    from ..collision.meshes import mesh_arrays

    return None, mesh_arrays(shape)


def budgeted(meshes: list[tuple[int, np.ndarray, np.ndarray]], budget: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Decimate meshes (index, V, F) so that their triangles add up to about ``budget``."""
    total = sum(len(F) for _, _, F in meshes)
    res = {}
    for i, V, F in meshes:
        if total > budget:
            share = max(200, int(budget * len(F) / total))
            V, F = decimate(V, F, share)
        res[i] = (V, F)
    return res


def xyzquat(M: Any) -> np.ndarray:
    import pinocchio as pin

    return np.asarray(pin.SE3ToXYZQUAT(M), dtype=float)


def pose7(pose: Any) -> list[float]:
    return [*map(float, pose.position), *map(float, pose.quat_xyzw)]


def local_box(shape: dict[str, Any] | None, mesh: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lo, hi) of a shape in its own frame."""
    if mesh is not None:
        V = np.asarray(mesh[0], dtype=float).reshape(-1, 3)
        return (V.min(axis=0), V.max(axis=0)) if len(V) else (np.zeros(3), np.zeros(3))
    assert shape is not None
    k = shape["kind"]
    if k == "box":
        h = 0.5 * np.asarray(shape["size"], dtype=float)
    elif k == "sphere":
        h = np.full(3, float(shape["radius"]))
    elif k == "ellipsoid":
        h = np.asarray(shape["radii"], dtype=float)
    else:
        r, half = float(shape["radius"]), 0.5 * float(shape["length"])
        h = np.array([r, r, half + (r if k == "capsule" else 0.0)])
    return -h, h


def corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def world_box(corners: np.ndarray, X7: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of local ``corners`` (8, 3) under poses ``X7`` (M, 7) (position, quaternion xyzw)."""
    X7 = np.atleast_2d(X7)
    P = np.einsum("mij,cj->mci", Rotation.from_quat(X7[:, 3:]).as_matrix(), corners) + X7[:, None, :3]
    P = P.reshape(-1, 3)
    return P.min(axis=0), P.max(axis=0)
