"""Self pairs proven never in collision, so the sphere broadphase need not test them.

A robot's SRDF disables the pairs its author found never colliding (by sampling). Some pairs it
leaves on can still be proven free: when exactly one revolute group joint moves one body relative
to the other, their relative pose is a function of that joint alone, and the distance of their
convex hulls (which hold the bodies) is Lipschitz in it, with constant L = how far the moving
body reaches from the joint's axis. A bisection of the joint's range, each interval cleared when
the hulls' distance at its middle exceeds L times half its width (plus a tolerance), proves the
pair apart at every value, or gives up. Pairs proven so are left out of the broadphase's pairs
(:func:`manipplan.collision.sphere_model.build_sphere_model`): its verdicts are unchanged (they
could never be "collision"), and no state pays for them. Example: the MBM UR5's wrist_2 link and
the force-torque sensor on the flange, whose hulls come within millimetres at every state and
cost a coal query per state. Results are cached per process (robot, held joint values, bodies).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .base import moving_ancestor

if TYPE_CHECKING:
    from .coal_backend import CoalChecker

TOL = 1e-5  # [m] the hulls must stay this far apart (GJK's tolerance is 1e-6)
MAX_EVALS = 2000  # distance queries per pair before giving up (the pair is then tested as usual)
MIN_WIDTH = 1e-6  # [rad] an interval this narrow not cleared: the hulls (nearly) touch there
_CACHE: dict[tuple, bool] = {}


def _one_joint_between(checker: CoalChecker, i: int, j: int) -> tuple[int, int, int] | None:
    """(the group joint, the body below it, the body above) when exactly one group joint moves
    body j relative to body i (or i relative to j), revolute with one coordinate; else None."""
    robot, bodies = checker.robot, checker.bodies
    model = robot.model
    mi, mj = bodies[i].moving_joint, bodies[j].moving_joint

    def moving_parent(k: int) -> int:
        return moving_ancestor(robot, int(model.parents[k])) if k > 0 else -1

    if mj > 0 and moving_parent(mj) == mi:
        k, low, up = mj, j, i
    elif mi > 0 and moving_parent(mi) == mj:
        k, low, up = mi, i, j
    else:
        return None
    jm = model.joints[k]
    if jm.nv != 1 or not (jm.shortname().startswith("JointModelR")):
        return None  # prismatic, or several coordinates
    return k, low, up


def proven_apart(checker: CoalChecker, i: int, j: int) -> bool:
    """True when self pair (i, j) of ``checker`` is proven never in collision (see the module
    docstring); False when it cannot be (it is then checked as usual)."""
    b = checker.bodies
    if b[i].kind != "robot" or b[j].kind != "robot":
        return False
    found = _one_joint_between(checker, i, j)
    if found is None:
        return False
    robot = checker.robot
    key = (robot.name, getattr(robot, "urdf_path", ""), robot._q_ref.tobytes(), b[i].name, b[j].name)
    hit = _CACHE.get(key)
    if hit is None:
        hit = _prove(checker, i, j, *found)
        if len(_CACHE) > 4096:
            _CACHE.clear()
        _CACHE[key] = hit
    return hit


def _prove(checker: CoalChecker, i: int, j: int, k: int, low: int, up: int) -> bool:
    import coal
    import pinocchio as pin

    from .meshes import convex_hull

    robot, gm = checker.robot, checker.geom_model
    model = robot.model
    gi = list(robot.joint_names).index(model.names[k])
    lo, hi = float(robot.lower[gi]), float(robot.upper[gi])
    if robot.continuous[gi] or not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = -math.pi, math.pi
    pair = gm.findCollisionPair(pin.CollisionPair(min(i, j), max(i, j)))
    margin = float(checker.geom_data.collisionRequests[pair].security_margin) if pair < len(gm.collisionPairs) else 0.0
    try:
        hull = {g: convex_hull(gm.geometryObjects[g].geometry) for g in (i, j)}
    except ValueError:  # a mesh qhull cannot hull
        return False
    data = model.createData()
    q = np.array(robot.home, dtype=float)

    def placed(x: float) -> dict[int, coal.Transform3s]:
        q[gi] = x
        pin.forwardKinematics(model, data, robot.to_pin(q))
        out = {}
        for g in (i, j):
            go = gm.geometryObjects[g]
            M = data.oMi[int(go.parentJoint)] * go.placement
            out[g] = coal.Transform3s(M.rotation, M.translation)
        return out

    # L: how far the moving body's points reach from the joint's axis (the same at every value of
    # the joint): its hull's vertices, or a primitive's bounding sphere
    T = placed(0.5 * (lo + hi))
    Mk = data.oMi[k]
    S = np.asarray(data.joints[k].S).reshape(6, -1)[:, 0]
    axis = np.asarray(Mk.rotation) @ (S[3:] / np.linalg.norm(S[3:]))
    o = np.asarray(Mk.translation)
    g_low, Tl = hull[low], T[low]
    R, t = np.asarray(Tl.getRotation()), np.asarray(Tl.getTranslation())
    if hasattr(g_low, "points"):
        P = np.asarray(g_low.points(), dtype=float).reshape(-1, 3) @ R.T + t
        L = float(np.linalg.norm(np.cross(P - o, axis), axis=1).max())
    else:
        g_low.computeLocalAABB()
        c = R @ np.asarray(g_low.aabb_center, dtype=float) + t
        L = float(np.linalg.norm(np.cross(c - o, axis))) + float(g_low.aabb_radius)
    L = L * (1.0 + 1e-9) + 1e-9
    req = coal.DistanceRequest()
    evals = 0
    todo = [(lo, hi)]
    while todo:
        u, w = todo.pop()
        m = 0.5 * (u + w)
        T = placed(m)
        res = coal.DistanceResult()
        d = coal.distance(hull[i], T[i], hull[j], T[j], req, res) - margin
        evals += 1
        if not (d > TOL) or evals > MAX_EVALS:
            return False  # (nearly) touching at m, or too fine to decide
        if d - L * 0.5 * (w - u) > TOL:
            continue  # apart on the whole interval
        if w - u < MIN_WIDTH:
            return False
        todo += [(u, m), (m, w)]
    return True
