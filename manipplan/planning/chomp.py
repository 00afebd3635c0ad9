"""CHOMP-style trajectory optimisation (Ratliff et al., "CHOMP: Gradient optimization
techniques for efficient motion planning", ICRA 2009).

The trajectory is ``K`` joint-space waypoints ``xi`` (K, dof) between the fixed start and goal,
on a uniform time grid ``dt = 1 / (K + 1)`` over [0, 1]. The objective is

    U(xi) = U_smooth + lambda * U_obs
    U_smooth = 1/2 * integral |xi'(t)|^2 dt      = 1 / (2 dt) * sum_k |xi_{k+1} - xi_k|^2
    U_obs    = integral sum_b c(d_b(xi(t))) dt  = dt * sum_k sum_b c(d_b(xi_k))
               (times |x_b'(t)|, the workspace speed of the ball, with ``velocity_weighting``)

where ``b`` runs over the *control points*: the covering spheres of the robot's collision meshes
(and attached objects) that the fast coal checker builds (``FastCoalChecker.model``: centre in
its joint frame, radius). ``d_b`` is the signed distance from ball ``b`` to the nearest world
obstacle it is checked against (allowed-collision pairs are skipped), minus the checker's
padding; obstacles are solid primitives with analytic signed distance and gradient (box, sphere,
cylinder, capsule; meshes as their local bounding box, as the broadphase does). ``c`` is CHOMP's
cost: 0 for d > eps, (eps - d)^2 / (2 eps) for 0 <= d <= eps, eps / 2 - d for d < 0.

The gradient of the ball cost is mapped to joint space through the Pinocchio Jacobian of the
ball centre (world-aligned joint Jacobian shifted to the point: ``J_p = J_lin + J_ang x (p - o)``).
The update is CHOMP's covariant step ``xi <- xi - eta * M^-1 grad U`` with the smoothness metric
``M = A / dt`` (A = tridiag(-1, 2, -1), inverted once), so the smoothness part is exactly
``eta * (xi - straight line)``; the step is capped at ``max_step`` rad per waypoint and
projected onto the joint limits.

The balls cover the link meshes (conservative) and self-collision is not in the objective, so
the optimiser never decides validity: iterates are checked densely with the problem's planning
checker at ``settings.resolution`` and only a checked iterate is ever returned as valid.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from .problem import Status
from .protocol import PlannerOutput

if TYPE_CHECKING:
    from ..collision.base import CollisionChecker
    from ..paths import PathCheck
    from ..robot import Robot
    from .context import PlanningContext
    from .problem import PlanningProblem


OB_BOX, OB_SPHERE, OB_CYLINDER, OB_CAPSULE = 0, 1, 2, 3  # as in collision._kernels
# Dense checks of iterates (the optimiser's objective never decides validity). The objective
# falls monotonically, so the final iterate of an attempt is always checked; on the way, iterates
# are checked every _CHECK_EVERY iterations, or every _CHECK_NEAR while no valid iterate is known
# and every ball is at most _CHECK_MARGIN deep (the balls over-approximate the links).
_CHECK_MARGIN = 0.03  # [m]
_CHECK_EVERY = 10
_CHECK_NEAR = 2
_CONVERGED_RTOL = 1e-5  # relative objective change per iteration that counts as stalled
_CONVERGED_ITERS = 5
SUBSTEPS = 2  # obstacle-cost samples per trajectory segment (waypoints and midpoints)
LIMIT_MARGIN = 0.02  # [rad] optimised waypoints keep this far inside the joint limits

# params allowed to be 0 (every other numeric parameter must be > 0)
_ZERO_OK = frozenset({"restarts", "random_walks", "k_orientation", "k_joint", "goal_fade"})
_AT_MOST_ONE = frozenset({"learning_rate"})


# --------------------------------------------------------------------------- parameters
def resolve_params(planner: str, defaults: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` overridden by ``given`` (values coerced to the default's type).

    Raises :class:`PlanningError` naming the valid parameters for an unknown name, and for a
    value of the wrong type or out of range.
    """
    unknown = sorted(k for k in given if k not in defaults)
    if unknown:
        raise PlanningError(
            f"planner {planner}: unknown parameter {unknown[0]!r}; parameters: {', '.join(sorted(defaults))}"
        )
    out = dict(defaults)
    for k, v in given.items():
        out[k] = _coerce(planner, k, v, defaults[k])
    return out


