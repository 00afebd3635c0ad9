"""The default collision backend: coal through ``pin.GeometryModel``.

The robot's URDF collision geometry (meshes as BVH models), attached objects (on the joint of
their link) and world obstacles (on the universe joint) live in one GeometryModel, so Pinocchio
places everything from ``q`` with no per-object transform copying. Padding is coal's
``security_margin`` on robot–world pairs.
"""

from __future__ import annotations

import functools

import numpy as np

from .base import CollisionChecker, Contact
from .meshes import convex_hull, mesh_arrays


def coal_geometry(shape):  # noqa: ANN001, ANN201 - scene.model.Shape -> coal.CollisionGeometry
    import coal

    if shape.kind == "box":
        return coal.Box(*map(float, shape.size))  # full extents
    if shape.kind == "sphere":
        return coal.Sphere(float(shape.radius))
    if shape.kind == "cylinder":
        return coal.Cylinder(float(shape.radius), float(shape.length))
    if shape.kind == "capsule":
        return coal.Capsule(float(shape.radius), float(shape.length))
    V, F = mesh_arrays(shape)
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(F), len(V))
    bvh.addVertices(np.ascontiguousarray(V, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(F, dtype=np.int64))
    bvh.endModel()
    return bvh


def _deterministic_gjk(gd) -> None:  # noqa: ANN001 - pin.GeometryData
    import warnings

    import coal

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for reqs in (gd.collisionRequests, gd.distanceRequests):
            for r in reqs:
                r.enable_cached_gjk_guess = False
                r.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess


def se3_of_pose(pose):  # noqa: ANN001, ANN201
    import pinocchio as pin

    return pin.SE3(pose.rotation, np.asarray(pose.position))


class CoalChecker(CollisionChecker):
    """Exact mesh collision checking with coal (via Pinocchio)."""

    backend = "coal"

    def __init__(self, robot, scene) -> None:  # noqa: ANN001
        super().__init__(robot, scene)
        import threading

        import pinocchio as pin

        self._pin = pin
        # the queries share pin's Data/GeometryData (and a subclass's scratch): one at a time
        self._lock = threading.Lock()
        model = robot.model
        gm = robot.collision_model.copy()
        for a in scene.attached:
            fid = robot.frame_id(a.link)
            fr = model.frames[fid]
            go = pin.GeometryObject(a.name, int(fr.parentJoint), fid, fr.placement * se3_of_pose(a.pose), coal_geometry(a.shape))
            gm.addGeometryObject(go)
        for o in scene.obstacles:
            go = pin.GeometryObject(o.name, 0, 0, se3_of_pose(o.pose), coal_geometry(o.shape))
            gm.addGeometryObject(go)
        assert gm.ngeoms == len(self.bodies)
        gm.removeAllCollisionPairs()
        pairs = self.self_pairs + self.world_pairs
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        self.geom_model = gm
        self.data = model.createData()
        self.geom_data = pin.GeometryData(gm)
        # map each pin pair index -> (i, j, is_world)
        world = set(self.world_pairs)
        self._pair_info = []
        for cp in gm.collisionPairs:
            i, j = int(cp.first), int(cp.second)
            self._pair_info.append((i, j, (i, j) in world or (j, i) in world))
        pad = float(scene.padding)
        reqs = self.geom_data.collisionRequests  # (each access of the attribute wraps the vector anew)
        for (_, _, is_world), req in zip(self._pair_info, reqs, strict=True):
            req.security_margin = pad if is_world else 0.0
            req.num_max_contacts = 1
        # Pinocchio turns on coal's cached GJK guess: answers then depend on earlier queries
        # (seen: a state 25 mm deep in an obstacle reported free 41 times in 2000). Off (here,
        # and in the distance datas below).
        _deterministic_gjk(self.geom_data)
        self._hulls: dict[int, object] = {}

    # The GeometryData of the distance queries, made at their first use (under the checker's lock,
    # as every query): a planner's padded checker never asks, and each costs ~1.5 ms to set up
    # on the MBM Panda's scenes (162 pairs), of a problem's ~50 ms.
    @functools.cached_property
    def _dist_world(self):  # noqa: ANN202 - pin.GeometryData
        """Distances of the world pairs only (clearance)."""
        gd = self._pin.GeometryData(self.geom_model)
        for k, (_, _, is_world) in enumerate(self._pair_info):
            if not is_world:
                gd.deactivateCollisionPair(k)
        _deterministic_gjk(gd)
        return gd

    @functools.cached_property
    def _dist_all(self):  # noqa: ANN202 - pin.GeometryData
        """Distances of every checked pair."""
        gd = self._pin.GeometryData(self.geom_model)
        _deterministic_gjk(gd)
        return gd

    def is_valid(self, q: np.ndarray) -> bool:
        pin = self._pin
        with self._lock:
            self.n_checks += 1
            return not pin.computeCollisions(
                self.robot.model, self.data, self.geom_model, self.geom_data, self.robot.to_pin(q), True
            )

    def contacts(self, q: np.ndarray) -> list[Contact]:
        with self._lock:
            return self._contacts(q)

    def _contacts(self, q: np.ndarray) -> list[Contact]:
        pin = self._pin
        pin.computeCollisions(self.robot.model, self.data, self.geom_model, self.geom_data, self.robot.to_pin(q), False)
        out = []
        for k, (i, j, _w) in enumerate(self._pair_info):
            res = self.geom_data.collisionResults[k]
            if res.isCollision():
                margin = self.geom_data.collisionRequests[k].security_margin
                sd = res.getContact(0).penetration_depth if res.numContacts() else 0.0
                if sd > -1e-9:  # triangle-mesh contacts carry no depth: estimate it on convex hulls
                    sd = min(sd, self._hull_signed_distance(i, j))
                bi, bj = self.bodies[i], self.bodies[j]
                out.append(Contact(bi.owner, bj.owner, max(0.0, margin - sd), bi.name, bj.name))
        out.sort(key=lambda c: -c.depth)
        return out

    def _hull(self, k: int):  # noqa: ANN202
        h = self._hulls.get(k)
        if h is None:
            g = self.geom_model.geometryObjects[k].geometry
            try:
                h = convex_hull(g)
            except ValueError:  # degenerate mesh: keep the BVH
                h = g
            self._hulls[k] = h
        return h

    def _hull_signed_distance(self, i: int, j: int) -> float:
        """Signed distance of the convex hulls of bodies i and j at the current placements (an
        estimate of penetration depth, for error messages only)."""
        import coal

        Mi, Mj = self.geom_data.oMg[i], self.geom_data.oMg[j]
        req = coal.CollisionRequest()
        req.enable_contact = True
        res = coal.CollisionResult()
        coal.collide(
            self._hull(i), coal.Transform3s(Mi.rotation, Mi.translation),
            self._hull(j), coal.Transform3s(Mj.rotation, Mj.translation), req, res,
        )
        return float(res.getContact(0).penetration_depth) if res.numContacts() else 0.0

    def closest(self, q: np.ndarray, *, include_self: bool = False) -> tuple[float, str, str]:
        """(clearance [m], owner a, owner b) of the closest robot–world (or any checked) pair."""
        with self._lock:
            return self._closest(q, include_self)

    def _closest(self, q: np.ndarray, include_self: bool) -> tuple[float, str, str]:
        pin = self._pin
        gd = self._dist_all if include_self else self._dist_world
        if not any(gd.activeCollisionPairs):
            return float("inf"), "", ""
        pin.computeDistances(self.robot.model, self.data, self.geom_model, gd, self.robot.to_pin(q))
        best, arg = float("inf"), -1
        for k, active in enumerate(gd.activeCollisionPairs):
            if active:
                d = float(gd.distanceResults[k].min_distance)
                if d < best:
                    best, arg = d, k
        i, j, _ = self._pair_info[arg]
        return best, self.bodies[i].owner, self.bodies[j].owner

    def min_distance(self, q: np.ndarray, *, include_self: bool = False) -> float:
        with self._lock:
            return self._min_distance(q, include_self)

    def _min_distance(self, q: np.ndarray, include_self: bool) -> float:
        pin = self._pin
        gd = self._dist_all if include_self else self._dist_world
        if not any(gd.activeCollisionPairs):
            return float("inf")
        pin.computeDistances(self.robot.model, self.data, self.geom_model, gd, self.robot.to_pin(q))
        best = float("inf")
        for k, active in enumerate(gd.activeCollisionPairs):
            if active:
                best = min(best, float(gd.distanceResults[k].min_distance))
        return best
