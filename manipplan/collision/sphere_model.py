"""The sphere broadphase's model: the plain arrays its kernels read (numba's
:mod:`manipplan.collision._kernels` and the compiled checker), built in named steps from a coal
checker's bodies, pairs and scene (see :mod:`manipplan.collision.broadphase`).

* :func:`_geometry_balls`: each robot or attached geometry's covering balls in its joint's frame,
  and one bounding sphere per geometry;
* :func:`_obstacle_solids`: each world obstacle as a primitive solid (a mesh as its bounding box);
* :func:`_rigid_groups`: one bounding sphere per set of geometries moving rigidly together;
* :func:`_checked_pairs`: the world and self pairs the kernels test, each mapped to its pin
  collision pair; a pair of a never-moving robot body and the world is decided once, here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .kinematic_tables import kinematic_arrays
from .meshes import mesh_arrays
from .sphere_cover import body_balls

if TYPE_CHECKING:
    from .coal_backend import CoalChecker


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


@dataclass
class _Balls:
    """Covering balls of the moving geometries (``_geometry_balls``), per geometry ``n``: its
    balls are ``b_*[g_b0[n]:g_b1[n]]``, its bounding sphere ``g_*[n]``."""

    g_joint: list[int]
    g_local: list[np.ndarray]
    g_r: list[float]
    b_joint: list[int]
    b_local: list[np.ndarray]
    b_r: list[float]
    g_b0: list[int]
    g_b1: list[int]


@dataclass
class CheckedPairs:
    """The pairs the kernels test: world pairs (geometry, obstacle, padding), self pairs (two
    geometries), and each pair id's pin collision-pair index (world pairs first)."""

    wp_g: list[int]
    wp_k: list[int]
    wp_pad: list[float]
    sp_a: list[int]
    sp_b: list[int]
    world_pin: list[int]
    self_pin: list[int]
    static_dropped: int  # world pairs of never-moving bodies found free once, not tested again
    proven_dropped: int = 0  # self pairs proven never in collision (pair_proofs), not tested

    @property
    def pid_to_pin(self) -> np.ndarray:
        return np.array(self.world_pin + self.self_pin, dtype=np.int64)


def _geometry_balls(checker: CoalChecker, side: list[int]) -> _Balls:
    """Each moving geometry's balls, expressed in its parent joint's frame (radii padded by a
    relative and an absolute epsilon), and the sphere bounding them."""
    gm = checker.geom_model
    out = _Balls([], [], [], [], [], [], [], [])
    for g in side:
        go = gm.geometryObjects[g]
        j = int(go.parentJoint)
        jMg = go.placement.homogeneous
        C, R = body_balls(checker.robot, checker.scene, checker.bodies[g], go)
        Cj = (jMg[:3, :3] @ C.T).T + jMg[:3, 3]
        out.g_b0.append(len(out.b_r))
        for c, r in zip(Cj, R, strict=True):
            out.b_joint.append(j)
            out.b_local.append(c)
            out.b_r.append(r * (1 + 1e-9) + 1e-9)
        out.g_b1.append(len(out.b_r))
        lo, hi = (Cj - R[:, None]).min(axis=0), (Cj + R[:, None]).max(axis=0)
        gc = 0.5 * (lo + hi)
        out.g_joint.append(j)
        out.g_local.append(gc)
        out.g_r.append(float((np.linalg.norm(Cj - gc, axis=1) + R).max()) + 1e-9)
    return out


def _obstacle_solids(checker: CoalChecker, world: list[int]) -> tuple[list[int], list[np.ndarray], list[np.ndarray]]:
    """(type, inverse world pose, parameters) of each world obstacle as a kernel primitive; a mesh
    is its local bounding box, as a solid (conservative)."""
    otype, oinv, oparam = [], [], []
    for g in world:
        ob = next(o for o in checker.scene.obstacles if o.name == checker.bodies[g].name)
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
        else:
            V, _F = mesh_arrays(s)
            lo, hi = V.min(axis=0), V.max(axis=0)
            Tc = np.eye(4)
            Tc[:3, 3] = 0.5 * (lo + hi)
            T = T @ Tc
            t, prm = 0, 0.5 * (hi - lo) + 1e-9
        otype.append(t)
        oinv.append(np.linalg.inv(T))
        oparam.append(prm)
    return otype, oinv, oparam


