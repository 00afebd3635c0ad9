"""The compiled checker's pre-tests before coal's mesh query, on the Python side: which mesh a
scene body was built from (for its convex pieces), a mesh's collision-witness vertices, and
whether a world obstacle's pin geometry is the kernel's very solid (so that its exact signed
distance may decide a collision). See :class:`~manipplan.collision.native.models.NativeModel`."""

from __future__ import annotations

import numpy as np

from ..._arrays import unique_rows, unique_sorted


def scene_mesh_arrays(checker, k: int) -> tuple[np.ndarray, np.ndarray] | None:  # noqa: ANN001
    """(V, F) a scene body's mesh (world obstacle or attached object) geometry k was built from
    (``coal_backend.coal_geometry``), or None (a robot link, a primitive, no checker)."""
    if checker is None:
        return None
    from ..meshes import mesh_arrays

    body = checker.bodies[k]
    scene = checker.scene
    found = [o.shape for o in (*scene.obstacles, *scene.attached) if o.name == body.name] \
        if body.kind in ("world", "attached") else []
    if len(found) != 1 or found[0].kind != "mesh":
        return None
    try:
        return mesh_arrays(found[0])
    except Exception:  # noqa: BLE001 - an optional speed-up: the mesh's own triangles are read instead
        return None


WITNESS_MAX = 256  # witness vertices per mesh


_WITNESS: dict[int, tuple] = {}  # address of a robot's coal mesh -> (the mesh, kept alive; its witness points)


def witness_points(go, convex_hull, convex_pieces, arrays: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:  # noqa: ANN001
    """:func:`_witness_points` of ``go``; a robot's mesh (one with a file) once per coal mesh (robot
    meshes are shared by every problem's geometry model; the mesh is kept alive with its entry,
    so the address stays its own). ``arrays``: the (V, F) a scene mesh was built from."""
    import coal

    g = go.geometry
    if not isinstance(g, coal.BVHModelBase):
        return np.zeros((0, 3))
    if not getattr(go, "meshPath", ""):
        return _witness_points(go, convex_hull, convex_pieces, arrays)
    addr = int(g.id())
    hit = _WITNESS.get(addr)
    if hit is not None and hit[0].num_vertices == g.num_vertices and hit[0].num_tris == g.num_tris:
        return hit[1]  # type: ignore[no-any-return]
    pts = _witness_points(go, convex_hull, convex_pieces, arrays)
    if len(_WITNESS) >= 512:
        _WITNESS.clear()
    _WITNESS[addr] = (g, pts)
    return pts


def _witness_points(go, convex_hull, convex_pieces, arrays) -> np.ndarray:  # noqa: ANN001
    """(k, 3) vertices of ``go``'s mesh in its frame to try as collision witnesses: outer vertices
    (the first to reach into an obstacle) that some triangle uses (a vertex no triangle holds
    proves nothing): its pieces' hulls' (built from its triangles' vertices), else its hull's
    among its triangles' vertices; at most WITNESS_MAX (evenly strided); empty for a geometry
    that is not a mesh qhull can hull."""
    import coal

    g = go.geometry
    if not isinstance(g, coal.BVHModelBase):
        return np.zeros((0, 3))
    pieces = convex_pieces(go, arrays)
    if pieces is not None:
        P = unique_rows(np.concatenate(pieces.hull_points()))
    else:
        try:
            hull = np.asarray(convex_hull(g).points(), dtype=float).reshape(-1, 3)
        except ValueError:
            return np.zeros((0, 3))
        V = np.asarray(g.vertices(), dtype=float)
        if arrays is not None and len(arrays[1]) == g.num_tris and np.array_equal(np.asarray(arrays[0], dtype=float), V):
            F = np.asarray(arrays[1], dtype=np.int64)
        else:
            F = np.array([tuple(g.tri_indices(i)[j] for j in range(3)) for i in range(g.num_tris)],
                         dtype=np.int64).reshape(-1, 3)
        used = {tuple(v) for v in V[unique_sorted(F)]}
        P = unique_rows(np.array([p for p in hull if tuple(p) in used], dtype=float).reshape(-1, 3))
    if len(P) > WITNESS_MAX:
        P = P[np.linspace(0, len(P) - 1, WITNESS_MAX).round().astype(int)]
    return np.ascontiguousarray(P)


def same_solid(coal, go, otype: int, oinv: np.ndarray, oparam: np.ndarray) -> bool:  # noqa: ANN001
    """True iff pin's geometry ``go`` (a world obstacle) is the kernel's obstacle solid (type,
    size and pose; see sphere_model._obstacle_solids), so that the kernel's signed distance is
    the distance to the very solid coal tests."""
    g = go.geometry
    if otype == 0 and isinstance(g, coal.Box):
        want = np.asarray(g.halfSide, dtype=float)
    elif otype == 1 and isinstance(g, coal.Sphere):
        want = np.array([g.radius, 0.0, 0.0])
    elif otype == 2 and isinstance(g, coal.Cylinder):
        want = np.array([g.radius, g.halfLength, 0.0])
    elif otype == 3 and isinstance(g, coal.Capsule):
        want = np.array([g.radius, g.halfLength, 0.0])
    else:
        return False
    if not np.allclose(want, oparam[:3], rtol=1e-12, atol=1e-12):
        return False
    T = np.asarray(go.placement.homogeneous, dtype=float)
    return int(go.parentJoint) == 0 and bool(np.allclose(T @ oinv, np.eye(4), rtol=0.0, atol=1e-9))
