"""Path constraints on the tool, planned with OMPL's ProjectedStateSpace.

:class:`OrientationConstraint` keeps a tool axis aligned with a world direction (e.g. a cup's
axis upright) within ``tolerance`` [rad]. As an equality constraint for OMPL it is
``f(q) = [b1·a(q), b2·a(q)] = 0`` where ``a(q) = R_world_tool(q) · axis`` and ``b1, b2`` span
the plane orthogonal to ``direction``; its Jacobian comes from Pinocchio's world-aligned frame
Jacobian: ``da/dq_i = ω_i × a``. Returned paths are checked state by state with
:meth:`OrientationConstraint.angle` against ``tolerance``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import PlanningError

if TYPE_CHECKING:
    from ..robot import Robot


def _unit(v: tuple[float, float, float] | np.ndarray, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not math.isfinite(n) or n < 1e-9:
        raise PlanningError(f"orientation constraint: {what} must be a non-zero 3-vector, got {v!r}")
    return a / n


@dataclass(frozen=True, kw_only=True)
class OrientationConstraint:
    """Keep ``axis`` (in the frame ``frame``, default the tip) parallel to the world ``direction``
    within ``tolerance`` [rad] along the whole path."""

    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    tolerance: float = 0.05  # [rad]
    frame: str | None = None

    def __post_init__(self) -> None:
        _unit(self.axis, "axis")
        _unit(self.direction, "direction")
        if not (isinstance(self.tolerance, int | float) and 0 < self.tolerance < math.pi / 2):
            raise PlanningError(f"orientation constraint tolerance must be in (0, pi/2) rad, got {self.tolerance!r}")

    def basis(self) -> np.ndarray:
        """(2, 3): two unit vectors orthogonal to ``direction``."""
        d = _unit(self.direction, "direction")
        helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        b1 = np.cross(d, helper)
        b1 /= np.linalg.norm(b1)
        return np.array([b1, np.cross(d, b1)])

    def compiled(self, robot: Robot) -> CompiledOrientation:
        """The same function, Jacobian and angle on the compiled FK of the collision kernels (no
        Python per evaluation besides the call): what the planner's callbacks use."""
        return CompiledOrientation(self, robot)

    def world_axis(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        T = robot.fk(q, self.frame)
        return T[:3, :3] @ _unit(self.axis, "axis")

    def angle(self, robot: Robot, q: np.ndarray) -> float:
        """Angle [rad] between the tool axis and the target direction at ``q``."""
        a = self.world_axis(robot, q)
        c = float(np.clip(a @ _unit(self.direction, "direction"), -1.0, 1.0))
        return math.acos(c)

    def function(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        return self.basis() @ self.world_axis(robot, q)

    def jacobian(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        """(2, dof) derivative of :meth:`function`."""
        a = self.world_axis(robot, q)
        Jw = robot.jacobian(q, self.frame)[3:]  # (3, dof) angular, world-aligned
        da = np.cross(Jw.T, a).T  # (3, dof): omega_i x a
        return self.basis() @ da

    def describe(self) -> str:
        return (f"keep {self.frame or 'the tip'} axis {tuple(round(v, 3) for v in self.axis)} along world "
                f"{tuple(round(v, 3) for v in self.direction)} within {self.tolerance:g} rad")


class CompiledOrientation:
    """:class:`OrientationConstraint` evaluated by a numba kernel on the collision kernels' FK
    tables (``collision._kernels.axis_eval``): ``function``/``jacobian`` write into the given
    output arrays (OMPL's callbacks), ``angles`` takes a batch. Falls back to Pinocchio (the
    constraint's own methods) when the kernels cannot be built for this robot."""

    def __init__(self, constraint: OrientationConstraint, robot: Robot) -> None:
        from ..collision._kernels import axis_angles, axis_eval
        from ..collision.broadphase import kinematic_arrays

        self.constraint, self.robot = constraint, robot
        self._tables = kinematic_arrays(robot)
        model = robot.model
        fid = robot.frame_id(constraint.frame) if constraint.frame else robot.frame_id(robot.tip_frame)
        fr = model.frames[fid]
        self._joint = int(fr.parentJoint)
        self._rot = np.ascontiguousarray(np.asarray(fr.placement.rotation, dtype=float))
        self._axis = _unit(constraint.axis, "axis")
        self._dir = _unit(constraint.direction, "direction")
        self._basis = np.ascontiguousarray(constraint.basis())
        gj = np.array([model.getJointId(n) for n in robot.joint_names], dtype=np.int64)
        anc = np.zeros(len(gj), dtype=np.bool_)
        chain = set()
        j = self._joint
        while j > 0:
            chain.add(j)
            j = int(model.parents[j])
        for i, g in enumerate(gj):
            anc[i] = int(g) in chain
        self._gj, self._anc = gj, anc
        self._oMi = np.empty((model.njoints, 4, 4))
        self._a = np.empty(3)
        self._f = np.empty(2)
        self._J = np.empty((2, robot.dof))
        self._eval, self._angles = axis_eval, axis_angles
        from ..collision._kernels import axis_project

        self._project = axis_project
        # compile (or load from numba's disk cache) here, not inside the first planning budget
        q0 = np.ascontiguousarray(robot.home, dtype=float)
        self.function(q0)
        self.jacobian(q0)
        self.angles(q0[None])
        self.project(q0.copy(), 1e-3, 1)

    def project(self, x: np.ndarray, tol: float, max_iter: int) -> bool:
        """Newton-project ``x`` (contiguous float64, modified in place) onto the constraint's zero
        set within ``tol`` (OMPL's Constraint::project, compiled). True iff it converged."""
        return bool(self._project(x, *self._tables, self._joint, self._rot, self._axis, self._basis, self._gj,
                                  self._anc, self._oMi, self._a, self._f, self._J, float(tol), int(max_iter)))

    def _run(self, q: np.ndarray, want_j: bool) -> None:
        self._eval(np.ascontiguousarray(q, dtype=float), *self._tables, self._joint, self._rot, self._axis,
                   self._basis, self._gj, self._anc, self._oMi, self._a, self._f, self._J, want_j)

    def function(self, q: np.ndarray) -> np.ndarray:
        """(2,) as :meth:`OrientationConstraint.function` (a view of an internal buffer)."""
        self._run(q, False)
        return self._f

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(2, dof) as :meth:`OrientationConstraint.jacobian` (a view of an internal buffer)."""
        self._run(q, True)
        return self._J

    def angles(self, Q: np.ndarray) -> np.ndarray:
        """Angle [rad] of each row of Q, as :meth:`OrientationConstraint.angle`."""
        Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
        return self._angles(Q, *self._tables, self._joint, self._rot, self._axis, self._dir)


def path_angles(robot: Robot, constraint: OrientationConstraint, Q: np.ndarray) -> np.ndarray:
    """Angle [rad] of each row of Q (compiled when possible, else state by state)."""
    from ..errors import BackendNotFound

    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    try:
        return _compiled(robot, constraint).angles(Q)
    except (BackendNotFound, ImportError):  # pragma: no cover - no numba / helical joints
        return np.array([constraint.angle(robot, q) for q in Q])


_COMPILED: dict[tuple[int, int], tuple[Robot, OrientationConstraint, CompiledOrientation]] = {}


def _compiled(robot: Robot, constraint: OrientationConstraint) -> CompiledOrientation:
    k = (id(robot), id(constraint))
    hit = _COMPILED.get(k)
    if hit is not None and hit[0] is robot and hit[1] is constraint:
        return hit[2]
    c = constraint.compiled(robot)
    if len(_COMPILED) > 32:
        _COMPILED.clear()
    _COMPILED[k] = (robot, constraint, c)
    return c


class _Stack:
    """Several constraints' functions and Jacobians, stacked (compiled where possible)."""

    def __init__(self, robot: Robot, cons: list[OrientationConstraint]) -> None:
        from ..errors import BackendNotFound

        self.robot, self.cons = robot, cons
        try:
            self.parts: list[CompiledOrientation] | None = [_compiled(robot, c) for c in cons]
        except (BackendNotFound, ImportError):  # pragma: no cover - no numba / helical joints
            self.parts = None

    def function(self, q: np.ndarray) -> np.ndarray:
        if self.parts is None:  # pragma: no cover
            return np.concatenate([c.function(self.robot, q) for c in self.cons])
        if len(self.parts) == 1:
            return self.parts[0].function(q)
        return np.concatenate([p.function(q) for p in self.parts])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        if self.parts is None:  # pragma: no cover
            return np.vstack([c.jacobian(self.robot, q) for c in self.cons])
        if len(self.parts) == 1:
            return self.parts[0].jacobian(q)
        return np.vstack([p.jacobian(q) for p in self.parts])


def compiled_stack(robot: Robot, cons: list[OrientationConstraint]) -> _Stack:
    """``function(q)`` (2k,) and ``jacobian(q)`` (2k, dof) of the k constraints, compiled."""
    return _Stack(robot, list(cons))


def check_path(robot: Robot, constraint: OrientationConstraint, path: np.ndarray) -> tuple[bool, int, float]:
    """(ok, first bad index or -1, worst angle [rad]) over the states of ``path``."""
    ang = path_angles(robot, constraint, path)
    if not len(ang):
        return True, -1, 0.0
    bad = np.flatnonzero(ang > constraint.tolerance + 1e-9)
    return not len(bad), int(bad[0]) if len(bad) else -1, float(max(0.0, ang.max()))
