"""What is derived from a :class:`~manipplan.planning.PlanningProblem` while solving it.

A :class:`PlanningContext` is built once per problem (by :func:`manipplan.planning.solve` or
:func:`manipplan.pipeline.run`) and handed to the planner and the validation steps. It holds the
independent validator, the certified validator, the control-point sphere model of the planning
checker and the replan round, each built on first use. The problem itself stays immutable.
"""

from __future__ import annotations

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

    def _get(self, key: str, build: Any) -> Any:  # noqa: ANN401
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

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
        def build() -> Any:  # noqa: ANN401
            from ..collision.certified import CertifiedValidator

            return CertifiedValidator(self.problem.checker)

        return self._get("certified_validator", build)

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
        if problem.checker is self.problem.checker and problem.scene is self.problem.scene \
                and problem.settings.validation_backend == self.problem.settings.validation_backend:
            for key in ("validator", "certified_validator"):
                if key in self._cache:
                    ctx._cache[key] = self._cache[key]
        return ctx
