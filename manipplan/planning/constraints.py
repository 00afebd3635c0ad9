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


def check_path(robot: Robot, constraint: OrientationConstraint, path: np.ndarray) -> tuple[bool, int, float]:
    """(ok, first bad index or -1, worst angle [rad]) over the states of ``path``."""
    worst, bad = 0.0, -1
    for k, q in enumerate(np.atleast_2d(path)):
        a = constraint.angle(robot, q)
        if a > worst:
            worst = a
        if bad < 0 and a > constraint.tolerance + 1e-9:
            bad = k
    return bad < 0, bad, worst
