"""Certified edge validation: prove a whole joint-space segment collision-free, no sampling gaps.

Fixed-resolution checking (``paths.validate_path``) only looks at configurations spaced
``resolution`` apart, so a thin obstacle can fall between two samples ("tunnelling"). This
module certifies the *continuous* straight segment q(s) = a + s·(b − a), s ∈ [0, 1]:

* **Clearance.** At a configuration, every checked pair (robot/attached body vs world obstacle,
  with the scene padding, and the checked self pairs) gets a lower bound on its distance: first
  from the covering spheres of the fast checker (a sphere's signed distance to the obstacle solid
  minus its radius, or sphere–sphere gaps; the spheres contain the meshes, so this never
  overestimates), and, where that is too small, coal's exact distance for that one pair. Each
  sphere also holds a point of its body, so distance plus radius bounds the true distance from
  above: it tells when an exact query can pay, and proves contact without one.
* **Motion bound.** Moving along the segment by Δs, no point p of a body moves (relative to the
  world, or relative to the other body of a self pair) farther than Σ_i |Δq_i| · r_i where r_i
  bounds p's distance from joint i's axis (prismatic joints: r_i = 1). Two bounds are used and
  the better one taken: a configuration-independent one (``r_max``, from the kinematic tree: the
  perpendicular offset of the next joint from the axis plus the link lengths down to the body,
  plus the body's extent) and a tighter one from the axis distances at the evaluated
  configuration, which grow at most linearly along the segment (a quadratic bound).
* **Search.** Breadth-first bisection: an interval [u, v] is evaluated at its midpoint m; each
  pair whose clearance e exceeds the motion bound over the half-width is certified on [u, v];
  the others keep only what they certified, ``[m − σ, m + σ]``, and the rest is split. A pair
  with clearance ≤ ``touch_tolerance`` (1e-4 m) at some configuration means collision or
  contact: the segment is refused with that configuration.

The result is conservative: ``True`` only if every configuration on the segment is at least
``touch_tolerance`` away from collision under the bounds above (which hold for continuous
motion). ``False`` means "in collision / touching" or "could not certify within the budget".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..paths import PathCheck

if TYPE_CHECKING:
    from ..robot import Robot
    from .base import CollisionChecker

TOUCH_TOLERANCE = 1e-4  # [m] clearance at or below which a configuration counts as touching
MAX_CONFIGS = 50_000  # per segment: past this budget the segment is refused as "not certified"
_EXACT_TOL = 1e-5  # [m] subtracted from coal's distances (GJK tolerance, round-off)
_HULL_NEAR = 0.005  # [m] below this convex-hull distance, a mesh pair's exact distance is computed
CLEARANCE_EXACT_WITHIN = 0.02  # [m] clearance profile: exact (mesh) distances below this

_R_MAX_CACHE: dict[tuple, np.ndarray] = {}  # per kinematic tables and side bodies

# the compiled helpers of the sphere broadphase, bound on first use (keeps import light)
_fk = _place = _obstacle_sd = None
_KERNEL = None


def _clearance_batch(Q, parents, jplace, jtype, jaxis, jq, b_joint, b_local, b_r, s_b0, s_b1,  # noqa: ANN001, ANN201, PLR0913
                     otype, oinv, oparam, p_a, p_b, p_world, gj, anc, w_a, w_b, row_w, out_lb, out_ub, out_A):
    """Per row of Q and per pair: lower and upper bounds on the pair's distance from the spheres
    (each sphere contains part of its body: distance minus / plus the radius) and the linear
    coefficient ``A`` of the motion bound from the current axis distances, with the weights
    ``w_a[row_w[m]], w_b[row_w[m]]`` (G, P, dof) of row m's curve (compiled by numba)."""
    M = Q.shape[0]
    P = p_a.shape[0]
    ns = s_b0.shape[0]
    dof = gj.shape[0]
    oMi = np.empty((parents.shape[0], 4, 4))
    Ms = np.empty((4, 4))
    Ls = np.empty((4, 4))
    bc = np.empty((b_joint.shape[0], 3))
    R = np.zeros((ns, dof))
    for m in range(M):
        g = row_w[m]
        _fk(Q[m], parents, jplace, jtype, jaxis, jq, oMi, Ms, Ls)
        _place(oMi, b_joint, b_local, bc)
        # distance bound of each body's points from each ancestor joint axis, now
        for i in range(dof):
            j = gj[i]
            if jtype[j] != 1:
                for s in range(ns):
                    R[s, i] = 1.0 if anc[s, i] else 0.0
                continue
            ax = oMi[j, 0, 0] * jaxis[j, 0] + oMi[j, 0, 1] * jaxis[j, 1] + oMi[j, 0, 2] * jaxis[j, 2]
            ay = oMi[j, 1, 0] * jaxis[j, 0] + oMi[j, 1, 1] * jaxis[j, 1] + oMi[j, 1, 2] * jaxis[j, 2]
            az = oMi[j, 2, 0] * jaxis[j, 0] + oMi[j, 2, 1] * jaxis[j, 1] + oMi[j, 2, 2] * jaxis[j, 2]
            ox, oy, oz = oMi[j, 0, 3], oMi[j, 1, 3], oMi[j, 2, 3]
            for s in range(ns):
                if not anc[s, i]:
                    R[s, i] = 0.0
                    continue
                best = 0.0
                for b in range(s_b0[s], s_b1[s]):
                    vx = bc[b, 0] - ox
                    vy = bc[b, 1] - oy
                    vz = bc[b, 2] - oz
                    t = vx * ax + vy * ay + vz * az
                    px = vx - t * ax
                    py = vy - t * ay
                    pz = vz - t * az
                    dd = math.sqrt(px * px + py * py + pz * pz) + b_r[b]
                    if dd > best:
                        best = dd
                R[s, i] = best * (1.0 + 1e-9) + 1e-9
        for p in range(P):
            sa = p_a[p]
            lb = np.inf
            ub = np.inf
            acc = 0.0
            if p_world[p]:
                k = p_b[p]
                for b in range(s_b0[sa], s_b1[sa]):
                    v = _obstacle_sd(bc[b, 0], bc[b, 1], bc[b, 2], k, otype, oinv, oparam)
                    if v - b_r[b] < lb:
                        lb = v - b_r[b]
                    if max(v, 0.0) + b_r[b] < ub:
                        ub = max(v, 0.0) + b_r[b]
                for i in range(dof):
                    acc += w_a[g, p, i] * R[sa, i]
            else:
                sb = p_b[p]
                for b in range(s_b0[sa], s_b1[sa]):
                    for c in range(s_b0[sb], s_b1[sb]):
                        dx = bc[b, 0] - bc[c, 0]
                        dy = bc[b, 1] - bc[c, 1]
                        dz = bc[b, 2] - bc[c, 2]
                        v = math.sqrt(dx * dx + dy * dy + dz * dz)
                        if v - b_r[b] - b_r[c] < lb:
                            lb = v - b_r[b] - b_r[c]
                        if v + b_r[b] + b_r[c] < ub:
                            ub = v + b_r[b] + b_r[c]
                for i in range(dof):
                    acc += w_a[g, p, i] * R[sa, i] + w_b[g, p, i] * R[sb, i]
            out_lb[m, p] = lb - 1e-7
            out_ub[m, p] = ub + 1e-7
            out_A[m, p] = acc


