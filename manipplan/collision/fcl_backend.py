"""The independent collision backend: python-fcl.

Same bodies and pairs as the coal backend, but the narrowphase is FCL's, the robot meshes are
re-read from their files with trimesh (not coal's BVHs), and pairs are tested one by one with
``fcl.collide`` (no broadphase callbacks: python-fcl hands callbacks fresh wrapper objects).
Only the link placements come from Pinocchio's forward kinematics. Used to re-validate paths
and to cross-check the default backend.
"""

from __future__ import annotations

import numpy as np

from .base import CollisionChecker, Contact
from .meshes import mesh_arrays


def _bvh(V: np.ndarray, F: np.ndarray):  # noqa: ANN202
    import fcl

    m = fcl.BVHModel()
    m.beginModel(len(V), len(F))
    m.addSubModel(np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(F, dtype=np.int64))
    m.endModel()
    return m


def fcl_geometry_of_shape(shape):  # noqa: ANN001, ANN201
    import fcl

    if shape.kind == "box":
        return fcl.Box(*map(float, shape.size))
    if shape.kind == "sphere":
        return fcl.Sphere(float(shape.radius))
    if shape.kind == "cylinder":
        return fcl.Cylinder(float(shape.radius), float(shape.length))
    if shape.kind == "capsule":
        return fcl.Capsule(float(shape.radius), float(shape.length))
    return _bvh(*mesh_arrays(shape))


def fcl_geometry_of_urdf(go, meshes: dict | None = None):  # noqa: ANN001, ANN201 - pin.GeometryObject
    """FCL geometry for a URDF collision geometry: the mesh file via trimesh, or the primitive.
    Loaded meshes are also put in ``meshes[name] = (V, F)``."""
    import coal
    import fcl

    g = go.geometry
    if isinstance(g, coal.Box):
        return fcl.Box(*(2.0 * np.asarray(g.halfSide)))
    if isinstance(g, coal.Sphere):
        return fcl.Sphere(float(g.radius))
    if isinstance(g, coal.Cylinder):
        return fcl.Cylinder(float(g.radius), 2.0 * float(g.halfLength))
    if isinstance(g, coal.Capsule):
        return fcl.Capsule(float(g.radius), 2.0 * float(g.halfLength))
    path = getattr(go, "meshPath", "")
    if path and not path.startswith("BOX") and not path.startswith("SPHERE"):
        import trimesh

        mesh = trimesh.load(path, force="mesh")
        V = np.asarray(mesh.vertices, dtype=float) * np.asarray(go.meshScale, dtype=float)
        F = np.asarray(mesh.faces, dtype=np.int64)
        if meshes is not None:
            meshes[go.name] = (V, F)
        return _bvh(V, F)
    raise NotImplementedError(f"python-fcl backend: unsupported geometry {type(g).__name__} for {go.name}")


