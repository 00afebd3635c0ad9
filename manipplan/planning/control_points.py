"""Control points: the covering spheres of the robot's links (from the sphere broadphase's model)
and their signed distances to the world's primitives, with gradients and point Jacobians; what
CHOMP's obstacle cost and the potential field's repulsion are computed on.

Obstacles are solid primitives with analytic signed distance and gradient (box, sphere,
cylinder, capsule; meshes as their local bounding box, as the broadphase does).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError

if TYPE_CHECKING:
    from ..robot import Robot
    from .problem import PlanningProblem

OB_BOX, OB_SPHERE, OB_CYLINDER, OB_CAPSULE = 0, 1, 2, 3  # as in collision._kernels


# --------------------------------------------------------------------------- signed distances
def primitive_sdf(kind: int, param: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (N,) of points ``x`` (N, 3), in the primitive's own frame, to the solid
    primitive (negative inside), and its gradient (N, 3) in that frame.

    ``param`` (3,) or per point (N, 3): box half extents; sphere (radius, -, -); cylinder /
    capsule (radius, half length, -) along local z. The gradient is a unit vector (one-sided on
    the medial set inside a box).
    """
    x = np.asarray(x, dtype=float)
    prm = np.broadcast_to(np.asarray(param, dtype=float), x.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        if kind == OB_BOX:
            sgn = np.where(x < 0.0, -1.0, 1.0)
            qd = np.abs(x) - prm
            out = np.maximum(qd, 0.0)
            no = np.linalg.norm(out, axis=1)
            inside = no <= 0.0
            g_out = sgn * out / np.where(inside, 1.0, no)[:, None]
            m = np.argmax(qd, axis=1)
            g_in = np.zeros_like(x)
            g_in[np.arange(len(x)), m] = sgn[np.arange(len(x)), m]
            d = np.where(inside, qd.max(axis=1), no)
            return d, np.where(inside[:, None], g_in, g_out)
        if kind == OB_SPHERE:
            n = np.linalg.norm(x, axis=1)
            g = np.where((n > 0)[:, None], x / np.where(n > 0, n, 1.0)[:, None], [0.0, 0.0, 1.0])
            return n - prm[:, 0], g
        if kind == OB_CYLINDER:
            r, h = prm[:, 0], prm[:, 1]
            rxy = np.hypot(x[:, 0], x[:, 1])
            ur = np.zeros_like(x)
            ok = rxy > 0
            ur[ok, 0] = x[ok, 0] / rxy[ok]
            ur[ok, 1] = x[ok, 1] / rxy[ok]
            ur[~ok, 0] = 1.0
            uz = np.zeros_like(x)
            uz[:, 2] = np.where(x[:, 2] < 0, -1.0, 1.0)
            dr = rxy - r
            dz = np.abs(x[:, 2]) - h
            a, b = np.maximum(dr, 0.0), np.maximum(dz, 0.0)
            n = np.hypot(a, b)
            outside = n > 0
            g_out = (a[:, None] * ur + b[:, None] * uz) / np.where(outside, n, 1.0)[:, None]
            g_in = np.where((dr > dz)[:, None], ur, uz)
            d = np.where(outside, n, np.maximum(dr, dz))
            return d, np.where(outside[:, None], g_out, g_in)
        if kind == OB_CAPSULE:
            r, h = prm[:, 0], prm[:, 1]
            v = x.copy()
            v[:, 2] = x[:, 2] - np.clip(x[:, 2], -h, h)
            n = np.linalg.norm(v, axis=1)
            g = np.where((n > 0)[:, None], v / np.where(n > 0, n, 1.0)[:, None], [1.0, 0.0, 0.0])
            return n - r, g
    raise PlanningError(f"unknown obstacle primitive code {kind}")


def _clearance_loop(C, pb, pk, kind, Tinv, param, radius, pad, d, g, near):  # noqa: ANN001, ANN202
    """Plain-loop clearance over (configuration, ball-obstacle pair); compiled with numba
    (:func:`_clearance_kernel`) when available. Same maths as :func:`primitive_sdf`."""
    N = C.shape[0]
    for n in range(N):
        for p in range(pb.shape[0]):
            b = pb[p]
            k = pk[p]
            px, py, pz = C[n, b, 0], C[n, b, 1], C[n, b, 2]
            x = Tinv[k, 0, 0] * px + Tinv[k, 0, 1] * py + Tinv[k, 0, 2] * pz + Tinv[k, 0, 3]
            y = Tinv[k, 1, 0] * px + Tinv[k, 1, 1] * py + Tinv[k, 1, 2] * pz + Tinv[k, 1, 3]
            z = Tinv[k, 2, 0] * px + Tinv[k, 2, 1] * py + Tinv[k, 2, 2] * pz + Tinv[k, 2, 3]
            t = kind[k]
            gx, gy, gz = 0.0, 0.0, 1.0
            if t == 0:  # box
                sx = -1.0 if x < 0 else 1.0
                sy = -1.0 if y < 0 else 1.0
                sz = -1.0 if z < 0 else 1.0
                qx, qy, qz = abs(x) - param[k, 0], abs(y) - param[k, 1], abs(z) - param[k, 2]
                ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
                no = math.sqrt(ox * ox + oy * oy + oz * oz)
                if no > 0.0:
                    sd = no
                    gx, gy, gz = sx * ox / no, sy * oy / no, sz * oz / no
                else:
                    if qx >= qy and qx >= qz:
                        sd, gx, gy, gz = qx, sx, 0.0, 0.0
                    elif qy >= qz:
                        sd, gx, gy, gz = qy, 0.0, sy, 0.0
                    else:
                        sd, gx, gy, gz = qz, 0.0, 0.0, sz
            elif t == 1:  # sphere
                nn = math.sqrt(x * x + y * y + z * z)
                sd = nn - param[k, 0]
                if nn > 0.0:
                    gx, gy, gz = x / nn, y / nn, z / nn
            elif t == 2:  # cylinder along z
                rxy = math.sqrt(x * x + y * y)
                urx, ury = (x / rxy, y / rxy) if rxy > 0.0 else (1.0, 0.0)
                uz = -1.0 if z < 0 else 1.0
                dr = rxy - param[k, 0]
                dz = abs(z) - param[k, 1]
                a, bb = max(dr, 0.0), max(dz, 0.0)
                nn = math.sqrt(a * a + bb * bb)
                if nn > 0.0:
                    sd = nn
                    gx, gy, gz = a * urx / nn, a * ury / nn, bb * uz / nn
                elif dr > dz:
                    sd, gx, gy, gz = dr, urx, ury, 0.0
                else:
                    sd, gx, gy, gz = dz, 0.0, 0.0, uz
            else:  # capsule along z
                hz = param[k, 1]
                zc = min(max(z, -hz), hz)
                vz = z - zc
                nn = math.sqrt(x * x + y * y + vz * vz)
                sd = nn - param[k, 0]
                if nn > 0.0:
                    gx, gy, gz = x / nn, y / nn, vz / nn
                else:
                    gx, gy, gz = 1.0, 0.0, 0.0
            sd = sd - radius[b] - pad
            if sd < d[n, b]:
                d[n, b] = sd
                near[n, b] = k
                # world gradient: R gl, with R = Tinv[:3, :3]^T
                g[n, b, 0] = Tinv[k, 0, 0] * gx + Tinv[k, 1, 0] * gy + Tinv[k, 2, 0] * gz
                g[n, b, 1] = Tinv[k, 0, 1] * gx + Tinv[k, 1, 1] * gy + Tinv[k, 2, 1] * gz
                g[n, b, 2] = Tinv[k, 0, 2] * gx + Tinv[k, 1, 2] * gy + Tinv[k, 2, 2] * gz


_KERNEL: list[Any] = []


def _clearance_kernel() -> Any:
    """:func:`_clearance_loop` compiled with numba (cached on disk), or None without numba."""
    if not _KERNEL:
        try:
            import numba  # noqa: F401

            from .._numba import njit

            _KERNEL.append(njit(cache=True, nogil=True)(_clearance_loop))
        except ImportError:  # pragma: no cover - numba is a dependency of the fast checker
            _KERNEL.append(None)
    return _KERNEL[0]


# --------------------------------------------------------------------------- control points
class ControlPoints:
    """Spheres on the robot (centre in a Pinocchio joint frame, radius) and the world obstacles
    each is checked against, with signed distances, gradients and point Jacobians.

    Built from a :class:`~manipplan.collision.fast.FastCoalChecker` (its covering balls and its
    obstacle table, which already holds meshes as bounding boxes and skips allowed pairs).
    """

    def __init__(self, robot: Robot, checker: Any) -> None:
        m = checker.model
        bodies = checker.bodies
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.joint = np.asarray(m.b_joint, dtype=int)
        self.local = np.asarray(m.b_local, dtype=float)
        self.radius = np.asarray(m.b_r, dtype=float)
        self.pad = float(checker.scene.padding)
        side = [i for i, b in enumerate(bodies) if b.kind != "world"]
        world = [i for i, b in enumerate(bodies) if b.kind == "world"]
        self.owner = [""] * len(self.radius)
        for g, i in enumerate(side):
            for b in range(int(m.g_b0[g]), int(m.g_b1[g])):
                self.owner[b] = bodies[i].owner
        self.obstacle_names = [bodies[i].name for i in world]
        self.kind = np.asarray(m.otype, dtype=int)
        self.T = np.array([np.linalg.inv(T) for T in m.oinv]).reshape(-1, 4, 4)  # world <- obstacle
        self.param = np.asarray(m.oparam, dtype=float).reshape(-1, 3)
        per: list[set[int]] = [set() for _ in world]
        for g, k in zip(np.asarray(m.wp_g), np.asarray(m.wp_k), strict=True):
            per[int(k)].update(range(int(m.g_b0[g]), int(m.g_b1[g])))
        self.pairs = [(k, np.array(sorted(s), dtype=int)) for k, s in enumerate(per) if s]
        # the same as flat (ball, obstacle) pairs grouped by primitive kind, for one call per kind
        pb = np.concatenate([idx for _k, idx in self.pairs]) if self.pairs else np.zeros(0, dtype=int)
        pk = np.concatenate([np.full(len(idx), k) for k, idx in self.pairs]) if self.pairs else pb.copy()
        self._by_kind = []
        for kind in np.unique(self.kind[pk]) if len(pk) else []:
            sel = self.kind[pk] == kind
            b_, k_ = pb[sel], pk[sel]
            self._by_kind.append((int(kind), b_, k_, self.T[k_, :3, :3].copy(), self.T[k_, :3, 3].copy(),
                                  self.param[k_].copy()))
        self._n_obstacles = len(self.obstacle_names)
        self._pb, self._pk = pb.astype(np.int64), pk.astype(np.int64)
        self._Tinv = np.ascontiguousarray(np.asarray(m.oinv, dtype=float).reshape(-1, 4, 4))
        self._kind64 = self.kind.astype(np.int64)
        self._param_c = np.ascontiguousarray(self.param)
        self.use_kernel = True  # False: the numpy path (tests compare the two)
        self.idx_v = np.array([j.idx_v for j in robot.joints], dtype=int)
        # forward-kinematics tables (constant placements, joint axes), as the broadphase kernel
        # uses them: joints outside the group are folded into constant placements
        from ..collision.fast import kinematic_arrays

        self._parents, self._jplace, self._jtype, self._jaxis, self._jq = kinematic_arrays(robot)
        self._gj = np.array([robot.model.getJointId(n) for n in robot.joint_names], dtype=int)
        # support[b, c] = 1 if group joint c moves ball b (is its joint or an ancestor of it)
        self._support = np.zeros((self.n, robot.dof))
        for b in range(self.n):
            j = int(self.joint[b])
            while j > 0:
                if self._jtype[j] != 0:
                    self._support[b, int(self._jq[j])] = 1.0
                j = int(self._parents[j])
        needed: set[int] = set()
        for j in set(self.joint.tolist()) | set(self._gj.tolist()):
            while j > 0:
                needed.add(int(j))
                j = int(self._parents[j])
        self._fk_order = sorted(needed)  # parents come before children in Pinocchio's numbering

    @property
    def n(self) -> int:
        return len(self.radius)

    def joint_placements(self, Q: np.ndarray) -> np.ndarray:
        """World placements (N, njoints, 4, 4) of the Pinocchio joints at ``Q`` (N, dof),
        vectorised over the configurations (joints no ball depends on are left unset)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        N = len(Q)
        oMi = np.empty((N, len(self._parents), 4, 4))
        oMi[:, 0] = np.eye(4)
        for j in self._fk_order:
            P = oMi[:, self._parents[j]] @ self._jplace[j]
            t = self._jtype[j]
            if t == 1:  # revolute about jaxis: P <- P @ Rot(axis, q)
                x, y, z = self._jaxis[j]
                th = Q[:, self._jq[j]]
                c, s_, C = np.cos(th), np.sin(th), 1.0 - np.cos(th)
                Rm = np.empty((N, 3, 3))
                Rm[:, 0, 0] = c + x * x * C
                Rm[:, 0, 1] = x * y * C - z * s_
                Rm[:, 0, 2] = x * z * C + y * s_
                Rm[:, 1, 0] = y * x * C + z * s_
                Rm[:, 1, 1] = c + y * y * C
                Rm[:, 1, 2] = y * z * C - x * s_
                Rm[:, 2, 0] = z * x * C - y * s_
                Rm[:, 2, 1] = z * y * C + x * s_
                Rm[:, 2, 2] = c + z * z * C
                P[:, :3, :3] = P[:, :3, :3] @ Rm
            elif t == 2:  # prismatic along jaxis
                P[:, :3, 3] += np.einsum("nij,j->ni", P[:, :3, :3], self._jaxis[j]) * Q[:, self._jq[j], None]
            oMi[:, j] = P
        return oMi

    def centres(self, oMi: np.ndarray) -> np.ndarray:
        """Ball centres (N, B, 3) from joint placements (N, njoints, 4, 4)."""
        Mb = oMi[:, self.joint]
        return np.einsum("nbij,bj->nbi", Mb[:, :, :3, :3], self.local) + Mb[:, :, :3, 3]

    def point_jacobians(self, oMi: np.ndarray, C: np.ndarray, n: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Translational Jacobians (M, 3, dof) of the ball centres ``C[n, b]`` (index arrays).

        The column of a supporting revolute joint with world axis ``a`` through ``o`` is
        ``a x (p - o)`` (prismatic: ``a``): the translational part of Pinocchio's world-aligned
        point Jacobian (:meth:`kinematics_pinocchio` computes that, for the tests)."""
        Mg = oMi[n][:, self._gj]  # (M, dof, 4, 4)
        A = np.einsum("mcij,cj->mci", Mg[:, :, :3, :3], self._jaxis[self._gj])
        r = C[n, b][:, None, :] - Mg[:, :, :3, 3]  # (M, dof, 3)
        cols = np.cross(A, r)
        prism = self._jtype[self._gj] == 2
        if prism.any():
            cols[:, prism] = A[:, prism]
        return np.swapaxes(cols, 1, 2) * self._support[b][:, None, :]

    def kinematics(self, Q: np.ndarray, jacobians: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Ball centres (N, B, 3) in the world at the configurations ``Q`` (N, dof), and (if
        asked) their translational Jacobians (N, B, 3, dof) w.r.t. the group joints."""
        oMi = self.joint_placements(Q)
        C = self.centres(oMi)
        if not jacobians:
            return C, None
        N = len(C)
        n, b = np.divmod(np.arange(N * self.n), self.n)
        return C, self.point_jacobians(oMi, C, n, b).reshape(N, self.n, 3, self.robot.dof)

    def kinematics_pinocchio(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference for :meth:`kinematics` at one configuration: centres (B, 3) and Jacobians
        (B, 3, dof) from Pinocchio (``getJointJacobian`` in LOCAL_WORLD_ALIGNED at each ball's
        joint, shifted to the ball centre: ``J_p = J_lin - [p - o]x J_ang``)."""
        import pinocchio as pin

        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, self.robot.to_pin(np.asarray(q, dtype=float)))
        C = np.empty((self.n, 3))
        J = np.empty((self.n, 3, self.robot.dof))
        for b in range(self.n):
            j = int(self.joint[b])
            M = data.oMi[j]
            C[b] = M.rotation @ self.local[b] + M.translation
            J6 = pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)[:, self.idx_v]
            r = C[b] - M.translation
            skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
            J[b] = J6[:3] - skew @ J6[3:]
        return C, J

    def clearance(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For ball centres ``C`` (..., B, 3): signed clearance d (..., B) of each ball to its
        nearest checked obstacle (sphere surface, minus padding; inf if none), the gradient of d
        w.r.t. the centre (..., B, 3), and the index of that obstacle (-1 if none)."""
        shape = C.shape[:-1]
        Cf = np.ascontiguousarray(np.asarray(C, dtype=float).reshape(-1, self.n, 3))
        N, M = len(Cf), self._n_obstacles
        kern = _clearance_kernel() if self.use_kernel else None
        if kern is not None:
            d = np.full((N, self.n), np.inf)
            g = np.zeros((N, self.n, 3))
            near = np.full((N, self.n), -1, dtype=np.int64)
            if len(self._pb):
                kern(Cf, self._pb, self._pk, self._kind64, self._Tinv, self._param_c, self.radius,
                     self.pad, d, g, near)
            return d.reshape(shape), g.reshape(*shape, 3), near.reshape(shape)
        D = np.full((N, self.n, max(M, 1)), np.inf)
        Gw = np.zeros((N, self.n, max(M, 1), 3))
        for kind, b_, k_, R, t, prm in self._by_kind:
            xl = np.einsum("npj,pji->npi", Cf[:, b_, :] - t, R)  # R^T (p - t), per pair
            sd, gl = primitive_sdf(kind, np.broadcast_to(prm, xl.shape).reshape(-1, 3), xl.reshape(-1, 3))
            D[:, b_, k_] = sd.reshape(N, len(b_)) - self.radius[b_] - self.pad
            Gw[:, b_, k_] = np.einsum("pij,npj->npi", R, gl.reshape(N, len(b_), 3))
        near = np.argmin(D, axis=2)
        d = np.take_along_axis(D, near[..., None], axis=2)[..., 0]
        g = np.take_along_axis(Gw, near[..., None, None], axis=2)[:, :, 0]
        near = np.where(np.isfinite(d), near, -1)
        return d.reshape(shape), g.reshape(*shape, 3), near.reshape(shape)

    def nearest(self, q: np.ndarray) -> tuple[float, str, str]:
        """(clearance [m], ball owner, obstacle name) of the ball closest to an obstacle at q."""
        C, _ = self.kinematics(q[None], jacobians=False)
        d, _g, near = self.clearance(C[0])
        if not np.isfinite(d).any():
            return math.inf, "", ""
        b = int(np.argmin(d))
        return float(d[b]), self.owner[b], self.obstacle_names[int(near[b])]


def control_points(problem: PlanningProblem) -> ControlPoints:
    """The control points of ``problem`` against its planning checker's scene (with its
    padding). Built anew on each call: a :class:`~manipplan.planning.context.PlanningContext`
    keeps one per problem (``context.control_points``)."""
    from ..collision.fast import FastCoalChecker

    pc = problem.planner_checker
    try:  # the fast checker, or a proxy of one (e.g. the singularity guard), has the spheres
        has = hasattr(getattr(pc, "model", None), "b_joint")
        src = pc if has else FastCoalChecker(problem.robot, pc.scene)
    except Exception as exc:  # numba missing, or an unsupported joint type
        raise PlanningError(f"the control-point spheres need the fast coal checker: {exc}") from exc
    return ControlPoints(problem.robot, src)
