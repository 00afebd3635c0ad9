"""The tables of the certified check, built once per checker: which pairs are checked, and the
coefficients of the motion bound (how far a body's points can move per radian of each joint).

* ``_axis_bounds`` (``r_max``): a configuration-independent bound on the distance of a body's
  points from each ancestor group joint's axis, from the kinematic tree (perpendicular offset of
  the next joint, link lengths down to the body, the body's extent); cached per robot.
* :func:`build_tables`: the world pairs (robot / attached body vs obstacle, padded) and self
  pairs of the checker, with the per-pair joint masks, the constant bound ``Wmax`` and the
  quadratic term ``Qm`` of the local bound (see :mod:`manipplan.collision.certified`).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

_R_MAX_CACHE: dict[tuple, np.ndarray] = {}  # per kinematic tables and side bodies
# build_tables' pairs and coefficients, per robot structure, bodies and checked pairs: every MoveIt
# problem of one robot builds its checker anew, with the same pairs unless its scene differs in
# its objects or allowed collisions (the obstacles' poses are only in ``args``, made each time)
_TABLES_CACHE: dict[tuple, PairTables] = {}
_TABLES_MAX = 64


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


def _axis_bounds(src: Any, side: list[int], jgroup: dict[int, int], anc: np.ndarray) -> np.ndarray:  # noqa: ANN401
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


@dataclass(frozen=True, eq=False)
class PairTables:
    """The checked pairs and their motion-bound coefficients (P pairs: world pairs, then self pairs).

    ``pa``: side-body index of each pair; ``pb``: obstacle index (world pair) or the other side
    body; ``pw``: world pair?; ``pad`` [m] scene padding of the pair; ``pin_idx``: the pair in
    the geometry model; ``names``: owner names; ``no_ub``: pairs with no sphere upper bound (mesh
    obstacles are bounding boxes in the kernel); ``mask_a``/``mask_b`` (P, dof): joints moving
    each body relative to the other; ``Wmax`` (P, dof) the constant bound's coefficients,
    ``Qm`` (P, dof, dof) the quadratic term's; ``r_max`` (side bodies, dof) [m]; ``args``: the
    kinematic and pair tables in the compiled kernel's argument order."""

    gj: np.ndarray
    anc: np.ndarray
    pa: np.ndarray
    pb: np.ndarray
    pw: np.ndarray
    pad: np.ndarray
    pin_idx: np.ndarray
    names: list[tuple[str, str]]
    no_ub: np.ndarray
    mask_a: np.ndarray
    mask_b: np.ndarray
    Wmax: np.ndarray
    Qm: np.ndarray
    r_max: np.ndarray
    args: tuple


def _ancestors(src: Any, side: list[int], jgroup: dict[int, int]) -> np.ndarray:  # noqa: ANN401
    """(side bodies, dof): the group joints among the ancestors-or-self of each side body's
    moving joint."""
    parents = src.model.parents
    anc = np.zeros((len(side), src.robot.dof), dtype=bool)
    for n, g in enumerate(side):
        j = src.bodies[g].moving_joint
        while j > 0:
            if j in jgroup:
                anc[n, jgroup[j]] = True
            j = int(parents[j])
    return anc


def _cached_axis_bounds(src: Any, side: list[int], jgroup: dict[int, int], anc: np.ndarray) -> np.ndarray:  # noqa: ANN401
    """:func:`_axis_bounds`, shared by every problem of the same robot (and attached objects):
    it depends on the kinematic tables and the side bodies only."""
    robot, gm, m, bodies = src.robot, src.geom_model, src.model, src.bodies
    key = (m.parents.tobytes(), m.jplace.tobytes(), m.jtype.tobytes(), m.jaxis.tobytes(),
           tuple(float(x) for x in robot.lower) + tuple(float(x) for x in robot.upper),
           tuple((bodies[g].name, bodies[g].kind, bodies[g].moving_joint) for g in side),
           np.array([np.asarray(gm.geometryObjects[g].placement.homogeneous) for g in side]).tobytes())
    r_max = _R_MAX_CACHE.get(key)
    if r_max is None:
        r_max = _axis_bounds(src, side, jgroup, anc)
        if len(_R_MAX_CACHE) > 64:
            _R_MAX_CACHE.clear()
        _R_MAX_CACHE[key] = r_max
    return r_max


def _pairs_array(pairs: Any) -> np.ndarray:  # noqa: ANN401 - an iterable of index pairs
    """(n, 2) int64 array of index pairs (np.fromiter: ~4x faster than np.array on tuples)."""
    return np.fromiter(itertools.chain.from_iterable(pairs), dtype=np.int64).reshape(-1, 2)


