"""coal's distances of single checked pairs, for the certified check: exact (meshes) and on the
convex hulls (a mesh lies inside its hull, so GJK on the hulls, ~2 µs, bounds coal's mesh
distance, 10-400 µs, from below; the mesh distance is computed only where the hull bound is
near contact)."""

from __future__ import annotations

from typing import Any

import numpy as np

_EXACT_TOL = 1e-5  # [m] subtracted from coal's distances (GJK tolerance, round-off)
_HULL_NEAR = 0.005  # [m] below this convex-hull distance, a mesh pair's exact distance is computed
CLEARANCE_EXACT_WITHIN = 0.02  # [m] clearance profile: exact (mesh) distances below this


class PairDistances:
    """Per-pair coal distances of the geometry model ``gm`` of ``robot`` (pairs named by their
    index in ``pin_idx``, the collision pairs of ``gm``). Counts its queries in ``n_exact``
    (mesh distances) and ``n_hull`` (convex-hull distances)."""

    def __init__(self, robot: Any, gm: Any, pin_idx: np.ndarray) -> None:  # noqa: ANN401
        import coal
        import pinocchio as pin

        from ..coal_backend import _deterministic_gjk
        from ..meshes import convex_hull

        self._pin = pin
        self.robot = robot
        self.pin_idx = pin_idx
        self.n_exact = 0
        self.n_hull = 0
        self._data = robot.model.createData()
        self._gm = gm
        self._gdata = pin.GeometryData(gm)
        # the same model with every mesh replaced by its convex hull
        gm_h = gm.copy()
        hull_exact = np.ones(gm.ngeoms, dtype=bool)
        for k, go in enumerate(gm_h.geometryObjects):
            g = go.geometry
            if isinstance(g, coal.BVHModelBase):
                try:
                    go.geometry = convex_hull(g)  # built once per mesh (robot meshes are shared)
                    hull_exact[k] = False
                except ValueError:  # degenerate mesh: keep the mesh itself (exact)
                    pass
        self._gm_hull = gm_h
        self._gdata_hull = pin.GeometryData(gm_h)
        for gd in (self._gdata, self._gdata_hull):
            _deterministic_gjk(gd)
            for k in range(len(gd.distanceRequests)):
                req = gd.distanceRequests[k]
                req.rel_err = 0.0
                req.abs_err = 0.0
        # the same distances in one compiled call per configuration (manipplan.collision.native)
        from .. import native

        geoms = native.pair_geometries(gm, pin_idx) if native.library() is not None else None
        self._native = native.distances_for(robot, gm, self._gdata, pin_idx, pair_geoms=geoms)
        self._native_hull = native.distances_for(robot, gm_h, self._gdata_hull, pin_idx, meshes=gm,
                                                 pair_geoms=geoms)
        cps = gm.collisionPairs
        # pairs whose hull distance is their exact distance (no mesh on either side)
        self.hull_exact = np.array(
            [bool(hull_exact[int(cps[int(k)].first)] and hull_exact[int(cps[int(k)].second)]) for k in pin_idx],
            dtype=bool)

    def exact_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """coal's distance of each listed pair at q [m]."""
        if self._native is not None:
            self.n_exact += len(pairs)
            return self._native.distances(q, pairs)
        pin = self._pin
        pin.updateGeometryPlacements(self.robot.model, self._data, self._gm, self._gdata, self.robot.to_pin(q))
        out = np.empty(len(pairs))
        for n, p in enumerate(pairs):
            out[n] = float(pin.computeDistance(self._gm, self._gdata, int(self.pin_idx[p])).min_distance)
        self.n_exact += len(pairs)
        return out

    def hull_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """coal's distance of the convex hulls of each listed pair at q [m]: a lower bound on the
        pair's distance (exact for pairs of primitives)."""
        if self._native_hull is not None:
            self.n_hull += len(pairs)
            return self._native_hull.distances(q, pairs)
        pin = self._pin
        pin.updateGeometryPlacements(self.robot.model, self._data, self._gm_hull, self._gdata_hull,
                                     self.robot.to_pin(q))
        out = np.empty(len(pairs))
        for n, p in enumerate(pairs):
            out[n] = float(pin.computeDistance(self._gm_hull, self._gdata_hull, int(self.pin_idx[p])).min_distance)
        self.n_hull += len(pairs)
        return out

    def distances(self, q: np.ndarray, pairs: np.ndarray, near: float) -> np.ndarray:
        """Per listed pair at q [m]: coal's exact distance where the convex-hull distance is below
        ``near`` (or the pair has no mesh), else the hull distance (a lower bound)."""
        pairs = np.asarray(pairs, dtype=np.int64)
        d = self.hull_raw(q, pairs)
        mesh = ~self.hull_exact[pairs] & (d < near)
        if mesh.any():
            d[mesh] = self.exact_raw(q, pairs[mesh])
        return d

    def lower_bound(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """A lower bound on each listed pair's distance at q [m]: convex hulls first, the meshes
        where the hulls come within ``_HULL_NEAR`` of contact, minus a small tolerance."""
        d = self.distances(q, pairs, _HULL_NEAR)
        return d - _EXACT_TOL - 1e-6 * np.abs(d)