def _coerce(planner: str, key: str, value: Any, default: Any) -> Any:
    def bad(why: str) -> PlanningError:
        return PlanningError(f"planner {planner}: bad value {value!r} for parameter {key!r}: {why}")

    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, int | float) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in ("true", "false", "0", "1"):
            return value.strip().lower() in ("true", "1")
        raise bad("expected true or false")
    if isinstance(value, bool):
        raise bad("expected a number")
    try:
        num = float(value)
    except (TypeError, ValueError):
        raise bad("expected a number") from None
    if not math.isfinite(num):
        raise bad("expected a finite number")
    if isinstance(default, int):
        if num != int(num):
            raise bad("expected an integer")
        num = int(num)
    if num < 0 or (num == 0 and key not in _ZERO_OK):
        raise bad("must be > 0" if key not in _ZERO_OK else "must be >= 0")
    if key in _AT_MOST_ONE and num > 1:
        raise bad("must be in (0, 1]")
    return num


def spec_defaults(name: str) -> dict[str, Any]:
    """The registered defaults of planner ``name`` (the registry is the one source of them)."""
    from .registry import get_planner_spec

    return dict(get_planner_spec(name).defaults)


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
            import numba

            _KERNEL.append(numba.njit(cache=True, nogil=True)(_clearance_loop))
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


