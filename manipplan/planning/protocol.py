"""The planner protocol: one interface for every planner, one typed output.

Every planner (OMPL's, LIN, CHOMP, APF, the grid searches, and any a user registers with
:func:`manipplan.planning.registry.register_planner`) is a :class:`Planner`:

* ``name`` and ``spec`` (its registry entry: defaults, description, whether shortcutting or
  segment repair may touch its path);
* ``check_params(params, where=...)``: refuse unknown parameters and bad values before planning
  (a :class:`~manipplan.errors.PlanningError` naming ``where``, the parameter and the valid ones);
* ``solve(problem, context)`` → :class:`PlannerOutput`: a :class:`~manipplan.planning.Status`,
  the raw path (only when SOLVED), a message, the parameters used and extra evidence.

:func:`manipplan.planning.solve` wraps any planner the same way: it checks the path connects start
and goal, shortcuts it (if the spec allows), re-validates it densely and reports.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from .problem import Status

if TYPE_CHECKING:
    from .context import PlanningContext
    from .problem import PlanningProblem
    from .registry import PlannerSpec


@dataclass(frozen=True, kw_only=True)
class PlannerOutput:
    """What a planner returns. ``path`` is set exactly when ``status`` is SOLVED.

    ``params``: the parameters the planner ran with (as strings, for the report and the
    benchmark DB); ``vertices``: planner-data vertices (tree/roadmap/grid size);
    ``plan_time`` [s]: the planner's own solve time (None: :func:`solve` measures the call);
    ``q_goal``: the goal-set member reached when the planner chose it (e.g. LIN's IK end state);
    ``extra``: method-specific evidence (e.g. CHOMP's objective before and after).
    """

    status: Status
    path: np.ndarray | None = None
    message: str = ""
    params: dict[str, str] | None = None
    vertices: int = 0
    plan_time: float | None = None
    n_motion_checks: int = 0
    q_goal: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.status, Status):
            raise TypeError(f"PlannerOutput.status must be a Status, got {self.status!r}")
        if self.status is Status.SOLVED and self.path is None:
            raise PlanningError("a planner reported SOLVED without a path")
        if self.status is not Status.SOLVED and self.path is not None:
            raise PlanningError(f"a planner returned a path with status {self.status.value}")


class Planner(abc.ABC):
    """One planner behind the common protocol (see the module docstring)."""

    #: may solve() re-plan a grazing segment of this planner's path with RRTConnect at the
    #: validation resolution (only for sampling planners: it would change an optimised curve)
    repairs_segments: bool = False

    def __init__(self, spec: PlannerSpec) -> None:
        self.spec = spec

    @property
    def name(self) -> str:
        return self.spec.name

    def available(self) -> bool:
        """Can it run here (e.g. OMPL planners the installed wheel binds)?"""
        return True

    def check_params(self, params: dict[str, Any], *, where: str = "params") -> dict[str, Any]:
        """The parameters merged over the registry defaults, values coerced; raises a
        :class:`PlanningError` prefixed with ``where`` for an unknown name or a bad value.

        The default: every parameter must be one of the registry defaults' names; numeric
        defaults take finite numbers > 0 (override for other rules).
        """
        out = dict(self.spec.defaults)
        for k, v in params.items():
            if k not in self.spec.defaults:
                raise unknown_parameter(where, self.name, k, list(self.spec.defaults))
            default = self.spec.defaults[k]
            if isinstance(default, int | float) and not isinstance(default, bool):
                try:
                    x = float(v) if not isinstance(v, bool) else math.nan
                except (TypeError, ValueError, OverflowError):
                    x = math.nan
                if not math.isfinite(x) or x <= 0:
                    raise PlanningError(f"{where}: planner {self.name} parameter {k!r}: expected a number > 0 "
                                        f"(default {default}), got {v!r}")
                out[k] = x
            else:
                out[k] = v
        return out

    @abc.abstractmethod
    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        """Plan ``problem`` with ``problem.settings`` (params, time limit, seed). Planning
        failures are statuses; bad parameters raise :class:`PlanningError`."""


def refuse_constraints(problem: PlanningProblem, planner: str) -> None:
    """For planners that cannot keep path constraints: a PlanningError when the problem has some."""
    if problem.constraints:
        raise PlanningError(f"planner {planner} does not handle path constraints; use an OMPL planner")


def nearest_goal(problem: PlanningProblem, q: np.ndarray) -> np.ndarray:
    """The member of the problem's goal set nearest to ``q`` in joint space (wrapping continuous joints)."""
    robot = problem.robot
    return min(problem.q_goals, key=lambda g: float(np.linalg.norm(robot.distance(q, g))))


def unknown_parameter(where: str, planner: str, key: str, known: list[str]) -> PlanningError:
    """The error for a parameter a planner does not have (with a did-you-mean hint)."""
    import difflib

    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return PlanningError(f"{where}: planner {planner} has no parameter {key!r}{hint} "
                         f"(its parameters: {', '.join(sorted(known)) or 'none'})")
