"""coal's distances of single checked pairs, for the certified check: exact (meshes) and on the
convex hulls (a mesh lies inside its hull, so GJK on the hulls, ~2 µs, bounds coal's mesh
distance, 10-400 µs, from below; the mesh distance is computed only where the hull bound is
near contact).

With the compiled library (:mod:`manipplan.collision.native`) both come from one library model
(:class:`~manipplan.collision.native.certifier.NativeCertifier`, which also runs the whole
certified search); without it, from pin's ``computeDistance`` on the geometry model and on a copy
of it whose meshes are replaced by their hulls (built on first use)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

_EXACT_TOL = 1e-5  # [m] subtracted from coal's distances (GJK tolerance, round-off)
_HULL_NEAR = 0.005  # [m] below this convex-hull distance, a mesh pair's exact distance is computed
CLEARANCE_EXACT_WITHIN = 0.02  # [m] clearance profile: exact (mesh) distances below this


_HULLS: dict[int, tuple[Any, Any]] = {}  # id() of a coal mesh -> (the mesh, kept alive; its hull or None)


def _hull_of(g: Any, coal: Any, convex_hull: Any) -> Any:  # noqa: ANN401
    """The convex hull of coal geometry ``g`` if it is a mesh qhull can hull, else None. Looked up
    by the mesh's address (the robot's meshes are shared by every problem's geometry model; the
    mesh is kept alive with its entry, so the address stays its own) before the vertex digest of
    ``meshes.convex_hull``."""
    if not isinstance(g, coal.BVHModelBase):
        return None
    addr = int(g.id())
    hit = _HULLS.get(addr)
    if hit is not None:
        return hit[1]
    try:
        h = convex_hull(g)
        if g.convex is None:
            # the hull came from another mesh object with the same vertices (e.g. a gripper's
            # mirrored fingers share a mesh file): this one holds none, which the compiled
            # distances reach through the mesh; build it here (the same hull)
            g.buildConvexHull(False, "Qt")
            h = g.convex if g.convex is not None else h
    except ValueError:  # degenerate mesh: kept itself (exact)
        h = None
    if len(_HULLS) >= 512:
        _HULLS.clear()
    _HULLS[addr] = (g, h)
    return h


class _PinModels:
    """pin's GeometryData of the geometry model and of its hull copy (the Python path)."""

    def __init__(self, robot: Any, gm: Any, hull_of: list) -> None:  # noqa: ANN401
        import pinocchio as pin

        from ..coal_backend import _deterministic_gjk

        self.data = robot.model.createData()
        self.gm = gm
        self.gdata = pin.GeometryData(gm)
        gm_h = gm.copy()  # the same model with every mesh replaced by its convex hull
        for go, hull in zip(gm_h.geometryObjects, hull_of, strict=True):
            if hull is not None:
                go.geometry = hull
        self.gm_hull = gm_h
        self.gdata_hull = pin.GeometryData(gm_h)
        for gd in (self.gdata, self.gdata_hull):
            _deterministic_gjk(gd)
            for k in range(len(gd.distanceRequests)):
                req = gd.distanceRequests[k]
                req.rel_err = 0.0
                req.abs_err = 0.0


