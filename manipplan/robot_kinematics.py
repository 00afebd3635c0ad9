"""Configuration maps, kinematics and dynamics of a :class:`~manipplan.robot.Robot` (a mixin).

Group configuration ``q`` (one number per group joint, an angle for a continuous joint) →
Pinocchio's full configuration (:meth:`RobotKinematics.to_pin`; held joints at their values,
mimic joints following their leader); forward kinematics, world-aligned Jacobians (rows
[v_x, v_y, v_z, w_x, w_y, w_z] of the frame origin), manipulability, inverse dynamics.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import BackendNotFound, RobotError
from .robot_types import JointInfo, _choices

if TYPE_CHECKING:
    import pinocchio as pin


class RobotKinematics:
    """The kinematic half of :class:`~manipplan.robot.Robot` (built by its ``__init__``)."""

    # set by Robot.__init__
    name: str
    model: Any
    data: Any
    dof: int
    joints: tuple[JointInfo, ...]
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    continuous: np.ndarray
    tip_frame: str
    tip_frames: list[str]
    frame_names: list[str]
    mimic: dict[str, tuple[str, float, float]]
    _pin: Any
    _frame_ids: dict[str, int]
    _q_ref: np.ndarray
    _idx_v: np.ndarray
    _any_continuous: bool
    _iq_scalar: np.ndarray
    _g_scalar: np.ndarray
    _iq_cont: np.ndarray
    _g_cont: np.ndarray

    def _setup_mimic(self, model: Any, infos: list[JointInfo]) -> None:
        """Mimic joints (URDF ``<mimic>``): q_follower = multiplier * q_leader + offset. Followers of
        group joints move with them (:meth:`to_pin`, group Jacobian columns); followers of held
        joints are set with them."""
        g_index = {j.name: k for k, j in enumerate(infos)}
        gm = [(f, *m) for f, m in self.mimic.items() if m[0] in g_index]
        self._mimic_group = bool(gm)
        self._mf_iq = np.array([model.joints[model.getJointId(f)].idx_q for f, *_ in gm], dtype=int)
        self._mf_g = np.array([g_index[lead] for _, lead, _, _ in gm], dtype=int)
        self._mf_mult = np.array([m for *_, m, _ in gm], dtype=float)
        self._mf_off = np.array([o for *_, o in gm], dtype=float)
        # group velocities -> full velocity vector (nv, dof)
        V = np.zeros((model.nv, len(infos)))
        for k, j in enumerate(infos):
            V[j.idx_v, k] = 1.0
        for f, lead, mult, _ in gm:
            V[model.joints[model.getJointId(f)].idx_v, g_index[lead]] += mult
        self._v_map = V
        self.mimic_of_group: list[str] = [f for f, *_ in gm]
        if gm and any(j.continuous for j in infos if j.name in {lead for _, lead, _, _ in gm}):
            raise RobotError(f"robot {self.name!r}: a continuous joint cannot be mimicked")

    def _update_held_mimic(self) -> None:
        m = self.model
        for f, (lead, mult, off) in self.mimic.items():
            if lead in self.joint_names:
                continue
            iq_l = m.joints[m.getJointId(lead)].idx_q
            self._q_ref[m.joints[m.getJointId(f)].idx_q] = mult * self._q_ref[iq_l] + off

    def group_columns(self, J_full: np.ndarray) -> np.ndarray:
        """(rows, model.nv) → (rows, dof): the columns of the group joints (mimic followers of a
        group joint add to their leader's column)."""
        J_full = np.asarray(J_full)
        if self._mimic_group:
            return J_full @ self._v_map
        return J_full[:, self._idx_v]


    def to_pin(self, q: np.ndarray) -> np.ndarray:
        """Group configuration (dof,) → Pinocchio configuration (model.nq,)."""
        qp = self._q_ref.copy()
        qp[self._iq_scalar] = q[self._g_scalar]
        if len(self._g_cont):
            a = q[self._g_cont]
            qp[self._iq_cont] = np.cos(a)
            qp[self._iq_cont + 1] = np.sin(a)
        if self._mimic_group:
            qp[self._mf_iq] = self._mf_mult * q[self._mf_g] + self._mf_off
        return qp

    def to_pin_batch(self, Q: np.ndarray) -> np.ndarray:
        """(M, dof) group configurations → (M, nq) Pinocchio configurations."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        out = np.repeat(self._q_ref[None, :], len(Q), axis=0)
        out[:, self._iq_scalar] = Q[:, self._g_scalar]
        if len(self._g_cont):
            a = Q[:, self._g_cont]
            out[:, self._iq_cont] = np.cos(a)
            out[:, self._iq_cont + 1] = np.sin(a)
        if self._mimic_group:
            out[:, self._mf_iq] = self._mf_mult * Q[:, self._mf_g] + self._mf_off
        return out


    def wrap(self, q: np.ndarray) -> np.ndarray:
        """Wrap continuous joints into [-pi, pi)."""
        q = np.array(q, dtype=float)
        if self._any_continuous:
            q[..., self.continuous] = (q[..., self.continuous] + math.pi) % (2 * math.pi) - math.pi
        return q

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q)
        b = self.continuous | ((q >= self.lower - tol) & (q <= self.upper + tol))
        return bool(np.all(b))

    def limit_violations(self, q: np.ndarray, tol: float = 1e-9) -> list[str]:
        """Human-readable list of joints outside their position limits."""
        out = []
        for i, j in enumerate(self.joints):
            if not j.continuous and not (j.lower - tol <= q[i] <= j.upper + tol):
                out.append(f"{j.name}={q[i]:.4f} outside [{j.lower:.4f}, {j.upper:.4f}]")
        return out

    def random_q(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform random configuration(s) within the position limits."""
        shape = (self.dof,) if n is None else (n, self.dof)
        return rng.uniform(self.lower, self.upper, size=shape)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Joint-space difference b - a, taking the short way round continuous joints."""
        d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        if self._any_continuous:
            d[..., self.continuous] = (d[..., self.continuous] + math.pi) % (2 * math.pi) - math.pi
        return d


    # ------------------------------------------------------------------ kinematics
    def frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise RobotError(f"robot {self.name!r} has no frame {frame!r}." + _choices(frame, self.frame_names))
        fid = self._frame_ids.get(frame)
        if fid is None:
            # URDF fixed joints and links may share a name: prefer the link (BODY) frame
            pin = self._pin
            if self.model.existFrame(frame, pin.FrameType.BODY):
                fid = int(self.model.getFrameId(frame, pin.FrameType.BODY))
            else:
                fid = int(self.model.getFrameId(frame))
            self._frame_ids[frame] = fid
        return fid

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise RobotError(
                f"robot {self.name!r}: expected {self.dof} joint values ({', '.join(self.joint_names)}), "
                f"got shape {q.shape}"
            )
        return q

    def fk_se3(self, q: np.ndarray, frame: str | None = None) -> pin.SE3:
        """Pose of ``frame`` (default: the tip) in the world frame, as a ``pin.SE3``."""
        pin = self._pin
        fid = self.frame_id(frame or self.tip_frame)
        pin.forwardKinematics(self.model, self.data, self.to_pin(self._check_q(q)))
        return pin.updateFramePlacement(self.model, self.data, fid).copy()

    def fk(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """``T_world_frame``: 4x4 pose of ``frame`` (default: the tip) in the world frame."""
        return self.fk_se3(q, frame).homogeneous

    def jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World-aligned frame Jacobian (6, dof) of the group joints: [linear; angular]."""
        pin = self._pin
        fid = self.frame_id(frame or self.tip_frame)
        J = pin.computeFrameJacobian(
            self.model, self.data, self.to_pin(self._check_q(q)), fid, pin.LOCAL_WORLD_ALIGNED
        )
        # a model with one velocity coordinate comes back from eigenpy as a (6,) vector
        return self.group_columns(np.asarray(J).reshape(6, -1))

    def manipulability(self, q: np.ndarray, frame: str | None = None) -> float:
        """Yoshikawa manipulability sqrt(det(J J^T)) of the group at ``q``."""
        return manipulability_of(self.jacobian(q, frame))

    def manipulability_per_tip(self, q: np.ndarray) -> dict[str, float]:
        """Manipulability of each tip (:attr:`tip_frames`: one per chain of a multi-chain group),
        each from the Jacobian columns of the joints that move that tip."""
        out = {}
        for t in self.tip_frames:
            J = self.jacobian(q, t)
            cols = np.flatnonzero(np.abs(J).sum(axis=0) > 1e-12)
            out[t] = manipulability_of(J[:, cols]) if len(cols) else 0.0
        return out

    def singular_values(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        return np.linalg.svd(self.jacobian(q, frame), compute_uv=False)

    def min_singular_value(self, q: np.ndarray, frame: str | None = None) -> float:
        return float(self.singular_values(q, frame)[-1])

    def condition_number(self, q: np.ndarray, frame: str | None = None) -> float:
        s = self.singular_values(q, frame)
        return float(s[0] / s[-1]) if s[-1] > 0 else math.inf

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques (dof,) [N m] of the group joints from RNEA (fixed joints at rest)."""
        pin = self._pin
        v = self._v_map @ np.asarray(qd, dtype=float)
        a = self._v_map @ np.asarray(qdd, dtype=float)
        tau = pin.rnea(self.model, self.data, self.to_pin(np.asarray(q, dtype=float)), v, a)
        return self._v_map.T @ np.asarray(tau)  # generalized forces of the group coordinates

    def inverse_dynamics_batch(self, Q: np.ndarray, QD: np.ndarray, QDD: np.ndarray) -> np.ndarray:
        """(M, dof) torques [N m] of the group joints for (M, dof) q, qd, qdd: one call of the
        compiled library's RNEA (``mpn_rnea``, on the kinematic tables of the compiled checker and
        this model's inertias and gravity: pinocchio's torques to round-off; with held joints, on
        the model with them locked, :meth:`_native_reduced_dynamics`), else of Pinocchio's
        ``rneaInParallel`` (~2 us per sample on a Panda against ~12 us per Python call): without
        the library, with mimic joints following group joints, or with ``MANIPPLAN_NATIVE_RNEA=0``.
        Either on up to ``_rnea_threads(M)`` threads (each sample on its own: the same torques)."""
        pin = self._pin
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        M, nv = len(Q), self.model.nv
        if M == 0:
            return np.zeros((0, self.dof))
        km = self._native_dynamics()
        if km is not None:
            shape = (M, self.dof)
            locked = self._native_reduced_dynamics()  # the held joints' bodies merged: fewer bodies
            km, inertia = locked if locked is not None else (km, self._inertia_table())
            return km.inverse_dynamics(Q.reshape(shape), np.asarray(QD, dtype=float).reshape(shape),
                                       np.asarray(QDD, dtype=float).reshape(shape), inertia,
                                       np.asarray(self.model.gravity.linear, dtype=float), _rnea_threads(M))
        if M < 2 or nv < 2 or self.model.nq < 2:
            # eigenpy reads a (1, M) or (n, 1) array as a vector: rneaInParallel would then write
            # out of bounds (it segfaulted on a 1-DOF arm, pin 4.1.0). Per sample instead.
            return np.array([self.inverse_dynamics(a, b, c) for a, b, c in zip(
                Q, np.atleast_2d(np.asarray(QD, dtype=float)), np.atleast_2d(np.asarray(QDD, dtype=float)),
                strict=True)]).reshape(M, -1)
        QD = np.asarray(QD, dtype=float).reshape(M, self.dof)
        QDD = np.asarray(QDD, dtype=float).reshape(M, self.dof)
        reduced = self._reduced_dynamics()
        if reduced is not None:  # the held joints locked: the same torques, ~30 % less work (Panda)
            model, iq, iv = reduced
            P = np.ascontiguousarray(self.to_pin_batch(Q)[:, iq].T)
            V = np.ascontiguousarray((self._v_map @ QD.T)[iv])
            A = np.ascontiguousarray((self._v_map @ QDD.T)[iv])
            tau = np.zeros((model.nv, M))
            th = _rnea_threads(M)
            pin.rneaInParallel(th, pin.ModelPool(model, th), P, V, A, tau)
            return (self._v_map[iv].T @ tau).T
        V = np.ascontiguousarray((self._v_map @ QD.T).reshape(nv, M))  # mimic followers move too
        A = np.ascontiguousarray((self._v_map @ QDD.T).reshape(nv, M))
        th = _rnea_threads(M)
        pool = pin.ModelPool(self.model, th)  # per call (~80 us): it copies the model, which must not go stale
        tau = np.zeros((nv, M))
        pin.rneaInParallel(th, pool, np.ascontiguousarray(self.to_pin_batch(Q).T), V, A, tau)
        return (self._v_map.T @ tau).T  # generalized forces of the group coordinates

    def _native_dynamics(self) -> Any:  # noqa: ANN401 - native.NativeKinematics | None
        """The compiled library's kinematics-only model of this robot (``kinematics_for``), or None:
        mimic followers of group joints (their velocities follow the leader's, which the tables do
        not model), no library, or ``MANIPPLAN_NATIVE_RNEA=0``."""
        if self._mimic_group or os.environ.get("MANIPPLAN_NATIVE_RNEA", "").strip() == "0":
            return None
        from .collision import native

        return native.kinematics_for(self)

    def _inertia_table(self) -> np.ndarray:
        """(njoints, 13): per joint of the model, the mass, centre of mass (3) and rotational
        inertia about it (3 x 3) of the bodies it carries, in its frame (``model.inertias``, read
        at every call: payloads change them)."""
        return _inertia_table(self.model)

    def _native_reduced_dynamics(self) -> tuple[Any, np.ndarray] | None:  # noqa: ANN401
        """``(kinematics model, inertia table)`` of the compiled RNEA on :meth:`_reduced_dynamics`'s
        model (the held joints locked, their bodies merged into their parents: the same torques of
        the group joints with fewer bodies, 7 of 9 on the Panda), made once per reduced model
        (which follows the held values, inertias and gravity); None when nothing is held, there is
        no library, or its tables cannot take the model."""
        red = self._reduced_dynamics()
        if red is None:
            return None
        hit = getattr(self, "_native_reduced_cache", None)
        if hit is not None and hit[0] is red:
            return hit[1]  # type: ignore[no-any-return]
        from .collision import native
        from .collision.kinematic_tables import model_kinematic_arrays

        lib = native.library()
        model, iq, _iv = red
        out = None
        if lib is not None:
            try:  # its joints are the group's (buildReducedModel removed the locked ones)
                arrs = model_kinematic_arrays(model, self.joint_names, self._q_ref[iq])
                out = (native.NativeKinematics(lib, arrs, self.dof), _inertia_table(model))
            except (native.NativeUnavailable, BackendNotFound):
                out = None
        self._native_reduced_cache = (red, out)
        shared = getattr(self, "_reduced_shared", None)  # red's entry in _SHARED_REDUCED
        if shared is not None and shared[0] is red:
            shared[1] = out  # for the robots of the same model and values
        return out

    def _reduced_dynamics(self) -> tuple[Any, np.ndarray, np.ndarray] | None:
        """``(model, iq, iv)``: the dynamics model with every joint outside the group locked at its
        held value (``pin.buildReducedModel``: a locked joint's bodies are merged into its parent,
        so the group joints' torques are those of the full model with the held joints at rest);
        ``iq``/``iv`` pick its configuration/velocity coordinates out of the full model's. Cached
        per held configuration, inertias (payloads) and gravity of the full model; None when it
        cannot stand in for the full model (a mimic follower of a group joint, nothing held)."""
        model = self.model
        if self._mimic_group or model.njoints - 1 <= len(self.joints):
            return None
        pin = self._pin
        key = self._reduced_key()
        hit = getattr(self, "_reduced_cache", None)
        if hit is not None and hit[0] == key:
            return hit[1]  # type: ignore[no-any-return]
        shared = _SHARED_REDUCED.get(key)
        if shared is not None:  # another robot of the same loaded model, held values, inertias
            self._reduced_cache = (key, shared[0])
            self._reduced_shared = shared
            if shared[1] is not None:
                self._native_reduced_cache = (shared[0], shared[1])
            return shared[0]  # type: ignore[no-any-return]
        group = {j.name for j in self.joints}
        lock = [i for i in range(1, model.njoints) if model.names[i] not in group]
        red = pin.buildReducedModel(model, lock, self._q_ref)
        iq: list[int] = []
        iv: list[int] = []
        for i in range(1, red.njoints):
            jf = model.joints[model.getJointId(red.names[i])]
            iq.extend(range(jf.idx_q, jf.idx_q + jf.nq))
            iv.extend(range(jf.idx_v, jf.idx_v + jf.nv))
        out = (red, np.array(iq, dtype=np.intp), np.array(iv, dtype=np.intp))
        self._reduced_cache = (key, out)
        if len(_SHARED_REDUCED) >= 16:
            _SHARED_REDUCED.clear()
        # [reduced model, its compiled RNEA (added when made), the loaded model: kept, so that its
        # id in the key stays its own]
        self._reduced_shared = _SHARED_REDUCED[key] = [out, None, getattr(self, "model_source", None) or model]
        return out

    def _reduced_key(self) -> tuple:
        """What :meth:`_reduced_dynamics`'s model depends on: the loaded model (robots of one URDF
        share it; each holds its own copy, ``model``), the group, the held values, the inertias
        (payloads) and gravity."""
        model = self.model
        src = getattr(self, "model_source", None) or model
        return (id(src), tuple(self.joint_names), self._q_ref.tobytes(), np.asarray(model.gravity.linear).tobytes(),
                b"".join(Y.toDynamicParameters().tobytes() for Y in model.inertias))


_RNEA_PER_THREAD = 1000  # samples: below, another thread costs more than it saves (~1.5 us a sample)
_RNEA_MAX_THREADS = 4


# the reduced dynamics models (and their compiled RNEA) by RobotKinematics._reduced_key: a MoveIt
# problem's robot is a new Robot of the same loaded model (its held values from the start state),
# whose buildReducedModel and compiled tables (~0.7 ms) would otherwise be made again every time
_SHARED_REDUCED: dict[tuple, list] = {}


def _inertia_table(model: Any) -> np.ndarray:  # noqa: ANN401 - pin.Model
    """(njoints, 13) of ``model``: per joint, the mass, centre of mass (3) and rotational inertia
    about it (3 x 3) of the bodies it carries, in its frame."""
    out = np.empty((model.njoints, 13))
    for j, Y in enumerate(model.inertias):
        out[j, 0] = Y.mass
        out[j, 1:4] = Y.lever
        out[j, 4:] = np.asarray(Y.inertia).reshape(9)
    return out


def _rnea_threads(m: int) -> int:
    """Threads for a batch of ``m`` RNEA samples: one per ``_RNEA_PER_THREAD`` samples, at most the
    cores this process may use and ``_RNEA_MAX_THREADS`` (the 1 kHz check of a 10 s UR5 trajectory,
    10,000 samples: 15.3 ms on one thread, 8.4 ms on two)."""
    from ._arrays import batch_threads

    return batch_threads(m, _RNEA_PER_THREAD, _RNEA_MAX_THREADS)


def manipulability_of(J: np.ndarray) -> float:
    """sqrt(det(J J^T)) computed from singular values (robust near singularities)."""
    s = np.linalg.svd(J, compute_uv=False)
    r = min(J.shape)
    return float(np.prod(s[:r]))
