"""Collision checking: one interface (:class:`CheckerProtocol` / :class:`CollisionChecker`), the
backends registered as data in :data:`BACKENDS` (see :func:`available_backends`).

``coal`` (default): coal's exact narrowphase through Pinocchio behind the compiled sphere
broadphase (:mod:`.broadphase`); ``coal-plain``: the plain full-model coal check; ``fcl``:
python-fcl, an independent narrowphase (meshes re-read with trimesh) for second opinions.
:class:`~manipplan.collision.analytic.AnalyticChecker` is a backend-free checker of joint-space
obstacles for tests (built directly, not from a robot and a scene).
"""

from __future__ import annotations

import importlib
import importlib.util
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import BackendNotFound
from .base import Body, Capabilities, CheckerProtocol, CollisionChecker, Contact

if TYPE_CHECKING:
    from ..robot import Robot
    from ..scene.model import Scene


@dataclass(frozen=True)
class BackendSpec:
    """A registered collision backend: where its checker class lives and what it needs."""

    name: str
    description: str
    module: str  # the module holding the checker class
    cls: str
    requires: tuple[str, ...]  # importable modules it needs
    install: str  # what to do when they are missing
    capabilities: Capabilities

    def available(self) -> bool:
        return all(importlib.util.find_spec(m) is not None for m in self.requires)

    def load(self) -> type[CollisionChecker]:
        if not self.available():
            missing = [m for m in self.requires if importlib.util.find_spec(m) is None]
            raise BackendNotFound(f"collision backend {self.name!r} needs {', '.join(missing)}: {self.install}")
        return getattr(importlib.import_module(self.module), self.cls)


BACKENDS: dict[str, BackendSpec] = {
    "coal": BackendSpec("coal", "coal (via Pinocchio) behind the compiled sphere broadphase",
                        "manipplan.collision.broadphase", "SphereBroadphaseChecker",
                        ("pinocchio", "coal", "numba"), "pip install pin numba",
                        Capabilities(segment=True, batch=True, distance=True, contacts=True)),
    "coal-plain": BackendSpec("coal-plain", "coal (via Pinocchio), full-model check per state",
                              "manipplan.collision.coal_backend", "CoalChecker",
                              ("pinocchio", "coal"), "pip install pin",
                              Capabilities(distance=True, contacts=True)),
    "fcl": BackendSpec("fcl", "python-fcl, an independent narrowphase (meshes re-read with trimesh)",
                       "manipplan.collision.fcl_backend", "FclChecker",
                       ("pinocchio", "fcl", "trimesh"), "pip install python-fcl trimesh",
                       Capabilities(distance=True, contacts=True)),
}


def available_backends() -> list[str]:
    """Names of the registered backends whose libraries are installed."""
    return [name for name, spec in BACKENDS.items() if spec.available()]


def make_checker(
    robot: Robot, scene: Scene | None = None, backend: str = "coal", *, broadphase: bool = True
) -> CollisionChecker:
    """A collision checker for ``robot`` in ``scene`` with the named backend (see :data:`BACKENDS`).

    ``coal`` puts the compiled sphere broadphase in front of coal's narrowphase (the same answers,
    several times faster); ``broadphase=False`` (or ``"coal-plain"``) is the plain full-model
    ``pin.computeCollisions`` check. When the broadphase cannot model a robot (e.g. a helical
    joint) the plain coal check is used with a warning saying why: never silently.
    """
    from ..scene.model import Scene as _Scene

    scene = scene if scene is not None else _Scene()
    if backend == "coal" and not broadphase:
        backend = "coal-plain"
    spec = BACKENDS.get(backend)
    if spec is None:
        raise BackendNotFound(f"unknown collision backend {backend!r}; available: {', '.join(available_backends())}")
    if backend == "coal":
        try:
            return spec.load()(robot, scene)
        except BackendNotFound as exc:
            if not BACKENDS["coal-plain"].available():
                raise
            warnings.warn(f"sphere broadphase unavailable for robot {robot.name!r} ({exc}); using the plain "
                          "coal check (same answers, slower)", RuntimeWarning, stacklevel=2)
            return BACKENDS["coal-plain"].load()(robot, scene)
    return spec.load()(robot, scene)


__all__ = ["BACKENDS", "BackendSpec", "Body", "Capabilities", "CheckerProtocol", "CollisionChecker", "Contact",
           "available_backends", "make_checker"]
