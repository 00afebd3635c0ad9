"""The compiled checker's pre-tests before coal's mesh query, on the Python side: which mesh a
scene body was built from (for its convex pieces), a mesh's collision-witness vertices, and
whether a world obstacle's pin geometry is the kernel's very solid (so that its exact signed
distance may decide a collision). See :class:`~manipplan.collision.native.models.NativeModel`."""

from __future__ import annotations

import numpy as np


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


_WITNESS: dict[int, tuple] = {}  # address of a coal mesh -> (the mesh, kept alive; its witness points)


def witness_points(go, convex_hull, convex_pieces) -> np.ndarray:  # noqa: ANN001
    """:func:`_witness_points` of ``go``, once per coal mesh (robot meshes are shared by every
    problem's geometry model; the mesh is kept alive with its entry, so the address stays its own)."""
    import coal

    g = go.geometry
    if not isinstance(g, coal.BVHModelBase):
        return np.zeros((0, 3))
    addr = int(g.id())
    hit = _WITNESS.get(addr)
    if hit is not None and hit[0].num_vertices == g.num_vertices and hit[0].num_tris == g.num_tris:
        return hit[1]  # type: ignore[no-any-return]
    pts = _witness_points(go, convex_hull, convex_pieces)
    if len(_WITNESS) >= 512:
        _WITNESS.clear()
    _WITNESS[addr] = (g, pts)
    return pts


def _witness_points(go, convex_hull, convex_pieces) -> np.ndarray:  # noqa: ANN001
    """(k, 3) vertices of ``go``'s mesh in its frame to try as collision witnesses: its hull's and
    its pieces' hulls' (outer vertices: the first to reach into an obstacle), at most WITNESS_MAX
    (evenly strided); empty for a geometry that is not a mesh qhull can hull."""
    import coal

    g = go.geometry
    if not isinstance(g, coal.BVHModelBase):
        return np.zeros((0, 3))
    try:
        hull = convex_hull(g)
    except ValueError:
        return np.zeros((0, 3))
    pts = [np.asarray(hull.points(), dtype=float).reshape(-1, 3)]
    pieces = convex_pieces(go)
    if pieces is not None:
        pts += pieces.hull_points()
    P = np.unique(np.concatenate(pts), axis=0)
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
