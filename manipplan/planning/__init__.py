"""Planning: problems and results, the OMPL bridge, the planner registry, solving."""

from __future__ import annotations

from .problem import PlannerSettings, PlanningProblem, PlanResult, Status, build_problem
from .registry import PLANNERS, PlannerSpec, available_planners, get_planner_spec
from .solve import solve

__all__ = [
    "PLANNERS",
    "PlanResult",
    "PlannerSettings",
    "PlannerSpec",
    "PlanningProblem",
    "Status",
    "available_planners",
    "build_problem",
    "get_planner_spec",
    "solve",
]
