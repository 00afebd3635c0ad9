"""Planning: problems and results, the planner protocol and registry, the OMPL bridge, solving."""

from __future__ import annotations

from .context import PlanningContext
from .problem import (
    Backend,
    EdgeValidation,
    PlannerSettings,
    PlanningProblem,
    PlanResult,
    Status,
    build_problem,
)
from .protocol import Planner, PlannerOutput
from .registry import (
    PLANNERS,
    PlannerFamily,
    PlannerSpec,
    available_planners,
    get_planner,
    get_planner_spec,
    register_planner,
    unregister_planner,
)
from .solve import solve

__all__ = [
    "PLANNERS",
    "Backend",
    "EdgeValidation",
    "PlanResult",
    "Planner",
    "PlannerFamily",
    "PlannerOutput",
    "PlannerSettings",
    "PlannerSpec",
    "PlanningContext",
    "PlanningProblem",
    "Status",
    "available_planners",
    "build_problem",
    "get_planner",
    "get_planner_spec",
    "register_planner",
    "solve",
    "unregister_planner",
]
