"""manipplan's own planning methods, run through the same registry, ``solve()`` and report.

Each method takes a :class:`PlanningProblem` and returns ``(path | None, status, message, extra)``;
``solve()`` then re-validates, simplifies and reports exactly as for OMPL planners.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .problem import PlanningProblem
from .registry import PlannerSpec

MethodOutput = tuple[np.ndarray | None, str, str, dict[str, Any]]
METHODS: dict[str, Callable[[PlanningProblem], MethodOutput]] = {}


def method(name: str) -> Callable[[Callable[[PlanningProblem], MethodOutput]], Callable[[PlanningProblem], MethodOutput]]:
    def deco(fn: Callable[[PlanningProblem], MethodOutput]) -> Callable[[PlanningProblem], MethodOutput]:
        METHODS[name] = fn
        return fn

    return deco


def run_method(spec: PlannerSpec, problem: PlanningProblem) -> MethodOutput:
    fn = METHODS.get(spec.name)
    if fn is None:  # a registry entry without an implementation below
        from ..errors import PlanningError

        raise PlanningError(f"planner {spec.name!r} is registered but has no implementation")
    return fn(problem)


@method("LIN")
def _lin(problem: PlanningProblem) -> MethodOutput:
    """Straight line of the tool from the start pose to the goal pose (pose goal, or FK of a
    joint goal). Not a search: it fails with the reason if the line is not feasible."""
    from ..scene.model import PoseGoal
    from .cartesian import LinOptions, plan_lin

    robot = problem.robot
    goal = problem.goal
    frame = goal.frame if isinstance(goal, PoseGoal) else None
    T_goal = goal.pose.matrix() if isinstance(goal, PoseGoal) else robot.fk(problem.q_goals[0])
    p = problem.settings.params
    opts = LinOptions(
        max_translation_step=float(p.get("max_translation_step", 0.005)),
        max_rotation_step=float(p.get("max_rotation_step", 0.02)),
        max_joint_step=float(p.get("max_joint_step", 0.1)),
    )
    res = plan_lin(robot, problem.q_start, T_goal, frame=frame, options=opts)
    if not res.ok or res.path is None:
        status = "no_ik_solution" if res.reason.startswith("IK") else "invalid_path"
        return None, status, f"LIN: {res.reason} ({100 * res.fraction:.0f}% of the line done)", {}
    path = res.path
    # the line must end at a member of the goal set when the goal was given in joint space
    if not isinstance(goal, PoseGoal):
        end = problem.q_goals[0]
        if np.linalg.norm(robot.distance(path[-1], end)) > 1e-3:
            return None, "invalid_goal", (
                "LIN: the straight line reaches the goal pose in another IK branch than the joint goal "
                f"(joint distance {np.linalg.norm(robot.distance(path[-1], end)):.3f} rad)"), {}
        path = np.vstack([path[:-1], end])
    else:
        problem.q_goals = [path[-1]]
    # collisions along the line (dense), with the evidence
    checker = problem.checker
    from ..paths import validate_path

    chk = validate_path(robot, checker, path, problem.settings.validation_resolution)
    if not chk.ok:
        frac = (chk.segment or 0) / max(1, len(path) - 1)
        return None, "invalid_path", f"LIN: the line collides at {100 * frac:.0f}%: {chk.evidence or chk.limit_violation}", {}
    return path, "solved", "", {"params": {k: str(v) for k, v in opts.__dict__.items()}, "vertices": len(path)}


@method("GridAstar")
def _grid_astar(problem: PlanningProblem) -> MethodOutput:
    """A* over a C-space grid of 2-3 joints (see :mod:`manipplan.planning.grid`)."""
    from .grid import plan_grid

    return plan_grid(problem, "astar")


@method("GridDijkstra")
def _grid_dijkstra(problem: PlanningProblem) -> MethodOutput:
    """Dijkstra over a C-space grid of 2-3 joints (see :mod:`manipplan.planning.grid`)."""
    from .grid import plan_grid

    return plan_grid(problem, "dijkstra")


@method("CHOMP")
def _chomp(problem: PlanningProblem) -> MethodOutput:
    """CHOMP trajectory optimisation from the straight-line seed (see planning/chomp.py)."""
    from .chomp import plan_chomp

    return plan_chomp(problem)


@method("RRTConnect+CHOMP")
def _rrtconnect_chomp(problem: PlanningProblem) -> MethodOutput:
    """RRTConnect, shortcut, then CHOMP smoothing kept only if valid (see planning/chomp.py)."""
    from .chomp import plan_rrtconnect_chomp

    return plan_rrtconnect_chomp(problem)


@method("APF")
def _apf(problem: PlanningProblem) -> MethodOutput:
    """Artificial potential field on control points along the links (see planning/potential.py)."""
    from .potential import plan_apf

    return plan_apf(problem)
