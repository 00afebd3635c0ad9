"""What is derived from a :class:`~manipplan.planning.PlanningProblem` while solving it.

A :class:`PlanningContext` is built once per problem (by :func:`manipplan.planning.solve` or
:func:`manipplan.pipeline.run`) and handed to the planner and the validation steps. It holds the
independent validator, the certified validator, the control-point sphere model of the planning
checker and the replan round, each built on first use; the certified validator's build may be
begun earlier on another thread (:meth:`PlanningContext.prefetch_certified_validator`, which
:func:`~manipplan.planning.solve` calls before the shortcutter's compiled call), its first use
then waiting for it. The problem itself stays immutable.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..collision.base import CollisionChecker
    from .problem import PlanningProblem


@dataclass(eq=False)
class PlanningContext:
    """Derived objects of one problem (see the module docstring). ``replan_round`` counts the
    singularity re-plans that led to this problem (0: the first plan)."""

    problem: PlanningProblem
    replan_round: int = 0
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)
    _pending: dict[str, threading.Thread] = field(default_factory=dict, repr=False)  # begun by prefetch

    def _get(self, key: str, build: Any) -> Any:  # noqa: ANN401
        self._join(key)
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def _join(self, key: str) -> None:
        """Wait for ``key``'s build begun by :meth:`prefetch_certified_validator` (if any)."""
        pending = self._pending.pop(key, None)
        if pending is not None:
            pending.join()

    def prefetch_certified_validator(self) -> None:
        """Begin building :attr:`certified_validator` on another thread, for a caller about to
        spend a while in compiled code that releases the interpreter (the shortcutter's ctypes
        call): its Python set-up (~1.3 ms on an MBM Panda problem) then runs on the other core.
        The first access waits for it; should the build fail there, the access builds it again
        and raises as it always did. Nothing when it is built or begun already."""
        key = "certified_validator"
        if key in self._cache or key in self._pending:
            return
        build = self._build_certified

        def run() -> None:
            # hand the interpreter straight back: Thread.start() waits for this thread to begin,
            # and would otherwise wait for the interpreter until this build released it (~1 ms)
            time.sleep(0)
            try:
                value = build()
            except Exception:  # noqa: BLE001 - built again, and raised, at the first access
                return
            self._cache.setdefault(key, value)

        t = threading.Thread(target=run, name="manipplan-certified-validator", daemon=True)
        self._pending[key] = t
        t.start()

    @property
    def validator(self) -> CollisionChecker:
        """The independent checker (``settings.validation_backend``); the problem's checker when
        that is the same backend."""
        def build() -> CollisionChecker:
            from ..collision import make_checker

            p = self.problem
            name = p.settings.validation_backend
            return p.checker if name == p.checker.backend else make_checker(p.robot, p.scene, name)

        return self._get("validator", build)

    @property
    def certified_validator(self) -> Any:  # noqa: ANN401 - collision.certified.CertifiedValidator
        """The certified path validator of the problem's (unpadded) checker."""
        return self._get("certified_validator", self._build_certified)

    def _build_certified(self) -> Any:  # noqa: ANN401
        from ..collision.certified import CertifiedValidator

        return CertifiedValidator(self.problem.checker)

    @property
    def control_points(self) -> Any:  # noqa: ANN401 - planning.chomp.ControlPoints
        """The control-point spheres of the planning checker (CHOMP, the potential field)."""
        def build() -> Any:  # noqa: ANN401
            from .control_points import control_points

            return control_points(self.problem)

        return self._get("control_points", build)

    def for_problem(self, problem: PlanningProblem) -> PlanningContext:
        """A context for ``problem`` (a variant of this one's): shares what does not depend on
        the planning checker or the start/goal (the validators), rebuilds the rest."""
        ctx = PlanningContext(problem, self.replan_round)
        self._join("certified_validator")
        if problem.checker is self.problem.checker and problem.scene is self.problem.scene \
                and problem.settings.validation_backend == self.problem.settings.validation_backend:
            for key in ("validator", "certified_validator"):
                if key in self._cache:
                    ctx._cache[key] = self._cache[key]
        return ctx
