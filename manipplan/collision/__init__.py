"""Collision checking: one interface (:class:`CollisionChecker`), two exact backends.

``coal`` (default, through Pinocchio) and ``fcl`` (python-fcl, independent narrowphase).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import BackendNotFound
from .base import Body, CollisionChecker, Contact

if TYPE_CHECKING:
    from ..robot import Robot
    from ..scene.model import Scene

BACKENDS = ("coal", "fcl")


def make_checker(
    robot: Robot, scene: Scene | None = None, backend: str = "coal", *, broadphase: bool = True
) -> CollisionChecker:
    """A collision checker for ``robot`` in ``scene`` with the named backend.

    ``coal`` with ``broadphase=True`` (the default) puts the compiled sphere broadphase in front
    of coal's narrowphase: the same answers, several times faster. ``broadphase=False`` is the
    plain full-model ``pin.computeCollisions`` check.
    """
    from ..scene.model import Scene as _Scene

    scene = scene if scene is not None else _Scene()
    if backend == "coal":
        if broadphase:
            try:
                from .fast import FastCoalChecker

                return FastCoalChecker(robot, scene)
            except BackendNotFound:  # pragma: no cover - numba missing
                pass
        from .coal_backend import CoalChecker

        return CoalChecker(robot, scene)
    if backend == "fcl":
        from .fcl_backend import FclChecker

        return FclChecker(robot, scene)
    raise BackendNotFound(f"unknown collision backend {backend!r}; available: {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "Body", "CollisionChecker", "Contact", "make_checker"]