class FclChecker(CollisionChecker):
    """Exact collision checking with python-fcl (independent narrowphase)."""

    backend = "fcl"

    def __init__(self, robot, scene) -> None:  # noqa: ANN001
        super().__init__(robot, scene)
        import fcl
        import pinocchio as pin

        self._fcl = fcl
        self._pin = pin
        model = robot.model
        gm = robot.collision_model
        self._gm = gm
        self._gd = pin.GeometryData(gm)
        self._data = model.createData()
        self._n_robot = gm.ngeoms
        meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._objs = [fcl.CollisionObject(fcl_geometry_of_urdf(go, meshes), fcl.Transform()) for go in gm.geometryObjects]
        # for the sphere-vs-mesh second opinion (see _confirm): sphere radii and local triangles
        import coal

        self._sphere_r: dict[int, float] = {}
        self._tris: dict[int, np.ndarray] = {}
        for k, go in enumerate(gm.geometryObjects):
            if isinstance(go.geometry, coal.Sphere):
                self._sphere_r[k] = float(go.geometry.radius)
            elif go.name in meshes:
                V, F = meshes[go.name]
                self._tris[k] = V[F]
        # attached: placement in the parent joint frame
        self._attached = []
        for a in scene.attached:
            fr = model.frames[robot.frame_id(a.link)]
            pose = np.eye(4)
            pose[:3, :3] = a.pose.rotation
            pose[:3, 3] = a.pose.position
            jMo = fr.placement.homogeneous @ pose
            self._attached.append((int(fr.parentJoint), jMo))
            self._note_shape(len(self._objs), a.shape)
            self._objs.append(fcl.CollisionObject(fcl_geometry_of_shape(a.shape), fcl.Transform()))
        for o in scene.obstacles:
            T = fcl.Transform(o.pose.rotation, np.asarray(o.pose.position))
            self._note_shape(len(self._objs), o.shape)
            self._objs.append(fcl.CollisionObject(fcl_geometry_of_shape(o.shape), T))
        world = set(self.world_pairs)
        self._pairs = [(i, j, (i, j) in world) for i, j in self.self_pairs + self.world_pairs]
        self._pad = float(scene.padding)

    def _note_shape(self, k: int, shape) -> None:  # noqa: ANN001
        if shape.kind == "sphere":
            self._sphere_r[k] = float(shape.radius)
        elif shape.kind == "mesh":
            V, F = mesh_arrays(shape)
            self._tris[k] = V[F]

    def _confirm(self, i: int, j: int, margin: float = 0.0) -> bool:
        """Second opinion on a python-fcl hit between a sphere and a triangle mesh.

        python-fcl 0.7.0.11 reports false sphere-vs-mesh collisions (penetration depth equal to
        the radius with the sphere 10-70 mm clear of the mesh; seen by scripts/soak.py in 2 of
        281 trajectories). For such a pair the exact answer is computed here, independently of
        coal: the sphere meets the mesh surface iff the closest point of a triangle to its centre
        is within the radius (the surface semantics of BVH models). Other pairs keep fcl's answer.
        """
        if i in self._sphere_r and j in self._tris:
            s, m = i, j
        elif j in self._sphere_r and i in self._tris:
            s, m = j, i
        else:
            return True
        from trimesh.triangles import closest_point

        centre = np.asarray(self._objs[s].getTranslation(), dtype=float)
        R = np.asarray(self._objs[m].getRotation(), dtype=float)
        t = np.asarray(self._objs[m].getTranslation(), dtype=float)
        tris = self._tris[m] @ R.T + t
        pts = closest_point(tris, np.repeat(centre[None], len(tris), axis=0))
        d = float(np.min(np.linalg.norm(pts - centre, axis=1)))
        return d <= self._sphere_r[s] + margin + 1e-9

    def _place(self, q: np.ndarray) -> None:
        pin, fcl = self._pin, self._fcl
        pin.forwardKinematics(self.robot.model, self._data, self.robot.to_pin(q))
        pin.updateGeometryPlacements(self.robot.model, self._data, self._gm, self._gd)
        for k in range(self._n_robot):
            M = self._gd.oMg[k]
            self._objs[k].setTransform(fcl.Transform(M.rotation, M.translation))
        for n, (j, jMo) in enumerate(self._attached):
            T = self._data.oMi[j].homogeneous @ jMo
            self._objs[self._n_robot + n].setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))

    def _pair_collides(self, i: int, j: int, is_world: bool) -> tuple[bool, float]:
        fcl = self._fcl
        if is_world and self._pad > 0:
            res = fcl.DistanceResult()
            d = fcl.distance(self._objs[i], self._objs[j], fcl.DistanceRequest(), res)
            if d < 0:  # python-fcl returns -1 when in collision
                return self._confirm(i, j, self._pad), self._pad
            return d < self._pad and self._confirm(i, j, self._pad), self._pad - d
        req = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
        res = fcl.CollisionResult()
        n = fcl.collide(self._objs[i], self._objs[j], req, res)
        if n > 0 and self._confirm(i, j):
            depth = float(res.contacts[0].penetration_depth) if res.contacts else 0.0
            return True, abs(depth)
        return False, 0.0

    def is_valid(self, q: np.ndarray) -> bool:
        self.n_checks += 1
        self._place(q)
        fcl = self._fcl
        req = fcl.CollisionRequest()
        for i, j, w in self._pairs:
            if w and self._pad > 0:
                if self._pair_collides(i, j, w)[0]:
                    return False
            elif fcl.collide(self._objs[i], self._objs[j], req, fcl.CollisionResult()) > 0 and self._confirm(i, j):
                return False
        return True

    def contacts(self, q: np.ndarray) -> list[Contact]:
        self._place(q)
        out = []
        for i, j, w in self._pairs:
            hit, depth = self._pair_collides(i, j, w)
            if hit:
                bi, bj = self.bodies[i], self.bodies[j]
                out.append(Contact(bi.owner, bj.owner, depth, bi.name, bj.name))
        out.sort(key=lambda c: -c.depth)
        return out

    def min_distance(self, q: np.ndarray, *, include_self: bool = False) -> float:
        fcl = self._fcl
        self._place(q)
        best = float("inf")
        for i, j, w in self._pairs:
            if not (w or include_self):
                continue
            d = fcl.distance(self._objs[i], self._objs[j], fcl.DistanceRequest(), fcl.DistanceResult())
            best = min(best, 0.0 if d < 0 else float(d))
        return best