def _pair_lists(src: Any, sidx: dict[int, int], oidx: dict[int, int]) -> tuple[  # noqa: ANN401
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[tuple[str, str]]]:
    """Per checked pair (world pairs, then self pairs): side body, other body, world?, padding,
    index in the geometry model (arrays), owner names (a list)."""
    bodies = src.bodies
    nb = len(bodies)
    # pin's index of each collision pair of the checker's geometry model (either order)
    lut = np.full((nb, nb), -1, dtype=np.int64)
    info = _pairs_array((i, j) for i, j, _w in src._pair_info)
    lut[info[:, 0], info[:, 1]] = lut[info[:, 1], info[:, 0]] = np.arange(len(info))
    is_world = np.array([b.kind == "world" for b in bodies], dtype=bool)
    local = np.full(nb, -1, dtype=np.int64)  # side-body or obstacle index of each body
    for g, n in sidx.items():
        local[g] = n
    for g, n in oidx.items():
        local[g] = n
    W = _pairs_array(src.world_pairs)
    S = _pairs_array(src.self_pairs)
    flip = is_world[W[:, 0]]
    a = np.where(flip, W[:, 1], W[:, 0])
    o = np.where(flip, W[:, 0], W[:, 1])
    cat = np.concatenate
    pa = cat([local[a], local[S[:, 0]]])
    pb = cat([local[o], local[S[:, 1]]])
    pw = cat([np.ones(len(W), dtype=bool), np.zeros(len(S), dtype=bool)])
    pad = cat([np.full(len(W), float(src.scene.padding)), np.zeros(len(S))])
    pin_idx = cat([lut[W[:, 0], W[:, 1]], lut[S[:, 0], S[:, 1]]])
    if (pin_idx < 0).any():
        raise ValueError("a checked pair is not a collision pair of the checker's geometry model")
    owner = [b.owner for b in bodies]
    names = list(zip([owner[i] for i in cat([a, S[:, 0]]).tolist()],
                     [owner[j] for j in cat([o, S[:, 1]]).tolist()], strict=True))
    return pa, pb, pw, pad, pin_idx, names


def build_tables(src: Any) -> PairTables:  # noqa: ANN401 - broadphase.SphereBroadphaseChecker
    """The pair and motion-bound tables of the sphere checker ``src`` (its robot, scene, pairs)."""
    robot, m, bodies = src.robot, src.model, src.bodies
    side = [i for i, b in enumerate(bodies) if b.kind != "world"]
    world = [i for i, b in enumerate(bodies) if b.kind == "world"]
    sidx = {g: n for n, g in enumerate(side)}
    oidx = {g: n for n, g in enumerate(world)}
    model = robot.model
    gj = np.array([model.getJointId(n) for n in robot.joint_names], dtype=np.int64)
    jgroup = {int(j): i for i, j in enumerate(gj)}
    anc = _ancestors(src, side, jgroup)
    r_max = _cached_axis_bounds(src, side, jgroup, anc)
    kinds = {o.name: o.shape.kind for o in src.scene.obstacles}
    key = (gj.tobytes(), m.parents.tobytes(), anc.tobytes(), r_max.tobytes(), tuple(bodies), tuple(src._pair_info),
           tuple(src.world_pairs), tuple(src.self_pairs), float(src.scene.padding),
           tuple(kinds.get(bodies[g].name) == "mesh" for g in world))
    hit = _TABLES_CACHE.get(key)
    if hit is None:
        hit = _pair_tables(src, side, world, sidx, oidx, gj, anc, r_max, kinds)
        if len(_TABLES_CACHE) >= _TABLES_MAX:
            _TABLES_CACHE.clear()
        _TABLES_CACHE[key] = hit
    # the sphere model's arrays of this checker (its obstacles' poses) with the cached pairs
    args = (m.parents, m.jplace, m.jtype, m.jaxis, m.jq, m.b_joint, m.b_local, m.b_r,
            m.g_b0, m.g_b1, m.otype, m.oinv, m.oparam, hit.pa, hit.pb, hit.pw, hit.gj, hit.anc)
    return dataclasses.replace(hit, args=args)


def _pair_tables(src: Any, side: list[int], world: list[int], sidx: dict[int, int], oidx: dict[int, int],  # noqa: ANN401
                 gj: np.ndarray, anc: np.ndarray, r_max: np.ndarray, kinds: dict[str, str]) -> PairTables:
    """:func:`build_tables` without the kernel's arguments (``args`` empty), shared by every checker
    with the same robot, bodies and pairs: its coefficient arrays read-only."""
    robot, m, bodies = src.robot, src.model, src.bodies
    dof = robot.dof
    model = robot.model
    # descendant relation between group joints on each body's chain (for the quadratic bound)
    depth = np.zeros(model.njoints, dtype=int)
    for j in range(1, model.njoints):
        depth[j] = depth[m.parents[j]] + 1
    gdepth = depth[gj]
    below = gdepth[None, :] > gdepth[:, None]  # below[i, k]: k deeper than i
    pa, pb, pw, pad, pin_idx, names = _pair_lists(src, sidx, oidx)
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
    anc = np.ascontiguousarray(anc)
    # mesh obstacles are bounding boxes in the kernel: no sphere upper bound for their pairs
    mesh_obs = np.array([kinds.get(bodies[g].name) == "mesh" for g in world] + [False], dtype=bool)
    no_ub = pw_ & mesh_obs[np.where(pw_, pb_, len(world))]
    t = PairTables(gj=gj, anc=anc, pa=pa_, pb=pb_, pw=pw_, pad=np.array(pad, dtype=float),
                   pin_idx=np.array(pin_idx, dtype=np.int64), names=names, no_ub=no_ub,
                   mask_a=mask_a.astype(float), mask_b=mask_b.astype(float), Wmax=Wmax, Qm=Qm,
                   r_max=np.array(r_max), args=())
    for x in (t.pad, t.pin_idx, t.no_ub, t.mask_a, t.mask_b, t.Wmax, t.Qm, t.r_max):
        x.setflags(write=False)  # (the kernel's arguments among them stay writable: numba's types)
    return t