def _kernel():  # noqa: ANN202
    """The compiled :func:`_clearance_batch` (numba; cached on disk like the broadphase)."""
    global _KERNEL, _fk, _place, _obstacle_sd
    if _KERNEL is None:
        from numba import njit

        from . import _kernels

        _fk, _place, _obstacle_sd = _kernels._fk, _kernels._place, _kernels._obstacle_sd
        _KERNEL = njit(cache=True)(_clearance_batch)
    return _KERNEL


def _body_points(go) -> tuple[np.ndarray, float]:  # noqa: ANN001
    """Points (geometry frame) whose convex hull, inflated by the returned radius, contains the
    body: mesh vertices, box corners, a sphere's centre, or a primitive's bounding-box corners."""
    import coal

    g = go.geometry
    if isinstance(g, coal.BVHModelBase):
        V = np.asarray(g.vertices(), dtype=float)
        if len(V):
            return V, 0.0
    if isinstance(g, coal.Sphere):
        return np.zeros((1, 3)), float(g.radius)
    if isinstance(g, coal.Box):
        h = np.asarray(g.halfSide, dtype=float)
    elif isinstance(g, coal.Cylinder | coal.Cone):
        h = np.array([g.radius, g.radius, g.halfLength])
    elif isinstance(g, coal.Capsule):
        h = np.array([g.radius, g.radius, g.halfLength + g.radius])
    else:
        g.computeLocalAABB()
        lo, hi = np.asarray(g.aabb_local.min_), np.asarray(g.aabb_local.max_)
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return c + signs * h, 0.0
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    return signs * h, 0.0


def _max_abs_quadratic(a: np.ndarray, b: np.ndarray, c: np.ndarray, h: float) -> np.ndarray:
    """max over u ∈ [0, h] of |a u² + b u + c|, per component (exact: ends and the vertex)."""
    f0 = np.abs(c)
    fh = np.abs((a * h + b) * h + c)
    best = np.maximum(f0, fh)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.where(a != 0.0, -b / (2.0 * a), -1.0)
    inside = (uv > 0.0) & (uv < h)
    fv = np.abs((a * uv + b) * uv + c)
    return np.where(inside, np.maximum(best, fv), best)


def _keep_nodes(keep: np.ndarray, U: np.ndarray, V: np.ndarray, G: np.ndarray, ent_node: np.ndarray,
                ent_pair: np.ndarray) -> tuple[np.ndarray, ...]:
    """The search's intervals and entries restricted to the intervals ``keep`` (renumbered)."""
    new_id = np.cumsum(keep) - 1
    ke = keep[ent_node]
    return U[keep], V[keep], G[keep], new_id[ent_node[ke]], ent_pair[ke]


@dataclass(frozen=True)
class CertifiedPathCheck(PathCheck):
    """:class:`~manipplan.paths.PathCheck` of a certified check (``resolution`` is 0: continuous).

    ``n_checked`` counts configurations whose clearance was evaluated; ``n_exact`` the exact
    (coal) pair distances among them; ``min_clearance`` [m] the smallest clearance bound met."""

    n_exact: int = 0
    method: str = "certified"
    min_clearance: float = math.inf