# --------------------------------------------------------------------------- objective
def chomp_cost(d: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """CHOMP's obstacle cost c(d) and dc/dd (Ratliff et al. 2009, eq. 14)."""
    with np.errstate(invalid="ignore"):
        c = np.where(d < 0, 0.5 * eps - d, np.where(d <= eps, (eps - d) ** 2 / (2 * eps), 0.0))
        dc = np.where(d < 0, -1.0, np.where(d <= eps, (d - eps) / eps, 0.0))
    return c, dc


@dataclass(frozen=True)
class ObstacleStats:
    """Sphere-model summary of a trajectory."""

    min_clearance: float  # [m] smallest ball clearance over the interior waypoints
    n_penetrating: int  # (waypoint, ball) pairs with clearance < 0


class ChompObjective:
    """U(xi) = U_smooth + weight * U_obs for interior waypoints xi (K, dof); see the module doc."""

    def __init__(self, points: ControlPoints, q_start: np.ndarray, q_goal: np.ndarray, waypoints: int, *,
                 epsilon: float, weight: float, velocity_weighting: bool = False,
                 substeps: int = SUBSTEPS) -> None:
        K = int(waypoints)
        if K < 1:
            raise PlanningError("CHOMP needs at least one interior waypoint")
        if int(substeps) < 1:
            raise PlanningError("CHOMP substeps must be >= 1")
        self.points = points
        self.K = K
        self.dt = 1.0 / (K + 1)
        self.q_start = np.asarray(q_start, dtype=float)
        self.q_goal = np.asarray(q_goal, dtype=float)
        self.epsilon = float(epsilon)
        self.weight = float(weight)
        self.velocity_weighting = bool(velocity_weighting)
        A = 2.0 * np.eye(K) - np.eye(K, k=1) - np.eye(K, k=-1)
        self.A = A
        self.A_inv = np.linalg.inv(A)
        s = np.arange(1, K + 1, dtype=float)[:, None] * self.dt
        self.line = self.q_start + s * (self.q_goal - self.q_start)
        C_ends, _ = points.kinematics(np.vstack([self.q_start, self.q_goal]), jacobians=False)
        self._C_start, self._C_goal = C_ends[0], C_ends[1]
        # obstacle samples: `substeps` per segment, on the joint-space polyline (start and goal
        # excluded: their cost is constant); W maps [start; xi; goal] to the samples
        sub = int(substeps)
        self.substeps = sub
        S = (K + 1) * sub - 1
        W = np.zeros((S, K + 2))
        for j in range(1, S + 1):
            i, r = divmod(j, sub)
            W[j - 1, i] = 1.0 - r / sub
            if r:
                W[j - 1, i + 1] = r / sub
        self._W = W
        self._W_int = W[:, 1:-1].copy()
        self.h = self.dt / sub  # [time] between samples

    def smoothness(self, xi: np.ndarray) -> tuple[float, np.ndarray]:
        """U_smooth and its gradient (K, dof)."""
        full = np.vstack([self.q_start, xi, self.q_goal])
        D = np.diff(full, axis=0)
        return 0.5 / self.dt * float(np.sum(D * D)), (self.A @ (xi - self.line)) / self.dt

    def samples(self, xi: np.ndarray) -> np.ndarray:
        """The configurations (S, dof) the obstacle cost is evaluated at."""
        return self._W @ np.vstack([self.q_start, xi, self.q_goal])

    def obstacle(self, xi: np.ndarray, gradient: bool = True) -> tuple[float, np.ndarray | None, ObstacleStats]:
        """U_obs (unweighted), its gradient (K, dof) and sphere statistics (over the samples)."""
        pts = self.points
        Qs = self.samples(xi)
        oMi = pts.joint_placements(Qs)
        C = pts.centres(oMi)
        d, g, _near = pts.clearance(C)  # (S, B)
        c, dc = chomp_cost(d, self.epsilon)
        fin = d[np.isfinite(d)]
        stats = ObstacleStats(float(fin.min()) if fin.size else math.inf, int(np.sum(d < 0)))
        h = self.h
        if not self.velocity_weighting:
            U = h * float(c.sum())
            Gx = (h * dc)[..., None] * g if gradient else None
        else:
            full = np.concatenate([self._C_start[None], C, self._C_goal[None]], axis=0)
            v = (full[2:] - full[:-2]) / (2 * h)  # (S, B, 3) ball velocity at each sample
            sp = np.linalg.norm(v, axis=-1)
            U = h * float(np.sum(c * sp))
            Gx = None
            if gradient:
                u = v / np.where(sp > 0, sp, 1.0)[..., None]
                Wv = 0.5 * c[..., None] * u  # d(h c_s |v_s|) / d x_{s+1} (and minus for x_{s-1})
                Gx = (h * sp * dc)[..., None] * g
                Gx[1:] += Wv[:-1]
                Gx[:-1] -= Wv[1:]
        if not gradient or Gx is None:
            return U, None, stats
        # only balls with a nonzero workspace gradient need a Jacobian
        n, b = np.nonzero(np.any(Gx != 0.0, axis=-1))
        Gs = np.zeros((len(Qs), len(self.q_start)))
        if len(n):
            J = pts.point_jacobians(oMi, C, n, b)  # (M, 3, dof)
            np.add.at(Gs, n, np.einsum("mi,mij->mj", Gx[n, b], J))
        return U, self._W_int.T @ Gs, stats

    def value(self, xi: np.ndarray) -> float:
        """U(xi) with this objective's weight."""
        return self.smoothness(xi)[0] + self.weight * self.obstacle(xi, gradient=False)[0]


# --------------------------------------------------------------------------- optimiser
@dataclass
class ChompRun:
    """What :func:`optimise` did."""

    xi: np.ndarray  # best valid iterate, else the last one
    valid: bool
    objective: float  # U(xi) at the base weight
    iterations: int
    timed_out: bool
    check: PathCheck | None  # the last failed dense check (evidence), if no valid iterate
    stats: ObstacleStats | None
    attempts: int


def optimise(
    obj: ChompObjective,
    xi0: np.ndarray,
    *,
    validate: Callable[[np.ndarray], PathCheck],
    lower: np.ndarray,
    upper: np.ndarray,
    learning_rate: float,
    max_step: float,
    iterations: int,
    t_end: float,
    start_valid: bool = False,
    restarts: int = 0,
    rng: np.random.Generator | None = None,
) -> ChompRun:
    """Covariant gradient descent from ``xi0``; returns the lowest-objective iterate that passed
    ``validate`` (a dense path check), else the last iterate with the last failed check.

    When an attempt converges (or runs out of iterations) with no valid iterate and
    ``restarts`` remain, the next attempt raises the obstacle weight x4 (first) or restarts from
    the straight line plus a smooth random perturbation drawn from N(0, A^-1) (then).
    """
    rng = rng or np.random.default_rng(0)
    base_w = obj.weight
    xi = np.clip(xi0, lower, upper)
    best_xi: np.ndarray | None = xi.copy() if start_valid else None
    best_U = obj.value(xi) if start_valid else math.inf
    last_check: PathCheck | None = None
    stats: ObstacleStats | None = None
    total = 0
    attempt = 0
    weight = base_w
    timed_out = False
    L = np.linalg.cholesky(obj.A_inv)
    while True:
        Us, _ = obj.smoothness(xi)
        Uo, Go, stats = obj.obstacle(xi)
        alpha, stall = 1.0, 0
        for it in range(iterations):
            if time.perf_counter() > t_end:
                timed_out = True
                break
            U_base = Us + base_w * Uo
            every = _CHECK_NEAR if best_xi is None and stats.min_clearance > -_CHECK_MARGIN else _CHECK_EVERY
            want = it % every == 0 and U_base < best_U - 1e-12
            if want:
                chk = validate(xi)
                if chk.ok:
                    if U_base < best_U:
                        best_xi, best_U = xi.copy(), U_base
                else:
                    last_check = chk
            assert Go is not None
            U = Us + weight * Uo
            direction = -((xi - obj.line) + weight * obj.dt * (obj.A_inv @ Go))  # -M^-1 grad U
            m = float(np.abs(direction).max())
            if m < 1e-12:
                break
            scale = min(learning_rate, max_step / m)  # trust region: <= max_step per waypoint
            total += 1
            accepted = False
            while alpha > 1e-3:  # backtracking: a step must lower U (no limit cycles)
                cand = np.clip(xi + alpha * scale * direction, lower, upper)
                Us2, _ = obj.smoothness(cand)
                Uo2, Go2, st2 = obj.obstacle(cand)
                if Us2 + weight * Uo2 < U:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:  # no descent along the covariant direction: a (local) minimum
                break
            gain = U - (Us2 + weight * Uo2)
            xi, Us, Uo, Go, stats = cand, Us2, Uo2, Go2, st2
            alpha = min(1.0, 2.0 * alpha)
            stall = stall + 1 if gain <= _CONVERGED_RTOL * max(1.0, abs(U)) else 0
            if stall >= _CONVERGED_ITERS:
                break
        # the final iterate (after the last step)
        if not timed_out or best_xi is None:
            Uf = obj.smoothness(xi)[0] + base_w * obj.obstacle(xi, gradient=False)[0]
            if Uf < best_U:
                chk = validate(xi)
                if chk.ok:
                    best_xi, best_U = xi.copy(), Uf
                else:
                    last_check = chk
        if best_xi is not None or timed_out or attempt >= restarts:
            break
        attempt += 1
        if attempt == 1:
            weight = 4.0 * base_w
        else:
            noise = L @ rng.standard_normal(xi.shape)
            noise *= 0.5 / max(1e-9, float(np.abs(noise).max()))  # [rad] largest displacement
            xi = np.clip(obj.line + noise, lower, upper)
    if best_xi is not None:
        return ChompRun(best_xi, True, best_U, total, timed_out, None, stats, attempt + 1)
    U_last = obj.smoothness(xi)[0] + base_w * obj.obstacle(xi, gradient=False)[0]
    return ChompRun(xi, False, U_last, total, timed_out, last_check, stats, attempt + 1)


# --------------------------------------------------------------------------- helpers
def waypoint_box(robot: Robot, q_start: np.ndarray, q_goal: np.ndarray, K: int, *,
                 margin: float = LIMIT_MARGIN, ramp: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """Per-waypoint bounds (K, dof) for K interior waypoints: the joint limits shrunk by
    ``margin`` [rad], relaxed near an end that lies within the margin (linearly over ``ramp`` of
    the trajectory), so the path leaves such an end instead of riding along the limit."""
    lo0, hi0 = joint_box(robot, margin=margin)
    s = (np.arange(1, K + 1, dtype=float) / (K + 1))[:, None]
    w0 = np.clip(1.0 - s / ramp, 0.0, 1.0)  # weight of the start's relaxation
    w1 = np.clip(1.0 - (1.0 - s) / ramp, 0.0, 1.0)
    with np.errstate(invalid="ignore"):  # inf - inf on continuous joints
        lo = lo0 - w0 * np.maximum(0.0, lo0 - q_start) - w1 * np.maximum(0.0, lo0 - q_goal)
        hi = hi0 + w0 * np.maximum(0.0, q_start - hi0) + w1 * np.maximum(0.0, q_goal - hi0)
    lo = np.where(robot.continuous, -np.inf, lo)
    hi = np.where(robot.continuous, np.inf, hi)
    return lo, hi


def joint_box(robot: Robot, *ends: np.ndarray, margin: float = LIMIT_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits shrunk by ``margin`` [rad] (continuous joints: unbounded), widened again
    to contain the given end configurations. Optimised paths are projected onto this box: a path
    riding exactly on a limit makes the timed spline overshoot it."""
    lo = np.where(robot.continuous, -np.inf, robot.lower + margin)
    hi = np.where(robot.continuous, np.inf, robot.upper - margin)
    for q in ends:
        lo = np.minimum(lo, q)
        hi = np.maximum(hi, q)
    return lo, hi


def _unwrap(robot: Robot, path: np.ndarray) -> np.ndarray:
    """The path with continuous joints unwrapped (consecutive differences taken the short way)."""
    path = np.asarray(path, dtype=float)
    out = np.empty_like(path)
    out[0] = path[0]
    for i in range(1, len(path)):
        out[i] = out[i - 1] + robot.distance(path[i - 1], path[i])
    return out


def _assemble(robot: Robot, q_start: np.ndarray, xi: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    mid = robot.wrap(xi) if robot.continuous.any() else xi
    return np.vstack([q_start, mid, q_goal])


def resample_keep_vertices(path: np.ndarray, segments: int) -> np.ndarray:
    """The polyline ``path`` (M, dof) resampled to about ``segments`` segments of similar length,
    keeping every vertex (so the resampled path is the same polyline)."""
    path = np.asarray(path, dtype=float)
    L = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = float(L.sum())
    if total <= 0 or len(path) < 2:
        return path.copy()
    n = np.maximum(1, np.round(segments * L / total).astype(int))
    parts = [path[:1]]
    for i in range(len(L)):
        s = np.arange(1, n[i] + 1, dtype=float)[:, None] / n[i]
        parts.append(path[i] + s * (path[i + 1] - path[i]))
    return np.vstack(parts)


def _validator(problem: PlanningProblem, checker: CollisionChecker, q_start: np.ndarray,
               q_goal: np.ndarray) -> Callable[[np.ndarray], PathCheck]:
    from ..paths import validate_path

    robot = problem.robot
    res = problem.settings.resolution

    def check(xi: np.ndarray) -> PathCheck:
        return validate_path(robot, checker, _assemble(robot, q_start, xi, q_goal), res)

    return check


def _evidence(check: PathCheck | None, n_segments: int) -> str:
    if check is None:
        return "no dense check failed (time ran out first)"
    where = f"segment {check.segment} of {n_segments}" if check.segment is not None else "?"
    return f"{check.evidence or check.limit_violation} on {where}"


# --------------------------------------------------------------------------- planner / smoother
def _points(problem: PlanningProblem, context: PlanningContext | None) -> ControlPoints:
    return context.control_points if context is not None else control_points(problem)


def plan_chomp(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "CHOMP" planner: optimise from the straight joint-space line to the nearest goal."""
    if problem.constraints:
        raise PlanningError("planner CHOMP does not handle path constraints; use an OMPL planner")
    s = problem.settings
    t0 = time.perf_counter()
    p = resolve_params("CHOMP", spec_defaults("CHOMP"), s.params)
    robot = problem.robot
    q0 = problem.q_start
    qg = min(problem.q_goals, key=lambda g: float(np.linalg.norm(robot.distance(q0, g))))
    qg_unwrapped = q0 + robot.distance(q0, qg)
    pts = _points(problem, context)
    obj = ChompObjective(pts, q0, qg_unwrapped, p["waypoints"], epsilon=p["epsilon"],
                         weight=p["obstacle_weight"], velocity_weighting=p["velocity_weighting"])
    xi0 = obj.line.copy()
    U0 = obj.value(xi0)
    lo, hi = waypoint_box(robot, q0, qg_unwrapped, obj.K)
    run = optimise(obj, xi0, validate=_validator(problem, problem.planner_checker, q0, qg), lower=lo, upper=hi,
                   learning_rate=p["learning_rate"], max_step=p["max_step"], iterations=p["iterations"],
                   t_end=t0 + s.time_limit, restarts=p["restarts"], rng=np.random.default_rng(s.seed))
    params = {k: str(v) for k, v in p.items()}
    extra: dict[str, Any] = {
        "objective_before": U0,
        "objective_after": run.objective,
        "iterations": run.iterations,
        "attempts": run.attempts,
        "min_sphere_clearance": run.stats.min_clearance if run.stats else math.nan,
    }
    if run.valid:
        return PlannerOutput(status=Status.SOLVED, path=_assemble(robot, q0, run.xi, qg), params=params,
                             vertices=obj.K + 2, extra=extra)
    status = Status.TIMEOUT if run.timed_out else Status.APPROXIMATE
    why = (f"time limit {s.time_limit:g} s reached" if run.timed_out
           else f"converged in collision ({run.attempts} attempt(s))")
    msg = (f"CHOMP: the optimised trajectory still collides after {run.iterations} iterations, {why}: "
           f"{_evidence(run.check, obj.K + 1)}")
    return PlannerOutput(status=status, message=msg, params=params, vertices=obj.K + 2, extra=extra)


@dataclass(frozen=True)
class SmoothResult:
    """What :func:`chomp_smooth` returns: ``path`` is the smoothed path when ``improved``, else
    the input path; the objectives are of the resampled input and of ``path``."""

    path: np.ndarray
    improved: bool
    objective_before: float
    objective_after: float
    iterations: int
    message: str = ""


def chomp_smooth(
    problem: PlanningProblem,
    path: np.ndarray,
    *,
    params: dict[str, Any] | None = None,
    time_limit: float | None = None,
    checker: CollisionChecker | None = None,
    context: PlanningContext | None = None,
) -> SmoothResult:
    """CHOMP-optimise a (valid) path between its ends; keep the result only if it passes the
    dense check with ``checker`` (default: the problem's planning checker) at
    ``settings.resolution``, else return ``path`` unchanged.

    The path is resampled to about ``waypoints`` + 1 segments keeping its vertices (the same
    polyline), so ``objective_before`` is the objective of the input path itself.
    ``params``: the CHOMP parameters (``iterations``, ``learning_rate``, ``obstacle_weight``,
    ``epsilon``, ``waypoints``, ``max_step``, ``velocity_weighting``); ``time_limit`` [s]
    defaults to ``settings.simplify_time_limit``.
    """
    defaults = {k: v for k, v in spec_defaults("CHOMP").items() if k != "restarts"}
    p = resolve_params("chomp_smooth", defaults, params or {})
    t0 = time.perf_counter()
    robot = problem.robot
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if len(path) < 2:
        raise PlanningError("chomp_smooth needs a path of at least 2 waypoints")
    checker = checker or problem.planner_checker
    un = _unwrap(robot, path)
    dense = resample_keep_vertices(un, p["waypoints"] + 1)
    q0, qg = path[0], path[-1]
    obj = ChompObjective(_points(problem, context), un[0], un[-1], len(dense) - 2, epsilon=p["epsilon"],
                         weight=p["obstacle_weight"], velocity_weighting=p["velocity_weighting"])
    U0 = obj.value(dense[1:-1])  # the input path itself
    validate = _validator(problem, checker, q0, qg)
    lo, hi = waypoint_box(robot, un[0], un[-1], obj.K)
    xi0 = np.clip(dense[1:-1], lo, hi)  # off the joint limits (the input may ride on one)
    start_valid = validate(xi0).ok
    budget = problem.settings.simplify_time_limit if time_limit is None else float(time_limit)
    run = optimise(obj, xi0, validate=validate, lower=lo, upper=hi, learning_rate=p["learning_rate"],
                   max_step=p["max_step"], iterations=p["iterations"], t_end=t0 + budget,
                   start_valid=start_valid)
    if run.valid and run.objective < U0 - 1e-12:
        return SmoothResult(_assemble(robot, q0, run.xi, qg), True, U0, run.objective, run.iterations)
    why = "no smoothed iterate passed the dense check" if not run.valid else "no lower-objective valid iterate"
    return SmoothResult(path, False, U0, U0, run.iterations, why)


def plan_rrtconnect_chomp(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "RRTConnect+CHOMP" planner: OMPL RRTConnect, shortcutting, then CHOMP smoothing."""
    if problem.constraints:
        raise PlanningError("planner RRTConnect+CHOMP does not handle path constraints; use an OMPL planner")
    from ..paths import shortcut
    from .ompl_bridge import OmplBridge
    from .registry import get_planner_spec

    s = problem.settings
    name = "RRTConnect+CHOMP"
    p = resolve_params(name, spec_defaults(name), s.params)
    bridge = OmplBridge(problem)
    try:
        out = bridge.solve(get_planner_spec("RRTConnect"), {"range": p["range"]}, s.time_limit, s.seed)
    finally:
        bridge.close()
    params = {k: str(v) for k, v in p.items()}
    if out.path is None:
        return PlannerOutput(status=out.status, params=params, vertices=out.vertices,
                             message=f"RRTConnect+CHOMP: {out.message or 'RRTConnect found no path'}")
    extra: dict[str, Any] = {}
    raw = np.asarray(out.path, dtype=float)
    budget = s.simplify_time_limit
    t0 = time.perf_counter()
    pc = problem.planner_checker
    src = raw
    if p["shortcut"] and len(raw) > 2:
        src = shortcut(problem.robot, pc.is_valid, raw, resolution=s.resolution, time_limit=0.4 * budget,
                       rng=np.random.default_rng(s.seed))
    chomp_p = {k: v for k, v in p.items() if k not in ("range", "shortcut")}
    left = max(0.05, budget - (time.perf_counter() - t0))
    sm = chomp_smooth(problem, src, params=chomp_p, time_limit=left, context=context)
    extra.update({
        "objective_before": sm.objective_before,
        "objective_after": sm.objective_after,
        "iterations": sm.iterations,
        "smoothed": sm.improved,
        "rrt_waypoints": len(raw),
    })
    if not sm.improved and sm.message:
        extra["smoothing_note"] = sm.message
    return PlannerOutput(status=Status.SOLVED, path=sm.path, params=params, vertices=out.vertices, extra=extra)