class PairDistances:
    """Per-pair coal distances of the geometry model ``gm`` of ``robot`` (pairs named by their
    index in ``pin_idx``, the collision pairs of ``gm``; ``pair_geoms``: their first and second
    geometries, if known). Counts its queries in ``n_exact`` (mesh distances) and ``n_hull``
    (convex-hull distances).

    ``requests``: pin's distance requests of a GeometryData of ``gm`` (e.g. the checker's), whose
    GJK settings the compiled model copies; ``kinematics``: the sphere model's kinematic tables.
    ``native`` is the compiled model (None: pin from Python; ``native_reason`` says why)."""

    def __init__(self, robot: Any, gm: Any, pin_idx: np.ndarray, *, pair_geoms: tuple | None = None,  # noqa: ANN401
                 requests: Any = None, kinematics: tuple | None = None) -> None:  # noqa: ANN401
        import coal

        from .. import native
        from ..meshes import convex_hull

        self.robot = robot
        self.pin_idx = np.asarray(pin_idx, dtype=np.int64)
        self.n_exact = 0
        self.n_hull = 0
        self._gm = gm
        gos = list(gm.geometryObjects)
        geoms = [go.geometry for go in gos]
        hull_of = [_hull_of(g, coal, convex_hull) for g in geoms]
        self._hull_of = hull_of
        g1, g2 = pair_geoms if pair_geoms is not None else native.pair_geometries(gm, self.pin_idx)
        own = np.array([h is None for h in hull_of], dtype=bool)
        # pairs whose hull distance is their exact distance (no mesh on either side)
        self.hull_exact = own[np.asarray(g1, dtype=np.int64)] & own[np.asarray(g2, dtype=np.int64)] \
            if len(self.pin_idx) else np.zeros(0, dtype=bool)
        self._py: _PinModels | None = None
        self.native: Any = None
        self.native_reason = ""  # why ``native`` is None, when the library is there
        if kinematics is not None:
            if requests is None:
                requests = self._python().gdata.distanceRequests
            try:
                self.native = native.certifier_for(robot, gm, self.pin_idx, (g1, g2), hull_of, requests,
                                                   kinematics, (gos, geoms))
            except native.NativeUnavailable as exc:
                self.native_reason = str(exc)

    def _python(self) -> _PinModels:
        if self._py is None:
            self._py = _PinModels(self.robot, self._gm, self._hull_of)
        return self._py

    def _pin_distances(self, q: np.ndarray, pairs: np.ndarray, hull: bool) -> np.ndarray:
        import pinocchio as pin

        m = self._python()
        gm, gd = (m.gm_hull, m.gdata_hull) if hull else (m.gm, m.gdata)
        pin.updateGeometryPlacements(self.robot.model, m.data, gm, gd, self.robot.to_pin(q))
        out = np.empty(len(pairs))
        for n, p in enumerate(pairs):
            out[n] = float(pin.computeDistance(gm, gd, int(self.pin_idx[p])).min_distance)
        return out

    def exact_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """coal's distance of each listed pair at q [m]."""
        self.n_exact += len(pairs)
        if self.native is not None:
            return self.native.distances(q, pairs)
        return self._pin_distances(q, pairs, hull=False)

    def hull_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """coal's distance of the convex hulls of each listed pair at q [m]: a lower bound on the
        pair's distance (exact for pairs of primitives)."""
        self.n_hull += len(pairs)
        if self.native is not None:
            return self.native.distances(q, pairs, hull=True)
        return self._pin_distances(q, pairs, hull=True)

    def distances(self, q: np.ndarray, pairs: np.ndarray, near: float) -> np.ndarray:
        """Per listed pair at q [m]: coal's exact distance where the convex-hull distance is below
        ``near`` (or the pair has no mesh), else the hull distance (a lower bound)."""
        pairs = np.asarray(pairs, dtype=np.int64)
        d = self.hull_raw(q, pairs)
        mesh = ~self.hull_exact[pairs] & (d < near)
        if mesh.any():
            d[mesh] = self.exact_raw(q, pairs[mesh])
        return d

    def lower_bound(self, q: np.ndarray, pairs: np.ndarray,
                    enough: Callable[[np.ndarray], np.ndarray] | None = None,
                    stop: np.ndarray | None = None) -> np.ndarray:
        """A lower bound on each listed pair's distance at q [m]: convex hulls first, the meshes
        where the hulls come within ``_HULL_NEAR`` of contact, minus a small tolerance.
        ``enough(bounds)``: per pair, whether a bound (``bounds``, as this function answers) already
        serves the caller; those get no mesh distance: the hulls', then (with the compiled
        library) the meshes' convex pieces', whose search ends at a couple within ``stop`` (per
        pair: a distance too low to serve)."""
        pairs = np.asarray(pairs, dtype=np.int64)
        d = self.hull_raw(q, pairs)
        mesh = ~self.hull_exact[pairs] & (d < _HULL_NEAR)
        if enough is not None and mesh.any():
            mesh &= ~enough(d - _EXACT_TOL - 1e-6 * np.abs(d))
            if mesh.any() and self.native is not None and getattr(self.native, "piece_meshes", 0):
                # the meshes' convex pieces first (one more hull query where a mesh has them): where
                # their bound passes, no mesh distance (the compiled search's exact_bounds)
                k = np.flatnonzero(mesh)
                dp = self.native.piece_bounds(q, pairs[k], np.full(len(k), -np.inf) if stop is None else stop[k])
                has = np.isfinite(dp)
                self.n_hull += int(has.sum())
                trial = d.copy()
                trial[k] = np.where(dp > d[k], dp, d[k])
                ok = enough(trial - _EXACT_TOL - 1e-6 * np.abs(trial))[k] & has & (dp > d[k])
                d[k[ok]] = dp[ok]
                mesh[k[ok]] = False
        if mesh.any():
            d[mesh] = self.exact_raw(q, pairs[mesh])
        return d - _EXACT_TOL - 1e-6 * np.abs(d)