class CertifiedValidator:
    """Proves straight joint-space segments collision-free (see the module docstring).

    ``checker`` gives the robot, the scene (padding included) and the checked pairs; a fast coal
    checker is reused, any other backend gets one built for the same robot and scene.
    """

    def __init__(self, checker: CollisionChecker, *, touch_tolerance: float = TOUCH_TOLERANCE,
                 max_configs: int = MAX_CONFIGS) -> None:
        import pinocchio as pin

        from .broadphase import SphereBroadphaseChecker

        if not (touch_tolerance > 0 and math.isfinite(touch_tolerance)):
            raise ValueError(f"touch_tolerance must be a positive number [m], got {touch_tolerance!r}")
        src = checker if isinstance(checker, SphereBroadphaseChecker) else SphereBroadphaseChecker(checker.robot, checker.scene)
        self.checker = checker
        self.source = src
        self.robot: Robot = checker.robot
        self.touch_tolerance = float(touch_tolerance)
        self.max_configs = int(max_configs)
        self._pin = pin
        self.n_queries = 0  # configurations evaluated
        self.n_exact = 0  # exact coal pair distances
        self.n_segments = 0
        self._certified_splines: list[tuple[Any, CertifiedPathCheck]] = []  # (spline, result)
        self._build(src)
        self._kern = _kernel()

    # ------------------------------------------------------------------ construction
    def _build(self, src: Any) -> None:  # noqa: ANN401
        pin = self._pin
        robot, gm, m = src.robot, src.geom_model, src.model
        bodies = src.bodies
        side = [i for i, b in enumerate(bodies) if b.kind != "world"]
        world = [i for i, b in enumerate(bodies) if b.kind == "world"]
        sidx = {g: n for n, g in enumerate(side)}
        oidx = {g: n for n, g in enumerate(world)}
        dof = robot.dof
        model = robot.model
        gj = np.array([model.getJointId(n) for n in robot.joint_names], dtype=np.int64)
        jgroup = {int(j): i for i, j in enumerate(gj)}
        parents = m.parents
        # ancestors-or-self group joints of each side body's moving joint
        anc = np.zeros((len(side), dof), dtype=bool)
        for n, g in enumerate(side):
            j = bodies[g].moving_joint
            while j > 0:
                if j in jgroup:
                    anc[n, jgroup[j]] = True
                j = int(parents[j])
        # r_max depends on the kinematic tables and the side bodies only: shared by every problem
        # of the same robot (and attached objects)
        key = (m.parents.tobytes(), m.jplace.tobytes(), m.jtype.tobytes(), m.jaxis.tobytes(),
               tuple(float(x) for x in robot.lower) + tuple(float(x) for x in robot.upper),
               tuple((bodies[g].name, bodies[g].kind, bodies[g].moving_joint) for g in side),
               np.array([np.asarray(gm.geometryObjects[g].placement.homogeneous) for g in side]).tobytes())
        r_max = _R_MAX_CACHE.get(key)
        if r_max is None:
            r_max = self._r_max(src, side, gj, jgroup, anc)
            if len(_R_MAX_CACHE) > 64:
                _R_MAX_CACHE.clear()
            _R_MAX_CACHE[key] = r_max
        # descendant relation between group joints on each body's chain (for the quadratic bound)
        depth = np.zeros(model.njoints, dtype=int)
        for j in range(1, model.njoints):
            depth[j] = depth[parents[j]] + 1
        gdepth = depth[gj]
        below = gdepth[None, :] > gdepth[:, None]  # below[i, k]: k deeper than i
        pa, pb, pw, pad, pin_idx, names = [], [], [], [], [], []
        pad_w = float(src.scene.padding)
        for i, j in src.world_pairs:
            a, o = (i, j) if bodies[i].kind != "world" else (j, i)
            pa.append(sidx[a])
            pb.append(oidx[o])
            pw.append(True)
            pad.append(pad_w)
            pin_idx.append(gm.findCollisionPair(pin.CollisionPair(i, j)))
            names.append((bodies[a].owner, bodies[o].owner))
        for i, j in src.self_pairs:
            pa.append(sidx[i])
            pb.append(sidx[j])
            pw.append(False)
            pad.append(0.0)
            pin_idx.append(gm.findCollisionPair(pin.CollisionPair(i, j)))
            names.append((bodies[i].owner, bodies[j].owner))
        P = len(pa)
        pa_, pb_ = np.array(pa, dtype=np.int64), np.array(pb, dtype=np.int64)
        pw_ = np.array(pw, dtype=bool)
        pb_side = np.where(pw_, 0, pb_)  # the other side body of a self pair (0: unused)
        anc_a = anc[pa_] if P else np.zeros((0, dof), dtype=bool)
        anc_b = anc[pb_side] if P else np.zeros((0, dof), dtype=bool)
        # world pairs: every ancestor joint of the body; self pairs: joints common to both bodies
        # move them rigidly together (no relative motion)
        mask_a = np.where(pw_[:, None], anc_a, anc_a & ~anc_b)
        mask_b = np.where(pw_[:, None], False, anc_b & ~anc_a)
        Wmax = mask_a * r_max[pa_] + mask_b * r_max[pb_side]
        # quadratic coefficient: sum over i in mask, k deeper than i in mask, of |d_i| |d_k| r_max[k]
        Qm = ((mask_a[:, :, None] & mask_a[:, None, :] & below[None]) * r_max[pa_][:, None, :]
              + (mask_b[:, :, None] & mask_b[:, None, :] & below[None]) * r_max[pb_side][:, None, :])
        self._gj, self._anc = gj, np.ascontiguousarray(anc)
        self._pa, self._pb, self._pw = pa_, pb_, pw_
        self._pad = np.array(pad, dtype=float)
        # mesh obstacles are bounding boxes in the kernel: no sphere upper bound for their pairs
        kinds = {o.name: o.shape.kind for o in src.scene.obstacles}
        mesh_obs = {oidx[g] for g in world if kinds.get(bodies[g].name) == "mesh"}
        self._no_ub = np.array([bool(w) and int(o) in mesh_obs for w, o in zip(pw_, pb_, strict=True)], dtype=bool)
        self._pin_idx = np.array(pin_idx, dtype=np.int64)
        self._names = names
        self._mask_a, self._mask_b = mask_a.astype(float), mask_b.astype(float)
        self._Wmax, self._Qm = Wmax, Qm
        self.r_max = r_max  # (n_side_bodies, dof) [m], or 1 for prismatic joints
        self._args = (m.parents, m.jplace, m.jtype, m.jaxis, m.jq, m.b_joint, m.b_local, m.b_r,
                      m.g_b0, m.g_b1, m.otype, m.oinv, m.oparam, pa_, pb_, pw_, gj, self._anc)
        self._data = robot.model.createData()
        self._gdata = pin.GeometryData(gm)
        for k in range(len(self._gdata.distanceRequests)):
            req = self._gdata.distanceRequests[k]
            req.rel_err = 0.0
            req.abs_err = 0.0
        self._gm = gm
        # the same model with every mesh replaced by its convex hull: a mesh lies inside its hull,
        # so GJK on the hulls (~2 µs) bounds coal's mesh distance (10-400 µs) from below; the mesh
        # distance is computed only where the hull bound is near contact (see _exact)
        from .coal_backend import _deterministic_gjk
        from .meshes import convex_hull

        gm_h = gm.copy()
        hull_exact = np.ones(gm.ngeoms, dtype=bool)
        import coal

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
        for req in self._gdata_hull.distanceRequests:
            req.rel_err = 0.0
            req.abs_err = 0.0
        cps = gm.collisionPairs
        self._pair_hull_exact = np.array(
            [bool(hull_exact[int(cps[int(k)].first)] and hull_exact[int(cps[int(k)].second)]) for k in self._pin_idx],
            dtype=bool)
        self.n_hull = 0  # convex-hull pair distances

    def _r_max(self, src: Any, side: list[int], gj: np.ndarray, jgroup: dict[int, int],  # noqa: ANN401
               anc: np.ndarray) -> np.ndarray:
        """Configuration-independent bound on the distance of a body's points from each ancestor
        group joint's axis: perpendicular offset of the next group joint from the axis, plus the
        lengths of the links down to the body's moving joint (+ prismatic travel), plus the
        body's extent from that joint. 1 for prismatic joints (they translate points exactly)."""
        robot, gm, m = src.robot, src.geom_model, src.model
        parents, jplace, jtype, jaxis = m.parents, m.jplace, m.jtype, m.jaxis
        travel = np.maximum(np.abs(robot.lower), np.abs(robot.upper))
        travel = np.where(np.isfinite(travel), travel, 0.0)
        out = np.zeros((len(side), robot.dof))
        for n, g in enumerate(side):
            body = src.bodies[g]
            mj = body.moving_joint
            if mj == 0:
                continue
            # the body's points in the frame of its moving joint (fixed joints in between)
            go = gm.geometryObjects[g]
            V, rho = _body_points(go)
            T = go.placement.homogeneous
            j = int(go.parentJoint)
            while j != mj:
                T = jplace[j] @ T
                j = int(parents[j])
            Pm = V @ T[:3, :3].T + T[:3, 3]
            ext = float(np.linalg.norm(Pm, axis=1).max()) + rho
            # hops between consecutive group joints on the chain, top-down: (joint, offset from parent group joint)
            chain = []  # (group joint k, translation of k's frame origin in its parent group joint's frame)
            j = mj
            while j > 0:
                Tk = jplace[j].copy()
                p = int(parents[j])
                while p > 0 and p not in jgroup:
                    Tk = jplace[p] @ Tk
                    p = int(parents[p])
                chain.append((j, Tk, p))
                j = p
            chain.reverse()  # from the top group joint down to mj
            for idx, (k, _Tk, _p) in enumerate(chain):
                i = jgroup[k]
                if not anc[n, i]:
                    continue
                if jtype[k] == 2:
                    out[n, i] = 1.0
                    continue
                a = jaxis[k] / np.linalg.norm(jaxis[k])
                if k == mj:
                    perp = Pm - np.outer(Pm @ a, a)
                    out[n, i] = float(np.linalg.norm(perp, axis=1).max()) + rho
                    continue
                k1, T1, _ = chain[idx + 1]
                t1 = T1[:3, 3]
                r = float(np.linalg.norm(t1 - (t1 @ a) * a))
                r += travel[jgroup[k1]] if jtype[k1] == 2 else 0.0
                for kk, Tkk, _ in chain[idx + 2:]:
                    r += float(np.linalg.norm(Tkk[:3, 3]))
                    r += travel[jgroup[kk]] if jtype[kk] == 2 else 0.0
                out[n, i] = (r + ext) * (1.0 + 1e-9) + 1e-9
        return out

    # ------------------------------------------------------------------ queries
    def _exact_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """coal's distance of each listed pair at q [m]."""
        pin = self._pin
        pin.updateGeometryPlacements(self.robot.model, self._data, self._gm, self._gdata, self.robot.to_pin(q))
        out = np.empty(len(pairs))
        for n, p in enumerate(pairs):
            self.n_exact += 1
            out[n] = float(pin.computeDistance(self._gm, self._gdata, int(self._pin_idx[p])).min_distance)
        return out

    def _hull_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """coal's distance of the convex hulls of each listed pair at q [m]: a lower bound on the
        pair's distance (exact for pairs of primitives)."""
        pin = self._pin
        pin.updateGeometryPlacements(self.robot.model, self._data, self._gm_hull, self._gdata_hull, self.robot.to_pin(q))
        out = np.empty(len(pairs))
        for n, p in enumerate(pairs):
            self.n_hull += 1
            out[n] = float(pin.computeDistance(self._gm_hull, self._gdata_hull, int(self._pin_idx[p])).min_distance)
        return out

    def _distances(self, q: np.ndarray, pairs: np.ndarray, near: float) -> np.ndarray:
        """Per listed pair at q [m]: coal's exact distance where the convex-hull distance is below
        ``near`` (or the pair has no mesh), else the hull distance (a lower bound)."""
        pairs = np.asarray(pairs, dtype=np.int64)
        d = self._hull_raw(q, pairs)
        mesh = ~self._pair_hull_exact[pairs] & (d < near)
        if mesh.any():
            d[mesh] = self._exact_raw(q, pairs[mesh])
        return d

    def _exact(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """A lower bound on each listed pair's distance at q [m]: convex hulls first, the meshes
        where the hulls come within ``_HULL_NEAR`` of contact, minus a small tolerance."""
        d = self._distances(q, pairs, _HULL_NEAR)
        return d - _EXACT_TOL - 1e-6 * np.abs(d)

    @staticmethod
    def _radius(e: np.ndarray, L: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Largest |Δs| over which clearance e certainly stays positive: the better of the constant
        bound L|Δs| and the local bound A|Δs| + B Δs²/2 (-inf where e <= 0)."""
        ep = np.maximum(e, 0.0)
        s1 = np.divide(ep, L, out=np.full_like(e, np.inf), where=L > 0)
        den = A + np.sqrt(A * A + 2.0 * B * ep)
        s2 = np.divide(2.0 * ep, den, out=np.full_like(e, np.inf), where=den > 0)
        s = np.maximum(s1, s2)
        s[e <= 0] = -np.inf
        return s

    def check_segment(self, a: np.ndarray, b: np.ndarray) -> tuple[bool, np.ndarray | None, int]:
        """(ok, q_bad, n): ``ok`` iff the whole segment a→b is certified free; otherwise ``q_bad``
        is a configuration in collision or touching (clearance ≤ ``touch_tolerance``), or the
        least-clear one met when the budget ran out. ``n``: configurations evaluated."""
        ok, q_bad, n, _info = self._check(a, b)
        return ok, q_bad, n

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float | None = None) -> bool:
        """True iff the segment a→b (ends included) is certified free; ``resolution`` is ignored
        (the signature of the motion validator's hook)."""
        return self._check(a, b)[0]

    def _coefs(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Segment direction d = b - a and, per pair, the motion-bound coefficients that depend
        on the segment only: L (constant bound) and B (quadratic term), plus the kernel weights."""
        d = self.robot.distance(a, b)
        return (d, *self._coefs_abs(np.abs(d)))

    def _coefs_abs(self, absd: np.ndarray) -> tuple[np.ndarray, ...]:
        """Motion-bound coefficients (L, B, w_a, w_b) of a curve whose joint i moves at most
        ``absd[i] * |Δs|`` when its parameter moves by Δs."""
        L = self._Wmax @ absd
        Bq = np.einsum("pij,i,j->p", self._Qm, absd, absd)
        w_a = np.ascontiguousarray(self._mask_a * absd)
        w_b = np.ascontiguousarray(self._mask_b * absd)
        return L, Bq, w_a, w_b

    def _evaluate(self, Q: np.ndarray, w_a: np.ndarray, w_b: np.ndarray,
                  row_w: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Sphere lower and upper bounds on the pair distances and the linear motion-bound
        coefficients A, each (M, P). Upper bounds are +inf for mesh obstacles (their spheres are
        tested against bounding boxes). ``w_a, w_b``: (P, dof) for one curve, or (G, P, dof) with
        ``row_w`` (M,) the curve of each row."""
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
        lb = np.empty((len(Q), len(self._pa)))
        ub = np.empty_like(lb)
        A = np.empty_like(lb)
        if w_a.ndim == 2:  # one curve
            w_a, w_b, row_w = w_a[None], w_b[None], np.zeros(len(Q), dtype=np.int64)
        self._kern(Q, *self._args, np.ascontiguousarray(w_a), np.ascontiguousarray(w_b),
                   np.ascontiguousarray(row_w, dtype=np.int64), lb, ub, A)
        ub[:, self._no_ub] = np.inf
        return lb, ub, A

    def motion_bound(self, a: np.ndarray, b: np.ndarray, s: float, ds: float) -> np.ndarray:
        """Per pair [m]: how much the pair's distance can shrink from q(s) to q(s + ds) on the
        segment a→b (the bound the certification uses; ``pair_names`` names the pairs)."""
        a = np.asarray(a, dtype=float)
        d, L, Bq, w_a, w_b = self._coefs(a, np.asarray(b, dtype=float))
        _lb, _ub, A = self._evaluate(a + s * d, w_a, w_b)
        x = abs(float(ds))
        return np.minimum(L * x, A[0] * x + 0.5 * Bq * x * x)

    def _check(self, a: np.ndarray, b: np.ndarray) -> tuple[bool, np.ndarray | None, int, dict]:
        a = np.asarray(a, dtype=float)
        d = self.robot.distance(a, np.asarray(b, dtype=float))

        def line(s: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a[None, :] + s[:, None] * d[None, :])

        return self._check_curve(line, np.abs(d))

    def _check_curve(self, curve: Any, absd: np.ndarray) -> tuple[bool, np.ndarray | None, int, dict]:  # noqa: ANN401
        """Certify the curve ``curve(s (M,)) -> (M, dof)``, s ∈ [0, 1], whose joint i moves at
        most ``absd[i] * |Δs|`` between any two parameters Δs apart (a straight segment: |b - a|;
        a spline piece: its largest |q'| times the piece length)."""
        robot = self.robot
        L, Bq, w_a, w_b = self._coefs_abs(np.asarray(absd, dtype=float))
        self.n_segments += 1
        P = len(self._pa)
        tol = self.touch_tolerance
        # open intervals and the pairs still to certify on each (entries sorted by node)
        U, V = np.zeros(1), np.ones(1)
        ent_node = np.zeros(P, dtype=np.int64)
        ent_pair = np.arange(P, dtype=np.int64)
        n_eval = 0
        info: dict[str, Any] = {"min_clearance": math.inf}
        worst = (math.inf, None, -1)
        while len(U):
            if n_eval + len(U) > self.max_configs:
                info["reason"] = f"not certified within {self.max_configs} configurations"
                q = worst[1] if worst[1] is not None else curve(np.array([0.5 * (U[0] + V[0])]))[0]
                info["pair"] = worst[2]
                return False, robot.wrap(q), n_eval, info
            mids = 0.5 * (U + V)
            half = 0.5 * (V - U)
            Q = curve(mids)
            lb, ub_all, Acoef = self._evaluate(Q, w_a, w_b)
            n_eval += len(Q)
            self.n_queries += len(Q)
            e = lb[ent_node, ent_pair] - self._pad[ent_pair]
            Ae = Acoef[ent_node, ent_pair]
            sig = self._radius(e, L[ent_pair], Ae, Bq[ent_pair])
            fail = (sig < half[ent_node]) | (e <= tol)
            ub = ub_all[ent_node, ent_pair] - self._pad[ent_pair]
            touch = ub <= tol  # the spheres alone prove contact (a point of each body is that close)
            if touch.any():
                k = int(np.flatnonzero(touch)[0])
                node, pair = int(ent_node[k]), int(ent_pair[k])
                info.update(reason="collision or contact", pair=pair, clearance=float(ub[k]),
                            s=float(mids[node]), min_clearance=float(e[k]))
                return False, robot.wrap(Q[node]), n_eval, info
            # exact distances where they can help: where they may certify the whole interval
            # (coal's distance is at most the sphere upper bound), or where the spheres cannot
            # even show the midpoint clear (else the split would gain nothing there)
            hx = half[ent_node]
            need = np.minimum(L[ent_pair] * hx, Ae * hx + 0.5 * Bq[ent_pair] * hx * hx)
            exact = fail & ((need <= ub) | (e <= tol))
            if exact.any():
                fi = np.flatnonzero(exact)
                # exact distances for the pairs the spheres could not certify, node by node
                fn = ent_node[fi]
                starts = np.flatnonzero(np.r_[True, fn[1:] != fn[:-1]])
                ends = np.r_[starts[1:], len(fi)]
                for s0, s1 in zip(starts, ends, strict=True):
                    node = int(fn[s0])
                    idx = fi[s0:s1]
                    ex = self._exact(Q[node], ent_pair[idx]) - self._pad[ent_pair[idx]]
                    e[idx] = np.maximum(e[idx], ex)
                    k = int(np.argmin(e[idx]))
                    if e[idx][k] < worst[0]:
                        worst = (float(e[idx][k]), Q[node].copy(), int(ent_pair[idx][k]))
                    if e[idx][k] <= tol:
                        info["reason"] = "collision or contact"
                        info["pair"] = int(ent_pair[idx][k])
                        info["clearance"] = float(e[idx][k])
                        info["s"] = float(mids[node])
                        info["min_clearance"] = float(e[idx][k])
                        return False, robot.wrap(Q[node]), n_eval, info
                sig[fi] = self._radius(e[fi], L[ent_pair[fi]], Ae[fi], Bq[ent_pair[fi]])
                fail[fi] = (sig[fi] < half[ent_node[fi]]) | (e[fi] <= tol)
            info["min_clearance"] = min(info["min_clearance"], float(e.min()) if len(e) else math.inf)
            if not fail.any():
                break
            # split: each failing node keeps [u, m - σ_min] and [m + σ_min, v] for its failing pairs
            # (a pair not shown clear of contact at m certifies nothing there)
            sig = np.where(e > tol, sig, 0.0)
            fi = np.flatnonzero(fail)
            fn = ent_node[fi]
            nodes, first = np.unique(fn, return_index=True)
            smin = np.minimum.reduceat(sig[fi], first)
            left_v = mids[nodes] - smin
            right_u = mids[nodes] + smin
            has_l = left_v > U[nodes]
            has_r = right_u < V[nodes]
            newU, newV, new_node, new_pair = [], [], [], []
            counts = np.diff(np.r_[first, len(fi)])
            c = 0
            for t, node in enumerate(nodes):
                pairs_t = ent_pair[fi[first[t]:first[t] + counts[t]]]
                if has_l[t]:
                    newU.append(U[node])
                    newV.append(left_v[t])
                    new_node.append(np.full(len(pairs_t), c))
                    new_pair.append(pairs_t)
                    c += 1
                if has_r[t]:
                    newU.append(right_u[t])
                    newV.append(V[node])
                    new_node.append(np.full(len(pairs_t), c))
                    new_pair.append(pairs_t)
                    c += 1
            if not newU:
                break
            U, V = np.array(newU), np.array(newV)
            ent_node = np.concatenate(new_node)
            ent_pair = np.concatenate(new_pair)
        return True, None, n_eval, info

    def _check_pieces(self, c: np.ndarray, x: np.ndarray, absd: np.ndarray) -> tuple[dict[int, tuple], float, int]:
        """Certify every cubic piece k of a spline (``c`` (4, K, dof) PPoly coefficients on the
        breakpoints ``x``; joint i moves at most ``absd[k, i] * |Δs|`` on piece k, s ∈ [0, 1])
        with :meth:`_check_curve`'s search, all pieces in one breadth-first search (one kernel
        call per level for every piece). Returns ({piece: (q_bad, info)} of the pieces refused,
        the smallest clearance bound met, configurations evaluated)."""
        robot = self.robot
        K = len(x) - 1
        h = np.diff(x)
        live = np.flatnonzero(h > 0)
        P = len(self._pa)
        tol = self.touch_tolerance
        L = absd @ self._Wmax.T  # (K, P)
        Bq = np.einsum("pij,ki,kj->kp", self._Qm, absd, absd)
        w_a = np.ascontiguousarray(self._mask_a[None] * absd[:, None, :])
        w_b = np.ascontiguousarray(self._mask_b[None] * absd[:, None, :])
        self.n_segments += len(live)
        failed: dict[int, tuple] = {}
        worst_min = math.inf
        n_eval = 0
        n_piece = np.zeros(K, dtype=np.int64)
        worst_e = np.full(K, math.inf)
        worst_q: list[np.ndarray | None] = [None] * K

        def curve(mids: np.ndarray, G: np.ndarray) -> np.ndarray:
            u = (mids * h[G])[:, None]
            return np.ascontiguousarray(((c[0, G] * u + c[1, G]) * u + c[2, G]) * u + c[3, G])

        U, V, G = np.zeros(len(live)), np.ones(len(live)), live.astype(np.int64)
        ent_node = np.repeat(np.arange(len(live), dtype=np.int64), P)
        ent_pair = np.tile(np.arange(P, dtype=np.int64), len(live))
        dead = np.zeros(K, dtype=bool)
        while len(U):
            cnt = np.bincount(G, minlength=K)
            over = np.flatnonzero((cnt > 0) & (n_piece + cnt > self.max_configs))
            for g in over:  # budget of each piece, as for one segment
                q = worst_q[g]
                if q is None:
                    q = curve(np.array([0.5 * (U[G == g][0] + V[G == g][0])]), np.array([g]))[0]
                failed[int(g)] = (robot.wrap(q), {"reason": f"not certified within {self.max_configs} configurations",
                                                  "pair": -1, "min_clearance": float(worst_e[g])})
                dead[g] = True
            if len(over):
                keep_n = ~dead[G]
                U, V, G, ent_node, ent_pair = _keep_nodes(keep_n, U, V, G, ent_node, ent_pair)
                if not len(U):
                    break
            mids = 0.5 * (U + V)
            half = 0.5 * (V - U)
            Q = curve(mids, G)
            lb, ub_all, Acoef = self._evaluate(Q, w_a, w_b, G)
            n_eval += len(Q)
            self.n_queries += len(Q)
            np.add.at(n_piece, G, 1)
            eg = G[ent_node]
            pad = self._pad[ent_pair]
            e = lb[ent_node, ent_pair] - pad
            Ae = Acoef[ent_node, ent_pair]
            Le, Be = L[eg, ent_pair], Bq[eg, ent_pair]
            sig = self._radius(e, Le, Ae, Be)
            fail = (sig < half[ent_node]) | (e <= tol)
            ub = ub_all[ent_node, ent_pair] - pad
            touch = ub <= tol  # the spheres alone prove contact
            if touch.any():
                for k in np.flatnonzero(touch):
                    g = int(eg[k])
                    if dead[g]:
                        continue
                    node, pair = int(ent_node[k]), int(ent_pair[k])
                    failed[g] = (robot.wrap(Q[node]), {"reason": "collision or contact", "pair": pair,
                                                      "clearance": float(ub[k]), "s": float(mids[node]),
                                                      "min_clearance": float(e[k])})
                    dead[g] = True
            hx = half[ent_node]
            need = np.minimum(Le * hx, Ae * hx + 0.5 * Be * hx * hx)
            exact = fail & ((need <= ub) | (e <= tol)) & ~dead[eg]
            if exact.any():
                fi = np.flatnonzero(exact)
                fn = ent_node[fi]
                starts = np.flatnonzero(np.r_[True, fn[1:] != fn[:-1]])
                ends = np.r_[starts[1:], len(fi)]
                for s0, s1 in zip(starts, ends, strict=True):
                    node = int(fn[s0])
                    g = int(G[node])
                    if dead[g]:
                        continue
                    idx = fi[s0:s1]
                    ex = self._exact(Q[node], ent_pair[idx]) - self._pad[ent_pair[idx]]
                    e[idx] = np.maximum(e[idx], ex)
                    k = int(np.argmin(e[idx]))
                    if e[idx][k] < worst_e[g]:
                        worst_e[g] = float(e[idx][k])
                        worst_q[g] = Q[node].copy()
                    if e[idx][k] <= tol:
                        failed[g] = (robot.wrap(Q[node]), {"reason": "collision or contact",
                                                          "pair": int(ent_pair[idx][k]),
                                                          "clearance": float(e[idx][k]), "s": float(mids[node]),
                                                          "min_clearance": float(e[idx][k])})
                        dead[g] = True
                sig[fi] = self._radius(e[fi], Le[fi], Ae[fi], Be[fi])
                fail[fi] = (sig[fi] < half[ent_node[fi]]) | (e[fi] <= tol)
            alive = ~dead[eg]
            if alive.any():
                worst_min = min(worst_min, float(e[alive].min()))
            fail &= alive
            if not fail.any():
                break
            # split: each failing node keeps [u, m - σ_min] and [m + σ_min, v] for its failing pairs
            sig = np.where(e > tol, sig, 0.0)
            fi = np.flatnonzero(fail)
            fn = ent_node[fi]
            nodes, first = np.unique(fn, return_index=True)
            smin = np.minimum.reduceat(sig[fi], first)
            left_v = mids[nodes] - smin
            right_u = mids[nodes] + smin
            has_l = left_v > U[nodes]
            has_r = right_u < V[nodes]
            nl, nr = has_l.astype(np.int64), has_r.astype(np.int64)
            off = np.cumsum(nl + nr) - (nl + nr)
            if not (nl + nr).any():
                break
            newU = np.empty(int((nl + nr).sum()))
            newV = np.empty_like(newU)
            newG = np.empty(len(newU), dtype=np.int64)
            li, ri = off[has_l], (off + nl)[has_r]
            newU[li], newV[li], newG[li] = U[nodes[has_l]], left_v[has_l], G[nodes[has_l]]
            newU[ri], newV[ri], newG[ri] = right_u[has_r], V[nodes[has_r]], G[nodes[has_r]]
            t_of = np.repeat(np.arange(len(nodes)), np.diff(np.r_[first, len(fi)]))
            pairs = ent_pair[fi]
            el, er = has_l[t_of], has_r[t_of]
            nn = np.concatenate([off[t_of][el], (off + nl)[t_of][er]])
            pp = np.concatenate([pairs[el], pairs[er]])
            order = np.argsort(nn, kind="stable")
            U, V, G = newU, newV, newG
            ent_node, ent_pair = nn[order], pp[order]
        return failed, worst_min, n_eval

    def pair_names(self, pair: int) -> tuple[str, str]:
        """Owner names (link / object) of pair ``pair`` (index into the world pairs, then the
        self pairs of the checker)."""
        return self._names[pair]

    def exact_distances(self, q: np.ndarray) -> np.ndarray:
        """coal's distance of every pair at q [m] (world pairs without padding subtracted)."""
        return self._exact_raw(np.asarray(q, dtype=float), np.arange(len(self._pa)))

    def validate_path(self, robot: Robot, path: np.ndarray) -> CertifiedPathCheck:
        """Joint limits at every waypoint, then every segment certified (``paths.validate_path``'s
        contract, with continuous instead of sampled collision checking)."""
        path = np.atleast_2d(np.asarray(path, dtype=float))
        if robot.dof != self.robot.dof:
            raise ValueError(f"robot has {robot.dof} joints, the validator's robot {self.robot.dof}")
        if not np.all(np.isfinite(path)):
            return CertifiedPathCheck(False, 0, 0.0, evidence="path has non-finite values")
        for k, q in enumerate(path):
            v = robot.limit_violations(q, tol=1e-9)
            if v:
                return CertifiedPathCheck(False, 0, 0.0, None, q, k, limit_violation="; ".join(v))
        n0, x0 = self.n_queries, self.n_exact
        A = path[:1] if len(path) == 1 else path[:-1]
        B = path[:1] if len(path) == 1 else path[1:]
        # every segment a linear piece a + u (b - a), u ∈ [0, 1], all certified in one search
        D = np.array([self.robot.distance(a, b) for a, b in zip(A, B, strict=True)]).reshape(len(A), -1)
        c = np.zeros((4, len(A), D.shape[1]))
        c[2], c[3] = D, A
        failed, worst, _n = self._check_pieces(c, np.arange(len(A) + 1, dtype=float), np.abs(D))
        if failed:
            s = min(failed)
            q_bad, info = failed[s]
            worst = min(worst, info.get("min_clearance", math.inf))
            return CertifiedPathCheck(False, self.n_queries - n0, 0.0, None, q_bad, s, evidence=self._evidence(info),
                                      n_exact=self.n_exact - x0, min_clearance=worst)
        return CertifiedPathCheck(True, self.n_queries - n0, 0.0, n_exact=self.n_exact - x0, min_clearance=worst)

    def validate_trajectory(self, traj: Any) -> CertifiedPathCheck:  # noqa: ANN401 - timing.Trajectory
        """Certify the *timed* trajectory's geometric path: every cubic piece of its spline q(s)
        proven free as a continuous motion (the same bounds as :meth:`validate_path`, with each
        joint's motion over a piece bounded by its largest |q'(s)| there, computed exactly from
        the cubic's coefficients). ``segment`` of a failure is the spline piece; ``first_invalid_q``
        the configuration found touching (or least clear).

        A spline already certified by this validator (the same object, e.g. by
        :meth:`uncertified_pieces` during collision-aware retiming) is not certified again."""
        sp = getattr(traj, "_spline", None)
        if sp is not None and getattr(traj, "duration", 0.0) != 0.0:
            for done, res in self._certified_splines:
                if done is sp:
                    return res
        res, _bad = self._certify_pieces(traj, first_only=True)
        return res

    def uncertified_pieces(self, traj: Any) -> np.ndarray:  # noqa: ANN401 - timing.Trajectory
        """Indices of the spline pieces of ``traj`` (intervals of its ``_spline.x``) that could not
        be certified free (every piece is tried; empty: the whole timed path is certified, and
        :meth:`validate_trajectory` of the same spline then answers without certifying again).
        -1 when the trajectory has no spline and its single configuration is not free."""
        res, bad = self._certify_pieces(traj, first_only=False)
        return np.asarray(bad if not res.ok else [], dtype=np.int64)

    def _certify_pieces(self, traj: Any, first_only: bool) -> tuple[CertifiedPathCheck, list[int]]:  # noqa: ANN401
        sp = getattr(traj, "_spline", None)
        n0, x0 = self.n_queries, self.n_exact
        if sp is None or getattr(traj, "duration", 0.0) == 0.0:
            q = np.asarray(traj.waypoints[0], dtype=float)
            ok, q_bad, _n, info = self._check(q, q)
            return CertifiedPathCheck(ok, self.n_queries - n0, 0.0, None, q_bad, 0 if not ok else None,
                                      evidence="" if ok else self._evidence(info),
                                      n_exact=self.n_exact - x0,
                                      min_clearance=info.get("min_clearance", math.inf)), ([] if ok else [-1])
        x = np.asarray(sp.x, dtype=float)
        c = np.asarray(sp.c, dtype=float)  # (4, pieces, dof): c0 u^3 + c1 u^2 + c2 u + c3
        h_all = np.diff(x)
        # each joint's largest |q'| over each piece, all pieces at once (exact: ends and vertex)
        absd_all = _max_abs_quadratic(3.0 * c[0], 2.0 * c[1], c[2], h_all[:, None]) * h_all[:, None]
        absd_all = absd_all * (1.0 + 1e-9) + 1e-12
        failed, worst, _n = self._check_pieces(c, x, absd_all)
        bad = sorted(failed)
        if bad:
            k = bad[0]
            q_bad, info = failed[k]
            worst = min(worst, info.get("min_clearance", math.inf))
            return CertifiedPathCheck(False, self.n_queries - n0, 0.0, None, q_bad, k,
                                      evidence=self._evidence(info), n_exact=self.n_exact - x0,
                                      min_clearance=worst), (bad[:1] if first_only else bad)
        res = CertifiedPathCheck(True, self.n_queries - n0, 0.0, n_exact=self.n_exact - x0, min_clearance=worst)
        self._certified_splines = [*self._certified_splines[-3:], (sp, res)]
        return res, bad

    def clearance_profile(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearance of each row of ``Q`` [m] (robot and attached objects vs the world, no
        padding: what ``CoalChecker.min_distance`` returns) and the index of the closest pair
        (-1 if there is no world pair; :meth:`pair_names` names it).

        One kernel call gives sphere lower and upper bounds on every pair's distance; coal is asked
        only about the pairs whose lower bound is below the best upper bound of that state (the
        pairs that can be the closest one): on convex hulls, and on the meshes where the hull
        distance is below ``CLEARANCE_EXACT_WITHIN`` (2 cm). Entries above that are the hull
        distance (a lower bound, within the hull's gap of coal's); the profile's minimum is
        always coal's exact mesh distance."""
        Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
        M = len(Q)
        out = np.full(M, np.inf)
        arg = np.full(M, -1, dtype=np.int64)
        world = np.flatnonzero(self._pw)
        if not len(world) or not M:
            return out, arg
        z = np.zeros((len(self._pa), self.robot.dof))
        lb, ub, _A = self._evaluate(Q, z, z)
        lbw, ubw = lb[:, world], ub[:, world]
        best_ub = ubw.min(axis=1)
        for m in range(M):
            cand = world[lbw[m] <= best_ub[m]]
            d = self._distances(Q[m], cand, CLEARANCE_EXACT_WITHIN)
            k = int(np.argmin(d))
            out[m], arg[m] = float(d[k]), int(cand[k])
        if M:  # the minimum itself is always coal's exact mesh distance
            m = int(np.argmin(out))
            cand = world[lbw[m] <= best_ub[m]]
            d = self._exact_raw(Q[m], cand)
            k = int(np.argmin(d))
            out[m], arg[m] = float(d[k]), int(cand[k])
        return out, arg

    def _evidence(self, info: dict) -> str:
        p = info.get("pair", -1)
        who = ""
        if p is not None and p >= 0:
            a, b = self._names[p]
            kind = "obstacle " if self._pw[p] else ""
            who = f"{a} vs {kind}{b!r}" if kind else f"{a} vs {b}"
        if info.get("reason") == "collision or contact":
            return (f"certified check: {who} clearance {info['clearance'] * 1000:.3f} mm "
                    f"(<= {self.touch_tolerance * 1000:g} mm) at s={info['s']:.4f} of the segment")
        return f"certified check: {info.get('reason', 'refused')}" + (f" (closest: {who})" if who else "")


class CertifiedChecker:
    """A checker that answers like ``inner`` but certifies whole segments (``segment_valid``) with
    a :class:`CertifiedValidator`: the OMPL motion validator and the shortcutter pick it up."""

    def __init__(self, inner: CollisionChecker, validator: CertifiedValidator | None = None) -> None:
        from dataclasses import replace

        self.inner = inner
        self.certified = validator if validator is not None else CertifiedValidator(inner)
        self.capabilities = replace(inner.capabilities, segment=True)

    def is_valid(self, q: np.ndarray) -> bool:
        return self.inner.is_valid(q)

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        return self.inner.is_valid_batch(Q)

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float | None = None) -> bool:
        """Certified: the whole segment, ends included (``resolution`` ignored)."""
        return self.certified.segment_valid(a, b)

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401 - everything else is the inner checker's
        if name in ("inner", "certified"):
            raise AttributeError(name)
        return getattr(self.inner, name)


def make_certified_checker(checker: CollisionChecker) -> CertifiedChecker:
    """``checker`` with certified segment checks; e.g. ``dataclasses.replace(problem,
    planning_checker=make_certified_checker(problem.planner_checker))`` plans with certified edges."""
    return CertifiedChecker(checker)


def certified_validator(problem: Any) -> CertifiedValidator:  # noqa: ANN401
    """The certified validator of a planning problem's (unpadded) checker, built anew; a
    :class:`~manipplan.planning.context.PlanningContext` keeps one per problem
    (``context.certified_validator``)."""
    return CertifiedValidator(problem.checker)


__all__ = ["CertifiedChecker", "CertifiedPathCheck", "CertifiedValidator", "MAX_CONFIGS", "TOUCH_TOLERANCE",
           "certified_validator", "make_certified_checker"]
