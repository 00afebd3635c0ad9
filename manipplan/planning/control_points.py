"""Control points: the covering spheres of the robot's links and their signed distances to the
world's primitives, with gradients and point Jacobians; what CHOMP's obstacle cost and the
potential field's repulsion are computed on.

One geometry core: the spheres are the sphere broadphase's (``SphereBroadphaseChecker.model``),
the joint placements come from its compiled FK and the distances from its primitive SDF
(:mod:`manipplan.collision._kernels`: ``fk_batch``, ``sphere_clearance``,
``primitive_sdf_batch``), the same code the broadphase and the certified check run.
Obstacles are solid primitives (box, sphere, cylinder, capsule; meshes as their local bounding
box, as the broadphase does)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .._arrays import unique_sorted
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
    the medial set inside a box). The compiled SDF the broadphase and the certified check use
    (``collision._kernels._primitive_sd_grad``), over an array of points.
    """
    from ..collision import _kernels

    if kind not in (OB_BOX, OB_SPHERE, OB_CYLINDER, OB_CAPSULE):
        raise PlanningError(f"unknown obstacle primitive code {kind}")
    x = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, 3))
    prm = np.ascontiguousarray(np.broadcast_to(np.asarray(param, dtype=float), x.shape))
    d = np.empty(len(x))
    g = np.empty((len(x), 3))
    _kernels.primitive_sdf_batch(int(kind), prm, x, d, g)
    return d, g


# --------------------------------------------------------------------------- control points
class ControlPoints:
    """Spheres on the robot (centre in a Pinocchio joint frame, radius) and the world obstacles
    each is checked against, with signed distances, gradients and point Jacobians.

    Built from a :class:`~manipplan.collision.broadphase.SphereBroadphaseChecker` (its covering balls and its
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
        for kind in unique_sorted(self.kind[pk]) if len(pk) else []:
            sel = self.kind[pk] == kind
            b_, k_ = pb[sel], pk[sel]
            self._by_kind.append((int(kind), b_, k_, self.T[k_, :3, :3].copy(), self.T[k_, :3, 3].copy(),
                                  self.param[k_].copy()))
        self._n_obstacles = len(self.obstacle_names)
        self._pb, self._pk = pb.astype(np.int64), pk.astype(np.int64)
        self._Tinv = np.ascontiguousarray(np.asarray(m.oinv, dtype=float).reshape(-1, 4, 4))
        self._kind64 = self.kind.astype(np.int64)
        self._param_c = np.ascontiguousarray(self.param)
        self.use_kernel = True  # False: per-primitive-kind numpy assembly (tests compare the two)
        self.idx_v = np.array([j.idx_v for j in robot.joints], dtype=int)
        # forward-kinematics tables (constant placements, joint axes), as the broadphase kernel
        # uses them: joints outside the group are folded into constant placements
        from ..collision.broadphase import kinematic_arrays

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

    @property
    def n(self) -> int:
        return len(self.radius)

    def joint_placements(self, Q: np.ndarray) -> np.ndarray:
        """World placements (N, njoints, 4, 4) of the Pinocchio joints at ``Q`` (N, dof): the
        broadphase's compiled FK (``collision._kernels.fk_batch``), over the configurations."""
        from ..collision import _kernels

        Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
        return _kernels.fk_batch(Q, self._parents, self._jplace, self._jtype, self._jaxis, self._jq)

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
            J[b] = J6[:3] - pin.skew(C[b] - M.translation) @ J6[3:]
        return C, J

    def clearance(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For ball centres ``C`` (..., B, 3): signed clearance d (..., B) of each ball to its
        nearest checked obstacle (sphere surface, minus padding; inf if none), the gradient of d
        w.r.t. the centre (..., B, 3), and the index of that obstacle (-1 if none)."""
        shape = C.shape[:-1]
        Cf = np.ascontiguousarray(np.asarray(C, dtype=float).reshape(-1, self.n, 3))
        N, M = len(Cf), self._n_obstacles
        if self.use_kernel:
            from ..collision import _kernels

            d = np.full((N, self.n), np.inf)
            g = np.zeros((N, self.n, 3))
            near = np.full((N, self.n), -1, dtype=np.int64)
            if len(self._pb):
                _kernels.sphere_clearance(Cf, self._pb, self._pk, self._kind64, self._Tinv, self._param_c,
                                          self.radius, self.pad, d, g, near)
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
    from ..collision.broadphase import SphereBroadphaseChecker

    pc = problem.planner_checker
    try:  # the fast checker, or a proxy of one (e.g. the singularity guard), has the spheres
        has = hasattr(getattr(pc, "model", None), "b_joint")
        src = pc if has else SphereBroadphaseChecker(problem.robot, pc.scene)
    except Exception as exc:  # numba missing, or an unsupported joint type
        raise PlanningError(f"the control-point spheres need the fast coal checker: {exc}") from exc
    return ControlPoints(problem.robot, src)
