"""The sphere broadphase: exact collision checking made cheap, a conservative sphere test in front
of coal (``make_checker(robot, scene, "coal")``; formerly ``manipplan.collision.fast``).

Every robot collision mesh is covered by a few spheres, each containing whole triangles (a ball
holding a triangle's three vertices holds the triangle), plus one bounding sphere per geometry.
A compiled kernel (numba) computes forward kinematics and tests the spheres against the world
obstacles (as solids, with padding) and against each other for the checked self pairs. A pair
the spheres clear is certainly free under coal; only the pairs they cannot clear go to coal's
exact narrowphase (``pin.computeCollision`` on that pair). So the answer is exactly coal's,
at a fraction of the cost: most states far from obstacles never reach the narrowphase.

Whole segments are checked in one kernel call (the motion validator's inner loop in compiled
code), and the narrowphase runs on flagged states in bisection order with early exit.

When the compiled checker (:mod:`manipplan.collision.native`) is available, the same sphere test
and coal's narrowphase on the same pin geometry objects run in C++, one call per state, batch or
segment (no Python per pair); ``checker.native`` is then set, else ``checker.native_reason`` says
why not and the numba kernels + ``pin.computeCollision`` per pair answer (the same answers).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from ..errors import BackendNotFound
from .base import Capabilities
from .coal_backend import CoalChecker
from .meshes import mesh_arrays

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


@dataclass
class SphereModel:
    """The arrays the kernel reads (see ``_kernels.flag_states``)."""

    parents: np.ndarray
    jplace: np.ndarray
    jtype: np.ndarray
    jaxis: np.ndarray
    jq: np.ndarray
    g_joint: np.ndarray
    g_local: np.ndarray
    g_r: np.ndarray
    b_joint: np.ndarray
    b_local: np.ndarray
    b_r: np.ndarray
    g_b0: np.ndarray
    g_b1: np.ndarray
    otype: np.ndarray
    oinv: np.ndarray
    oparam: np.ndarray
    wp_g: np.ndarray
    wp_k: np.ndarray
    wp_pad: np.ndarray
    sp_a: np.ndarray
    sp_b: np.ndarray
    g_grp: np.ndarray  # rigid group of each geometry
    r_joint: np.ndarray  # group sphere: joint, centre in that joint's frame, radius
    r_local: np.ndarray
    r_r: np.ndarray
    gpad: float

    def args(self) -> tuple:
        return (self.parents, self.jplace, self.jtype, self.jaxis, self.jq,
                self.g_joint, self.g_local, self.g_r, self.b_joint, self.b_local, self.b_r,
                self.g_b0, self.g_b1, self.otype, self.oinv, self.oparam,
                self.wp_g, self.wp_k, self.wp_pad, self.sp_a, self.sp_b,
                self.g_grp, self.r_joint, self.r_local, self.r_r, self.gpad)

    @property
    def n_balls(self) -> int:
        return len(self.b_r)


def kinematic_arrays(robot) -> tuple[np.ndarray, ...]:  # noqa: ANN001
    """Kernel FK tables: parents, constant placements, joint type/axis, group index per joint."""
    import pinocchio as pin

    model = robot.model
    if getattr(robot, "mimic_of_group", None):
        raise BackendNotFound(f"mimic joints {', '.join(robot.mimic_of_group)} follow planned joints; the "
                              "compiled FK holds non-group joints fixed")
    data = model.createData()
    q_ref = robot.to_pin(robot.home)
    pin.forwardKinematics(model, data, q_ref)
    nj = model.njoints
    parents = np.array(model.parents, dtype=np.int64)
    jplace = np.zeros((nj, 4, 4))
    jplace[0] = np.eye(4)
    jtype = np.zeros(nj, dtype=np.int64)
    jaxis = np.zeros((nj, 3))
    jq = np.zeros(nj, dtype=np.int64)
    group = {model.getJointId(n): i for i, n in enumerate(robot.joint_names)}
    for j in range(1, nj):
        if j in group:
            S = np.asarray(data.joints[j].S).reshape(6, -1)[:, 0]
            lin, ang = S[:3], S[3:]
            if np.linalg.norm(ang) > 0.5:
                jtype[j], jaxis[j] = 1, ang / np.linalg.norm(ang)
                if np.linalg.norm(lin) > 1e-9:
                    raise BackendNotFound(f"joint {model.names[j]}: helical joints are not supported by the fast checker")
            else:
                jtype[j], jaxis[j] = 2, lin / np.linalg.norm(lin)
            jplace[j] = model.jointPlacements[j].homogeneous
            jq[j] = group[j]
        else:  # held fixed: the whole parent->joint transform is constant
            jplace[j] = data.liMi[j].homogeneous
    return parents, jplace, jtype, jaxis, jq


_WARM = {"done": False}


def _warm_up(checker: SphereBroadphaseChecker) -> None:
    """Compile (or load from numba's disk cache) the kernels once per process, here rather than
    inside the first planning call's time budget (a fresh compile takes ~3 s)."""
    if _WARM["done"]:
        return
    q = np.ascontiguousarray(checker.robot.home, dtype=float)
    checker._k.flag_states(q[None], *checker._args)
    checker._k.flag_one(q, *checker._args, checker._pair_buf)
    order = _segment_order(2)
    checker._k.segment_first_flag(q, np.zeros_like(q), 2.0, order, 0, *checker._args, checker._pair_buf)
    _WARM["done"] = True


@functools.cache
def _segment_order(n: int) -> np.ndarray:
    """:func:`manipplan.paths.segment_order` (interior coarse to fine, the end n, the start 0) as
    floats for the kernel."""
    from ..paths import segment_order

    out = segment_order(n).astype(float)
    out.setflags(write=False)
    return out


class SphereBroadphaseChecker(CoalChecker):
    """coal's exact answers, with a compiled sphere broadphase deciding most pairs.

    ``n_exact`` counts narrowphase pair tests; ``n_broadphase_free`` counts states decided
    without any.
    """

    backend = "coal"
    broadphase = "spheres"
    capabilities = Capabilities(segment=True, batch=True, distance=True, contacts=True)

    def __init__(self, robot, scene) -> None:  # noqa: ANN001
        super().__init__(robot, scene)
        self._held_version = getattr(robot, "held_version", 0)
        self.model = self._build()
        self._args = self.model.args()
        self._n_exact = 0
        self._n_free = 0
        self.record: list[np.ndarray] | None = None  # set to [] to keep every checked state
        self._pair_buf = np.empty(max(1, len(self.model.wp_g) + len(self.model.sp_a)), dtype=np.int64)
        self.native_reason: str | None = None
        self.native = self._native_model()
        if self.native is None:
            _warm_up(self)

    @functools.cached_property
    def _k(self) -> ModuleType:
        """The numba kernels (:mod:`._kernels`), imported on first use: with the compiled checker
        ready they never run, and a ``manipplan plan`` process does not import numba for them."""
        try:
            from . import _kernels
        except ImportError as exc:  # pragma: no cover - numba missing
            raise BackendNotFound("the fast checker needs numba: pip install numba") from exc
        return _kernels

    def _sync(self) -> bool:
        """Rebuild the tables (sphere model, kinematic tables, compiled model) if a held joint
        value changed since they were built (``Robot.set_fixed_joints``): the held joints'
        transforms, the rigid groups' bounds and the dropped static pairs depend on them.
        True if it rebuilt."""
        v = getattr(self.robot, "held_version", 0)
        if v == self._held_version:
            return False
        self._held_version = v
        self.model = self._build()
        self._args = self.model.args()
        self._pair_buf = np.empty(max(1, len(self.model.wp_g) + len(self.model.sp_a)), dtype=np.int64)
        self.native_reason = None
        self.native = self._native_model()
        return True

    def _native_model(self):  # noqa: ANN202 - native.NativeModel | None
        from . import native

        m = native.for_checker(self)
        if m is None and self.native_reason is None:
            self.native_reason = native.status().reason
        return m

    @property
    def narrowphase(self) -> str:
        """Which exact checker answers, for reports."""
        if self.native is not None:
            return "compiled (C++ sphere broadphase + coal narrowphase, one call per state/segment)"
        return f"numba sphere broadphase + coal per pair from Python ({self.native_reason})"

    @property
    def n_exact(self) -> int:
        return self._n_exact + (self.native.counters()[1] if self.native is not None else 0)

    @property
    def n_broadphase_free(self) -> int:
        return self._n_free + (self.native.counters()[2] if self.native is not None else 0)

    # ------------------------------------------------------------------ construction
    def _build(self) -> SphereModel:
        import pinocchio as pin

        robot, gm = self.robot, self.geom_model
        parents, jplace, jtype, jaxis, jq = kinematic_arrays(robot)
        side = [i for i, b in enumerate(self.bodies) if b.kind != "world"]
        world = [i for i, b in enumerate(self.bodies) if b.kind == "world"]
        gidx = {g: n for n, g in enumerate(side)}
        oidx = {g: n for n, g in enumerate(world)}
        g_joint, g_local, g_r, b_joint, b_local, b_r, g_b0, g_b1 = [], [], [], [], [], [], [], []
        for g in side:
            go = gm.geometryObjects[g]
            j = int(go.parentJoint)
            jMg = go.placement.homogeneous
            C, R = self._balls_of(g, go)
            Cj = (jMg[:3, :3] @ C.T).T + jMg[:3, 3]
            g_b0.append(len(b_r))
            for c, r in zip(Cj, R, strict=True):
                b_joint.append(j)
                b_local.append(c)
                b_r.append(r * (1 + 1e-9) + 1e-9)
            g_b1.append(len(b_r))
            # bounding sphere of the balls
            lo, hi = (Cj - R[:, None]).min(axis=0), (Cj + R[:, None]).max(axis=0)
            gc = 0.5 * (lo + hi)
            g_joint.append(j)
            g_local.append(gc)
            g_r.append(float((np.linalg.norm(Cj - gc, axis=1) + R).max()) + 1e-9)
        otype, oinv, oparam = [], [], []
        for g in world:
            ob = next(o for o in self.scene.obstacles if o.name == self.bodies[g].name)
            T = ob.pose.matrix()
            s = ob.shape
            if s.kind == "box":
                t, prm = 0, 0.5 * np.asarray(s.size, dtype=float)
            elif s.kind == "sphere":
                t, prm = 1, np.array([s.radius, 0.0, 0.0])
            elif s.kind == "cylinder":
                t, prm = 2, np.array([s.radius, 0.5 * s.length, 0.0])
            elif s.kind == "capsule":
                t, prm = 3, np.array([s.radius, 0.5 * s.length, 0.0])
            else:  # mesh: its local bounding box, as a solid (conservative)
                V, _F = mesh_arrays(s)
                lo, hi = V.min(axis=0), V.max(axis=0)
                Tc = np.eye(4)
                Tc[:3, 3] = 0.5 * (lo + hi)
                T = T @ Tc
                t, prm = 0, 0.5 * (hi - lo) + 1e-9
            otype.append(t)
            oinv.append(np.linalg.inv(T))
            oparam.append(prm)
        # rigid groups: geometries moving with the same group joint share one bounding sphere,
        # expressed in the frame of one of their joints (the transforms between are constant)
        import pinocchio as pin_

        d_ref = robot.model.createData()
        pin_.forwardKinematics(robot.model, d_ref, robot.to_pin(robot.home))
        groups: dict[int, list[int]] = {}
        for n_, g in enumerate(side):
            groups.setdefault(self.bodies[g].moving_joint, []).append(n_)
        g_grp = np.zeros(len(side), dtype=np.int64)
        r_joint, r_local, r_r = [], [], []
        for r_i, (_mj, members) in enumerate(sorted(groups.items())):
            j0 = g_joint[members[0]]
            T0inv = d_ref.oMi[j0].inverse().homogeneous
            pts, rads = [], []
            for n_ in members:
                g_grp[n_] = r_i
                Tj = T0inv @ d_ref.oMi[g_joint[n_]].homogeneous
                for b in range(g_b0[n_], g_b1[n_]):
                    pts.append(Tj[:3, :3] @ b_local[b] + Tj[:3, 3])
                    rads.append(b_r[b])
            P, Rr = np.array(pts), np.array(rads)
            lo, hi = (P - Rr[:, None]).min(axis=0), (P + Rr[:, None]).max(axis=0)
            c = 0.5 * (lo + hi)
            r_joint.append(j0)
            r_local.append(c)
            r_r.append(float((np.linalg.norm(P - c, axis=1) + Rr).max()) + 1e-9)
        wp_g, wp_k, wp_pad, self._wp_pin = [], [], [], []
        pad = float(self.scene.padding)
        # pairs of a never-moving robot body and the world are decided once, here
        pin_.updateGeometryPlacements(robot.model, self.data, gm, self.geom_data, robot.to_pin(robot.home))
        self.static_pairs_dropped = 0
        for i, j in self.world_pairs:
            a, b = (i, j) if self.bodies[i].kind != "world" else (j, i)
            if self.bodies[a].moving_joint == 0:
                k_pin = gm.findCollisionPair(pin_.CollisionPair(i, j))
                if not pin_.computeCollision(gm, self.geom_data, k_pin):
                    self.static_pairs_dropped += 1
                    continue
            wp_g.append(gidx[a])
            wp_k.append(oidx[b])
            wp_pad.append(pad)
            self._wp_pin.append(gm.findCollisionPair(pin.CollisionPair(i, j)))
        sp_a, sp_b, self._sp_pin = [], [], []
        for i, j in self.self_pairs:
            sp_a.append(gidx[i])
            sp_b.append(gidx[j])
            self._sp_pin.append(gm.findCollisionPair(pin.CollisionPair(i, j)))
        self._pid_to_pin = np.array(self._wp_pin + self._sp_pin, dtype=np.int64)

        def i64(x: list) -> np.ndarray:
            return np.ascontiguousarray(np.array(x, dtype=np.int64).reshape(-1))

        def f64(x: list, *shape: int) -> np.ndarray:
            return np.ascontiguousarray(np.array(x, dtype=float).reshape(-1, *shape) if shape else np.array(x, dtype=float))

        return SphereModel(
            parents, np.ascontiguousarray(jplace), jtype, np.ascontiguousarray(jaxis), jq,
            i64(g_joint), f64(g_local, 3), f64(g_r), i64(b_joint), f64(b_local, 3), f64(b_r),
            i64(g_b0), i64(g_b1),
            i64(otype), f64(oinv, 4, 4), f64(oparam, 3),
            i64(wp_g), i64(wp_k), f64(wp_pad), i64(sp_a), i64(sp_b),
            g_grp, i64(r_joint), f64(r_local, 3), f64(r_r), pad,
        )

    def _balls_of(self, g: int, go) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
        """Covering balls of one body in its geometry frame (robot meshes cached per robot file)."""
        key = None
        if self.bodies[g].kind == "robot":
            key = (str(self.robot.urdf_path), go.name, getattr(go, "meshPath", ""), tuple(np.asarray(go.meshScale)))
            hit = _BALL_CACHE.get(key)
            if hit is not None:
                return hit
        disk = None
        if key is not None:  # robot meshes: on disk too, keyed by the mesh file's content
            from .. import _cache

            digest = _cache.file_digest(key[2]) if key[2] else None
            if digest is not None:
                disk = _cache.key("balls", digest, key[3], _BALL_SPACING, _MAX_BALLS,
                                  getattr(go.geometry, "num_tris", 0))
                hit_d = _cache.load_arrays("balls", disk)
                if hit_d is not None and "C" in hit_d and "R" in hit_d:
                    _BALL_CACHE[key] = (hit_d["C"], hit_d["R"])
                    return _BALL_CACHE[key]
        mesh = _coal_mesh(go.geometry)
        if mesh is None and self.bodies[g].kind == "attached":
            att = next(a for a in self.scene.attached if a.name == self.bodies[g].name)
            mesh = mesh_arrays(att.shape) if att.shape.kind == "mesh" else None
        if mesh is not None and len(mesh[1]):
            V, F = mesh
            ext = float(np.ptp(V, axis=0).max()) if len(V) else 0.0
            k = int(np.clip(round(ext / _BALL_SPACING), 1, _MAX_BALLS))
            C, R = cover_triangles(V, F, k, max_edge=_BALL_SPACING)
        else:
            c, r = _enclosing_ball(go.geometry)
            C, R = c[None], np.array([r])
        if key is not None:
            _BALL_CACHE[key] = (C, R)
            if disk is not None:
                from .. import _cache

                _cache.save_arrays("balls", disk, C=np.asarray(C, dtype=float), R=np.asarray(R, dtype=float))
        return C, R

    # ------------------------------------------------------------------ queries
    def flags(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(counts, pair ids) of the pairs the broadphase cannot clear, per row of Q."""
        with self._lock:
            return self._flags(Q)

    def _flags(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._sync()
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
        if self.record is not None:
            self.record.append(Q.copy())
        return self._k.flag_states(Q, *self._args)

    def _exact(self, q: np.ndarray, pair_ids: np.ndarray) -> bool:
        """True iff the flagged pairs are all free under coal."""
        pin = self._pin
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geom_model, self.geom_data, self.robot.to_pin(q))
        for pid in pair_ids:
            self._n_exact += 1
            if pin.computeCollision(self.geom_model, self.geom_data, int(self._pid_to_pin[pid])):
                return False
        return True

    # The queries below use scratch shared by the checker (the pair buffer, pin's Data and
    # GeometryData, the compiled model's buffers; ctypes releases the GIL): one lock per checker
    # makes concurrent calls from several threads safe (they run one at a time).
    def is_valid(self, q: np.ndarray) -> bool:
        with self._lock:
            self.n_checks += 1
            if self._held_version != getattr(self.robot, "held_version", 0):
                self._sync()
            if self.native is not None:
                if self.record is not None:
                    self.record.append(np.array(q, dtype=float)[None])
                return self.native.check(q)
            q = np.ascontiguousarray(q, dtype=float)
            if self.record is not None:
                self.record.append(q[None].copy())
            buf = self._pair_buf
            c = self._k.flag_one(q, *self._args, buf)
            if c == 0:
                self._n_free += 1
                return True
            return self._exact(q, buf[:c].copy())

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        with self._lock:
            self.n_checks += len(Q)
            self._sync()
            if self.native is not None:
                if self.record is not None:
                    self.record.append(Q.copy())
                return self.native.check_batch(Q)
            counts, pairs = self._flags(Q)
            out = counts == 0
            self._n_free += int(out.sum())
            for m in np.flatnonzero(~out):
                out[m] = self._exact(Q[m], pairs[m, : counts[m]])
            return out

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
        """Every configuration on a→b at ``resolution`` (both ends included) is valid.

        The kernel walks the segment in bisection order and stops at the first state the
        spheres cannot clear; only that state goes to the narrowphase, then the walk goes on.
        """
        with self._lock:
            return self._segment_valid(a, b, resolution)

    def _segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
        self._sync()
        a = np.ascontiguousarray(a, dtype=float)
        d = np.ascontiguousarray(self.robot.distance(a, b), dtype=float)
        n = max(1, math.ceil(float(np.linalg.norm(d)) / resolution))
        order = _segment_order(n)
        if self.record is not None:
            self.record.append(a + d * (order[:, None] / n))
        i, total = 0, len(order)
        if self.native is not None:
            j = self.native.segment(a, d, float(n), order)
            self.n_checks += min(j + 1, total)
            return j >= total
        buf = self._pair_buf
        while i < total:
            j, c = self._k.segment_first_flag(a, d, float(n), order, i, *self._args, buf)
            self._n_free += j - i
            self.n_checks += min(j + 1, total) - i
            if j >= total:
                return True
            q = a + d * (order[j] / n)
            if self.robot._any_continuous:
                q = self.robot.wrap(q)
            if not self._exact(q, buf[:c]):
                return False
            i = j + 1
        return True


FastCoalChecker = SphereBroadphaseChecker  # the name before the module was named for what it is