def _rigid_groups(checker: CoalChecker, side: list[int], balls: _Balls) -> tuple[np.ndarray, list[int], list[np.ndarray], list[float]]:
    """Geometries moving with the same group joint share one bounding sphere, expressed in the
    frame of one of their joints (the transforms between are constant): (group of each geometry,
    group sphere joints, centres, radii)."""
    import pinocchio as pin

    robot = checker.robot
    d_ref = robot.model.createData()
    pin.forwardKinematics(robot.model, d_ref, robot.to_pin(robot.home))
    groups: dict[int, list[int]] = {}
    for n, g in enumerate(side):
        groups.setdefault(checker.bodies[g].moving_joint, []).append(n)
    g_grp = np.zeros(len(side), dtype=np.int64)
    r_joint, r_local, r_r = [], [], []
    for r_i, (_mj, members) in enumerate(sorted(groups.items())):
        j0 = balls.g_joint[members[0]]
        T0inv = d_ref.oMi[j0].inverse().homogeneous
        pts, rads = [], []
        for n in members:
            g_grp[n] = r_i
            Tj = T0inv @ d_ref.oMi[balls.g_joint[n]].homogeneous
            for b in range(balls.g_b0[n], balls.g_b1[n]):
                pts.append(Tj[:3, :3] @ balls.b_local[b] + Tj[:3, 3])
                rads.append(balls.b_r[b])
        P, Rr = np.array(pts), np.array(rads)
        lo, hi = (P - Rr[:, None]).min(axis=0), (P + Rr[:, None]).max(axis=0)
        c = 0.5 * (lo + hi)
        r_joint.append(j0)
        r_local.append(c)
        r_r.append(float((np.linalg.norm(P - c, axis=1) + Rr).max()) + 1e-9)
    return g_grp, r_joint, r_local, r_r


def _checked_pairs(checker: CoalChecker, gidx: dict[int, int], oidx: dict[int, int]) -> CheckedPairs:
    """The world and self pairs, in kernel indices (``gidx``: moving geometries, ``oidx``:
    obstacles) with their pin pair indices. A world pair whose robot body never moves is checked
    once here (at the home configuration; its pose is the same at every one): dropped if free."""
    import pinocchio as pin

    robot, gm, bodies = checker.robot, checker.geom_model, checker.bodies
    pad = float(checker.scene.padding)
    pin.updateGeometryPlacements(robot.model, checker.data, gm, checker.geom_data, robot.to_pin(robot.home))
    out = CheckedPairs([], [], [], [], [], [], [], 0)
    for i, j in checker.world_pairs:
        a, b = (i, j) if bodies[i].kind != "world" else (j, i)
        k_pin = gm.findCollisionPair(pin.CollisionPair(i, j))
        if bodies[a].moving_joint == 0 and not pin.computeCollision(gm, checker.geom_data, k_pin):
            out.static_dropped += 1
            continue
        out.wp_g.append(gidx[a])
        out.wp_k.append(oidx[b])
        out.wp_pad.append(pad)
        out.world_pin.append(k_pin)
    from .pair_proofs import proven_apart

    for i, j in checker.self_pairs:
        if proven_apart(checker, i, j):
            out.proven_dropped += 1
            continue
        out.sp_a.append(gidx[i])
        out.sp_b.append(gidx[j])
        out.self_pin.append(gm.findCollisionPair(pin.CollisionPair(i, j)))
    return out


def _i64(x: list) -> np.ndarray:
    return np.ascontiguousarray(np.array(x, dtype=np.int64).reshape(-1))


def _f64(x: list, *shape: int) -> np.ndarray:
    return np.ascontiguousarray(np.array(x, dtype=float).reshape(-1, *shape) if shape else np.array(x, dtype=float))


def build_sphere_model(checker: CoalChecker) -> tuple[SphereModel, CheckedPairs]:
    """The kernels' arrays for the bodies, pairs and scene of ``checker`` (a coal checker: its
    ``geom_model``, ``geom_data`` and ``data`` are used; the latter two are left at the robot's
    home configuration), and the pairs they test."""
    parents, jplace, jtype, jaxis, jq = kinematic_arrays(checker.robot)
    side = [i for i, b in enumerate(checker.bodies) if b.kind != "world"]
    world = [i for i, b in enumerate(checker.bodies) if b.kind == "world"]
    balls = _geometry_balls(checker, side)
    otype, oinv, oparam = _obstacle_solids(checker, world)
    g_grp, r_joint, r_local, r_r = _rigid_groups(checker, side, balls)
    pairs = _checked_pairs(checker, {g: n for n, g in enumerate(side)}, {g: n for n, g in enumerate(world)})
    model = SphereModel(
        parents, np.ascontiguousarray(jplace), jtype, np.ascontiguousarray(jaxis), jq,
        _i64(balls.g_joint), _f64(balls.g_local, 3), _f64(balls.g_r),
        _i64(balls.b_joint), _f64(balls.b_local, 3), _f64(balls.b_r), _i64(balls.g_b0), _i64(balls.g_b1),
        _i64(otype), _f64(oinv, 4, 4), _f64(oparam, 3),
        _i64(pairs.wp_g), _i64(pairs.wp_k), _f64(pairs.wp_pad), _i64(pairs.sp_a), _i64(pairs.sp_b),
        g_grp, _i64(r_joint), _f64(r_local, 3), _f64(r_r), float(checker.scene.padding),
    )
    return model, pairs
