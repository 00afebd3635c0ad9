"""The registered planners behind the :class:`~manipplan.planning.protocol.Planner` protocol.

* :class:`OmplPlanner`: any OMPL geometric planner (through :mod:`.ompl_bridge`, the only
  module that imports ``ompl``);
* manipplan's own methods: :class:`LinPlanner` (:mod:`.cartesian`), :class:`ChompPlanner` and
  :class:`RrtConnectChompPlanner` (:mod:`.chomp`), :class:`ApfPlanner` (:mod:`.potential`),
  :class:`GridPlanner` (:mod:`.grid`).

Each is a thin adapter: parameter checking and the call into its module. The algorithms live in
those modules, imported on first use (``import manipplan`` stays fast).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .problem import Status
from .protocol import Planner, PlannerOutput

if TYPE_CHECKING:
    from .context import PlanningContext
    from .problem import PlanningProblem


class OmplPlanner(Planner):
    """An OMPL geometric planner (``spec.ompl_class``) on the problem's state space."""

    repairs_segments = True

    def available(self) -> bool:
        try:
            from .ompl_bridge import bound_planners
        except ImportError:  # pragma: no cover - no ompl
            return False
        return self.spec.ompl_class in bound_planners()

    def check_params(self, params: dict[str, Any], *, where: str = "params") -> dict[str, Any]:
        from .ompl_bridge import check_params

        check_params(self.spec, params, where=where)
        return {**self.spec.defaults, **params}

    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        from ..paths import path_length
        from .attempts import run_attempts
        from .ompl_bridge import OmplBridge

        s = problem.settings
        bridge = OmplBridge(problem)
        full_time = self.spec.optimizing and (not self.spec.stop_at_first or bool(s.params.get("optimize_full_time")))
        try:  # settings.attempts > 1: MoveIt's num_planning_attempts, the shortest path kept
            return run_attempts(lambda t, seed: bridge.solve(self.spec, s.params, t, seed), s.attempts,
                                s.time_limit, s.seed, full_time=full_time,
                                length=lambda p: path_length(problem.robot, p))
        finally:
            bridge.close()


class LinPlanner(Planner):
    """Straight line of the tool from the start pose to the goal pose (pose goal, or FK of a
    joint goal). Not a search: it fails with the reason if the line is not feasible."""

    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        from ..paths import validate_path
        from ..scene.model import PoseGoal
        from .cartesian import LinOptions, plan_lin

        robot, goal = problem.robot, problem.goal
        frame = goal.frame if isinstance(goal, PoseGoal) else None
        # the frame's own goal pose (a goal on a point of it: moved back by the point)
        T_goal = goal.frame_target() if isinstance(goal, PoseGoal) else robot.fk(problem.q_goals[0])
        p = self.check_params(problem.settings.params, where="planner.params")
        opts = LinOptions(max_translation_step=float(p["max_translation_step"]),
                          max_rotation_step=float(p["max_rotation_step"]),
                          max_joint_step=float(p["max_joint_step"]))
        res = plan_lin(robot, problem.q_start, T_goal, frame=frame, options=opts)
        if not res.ok or res.path is None:
            status = Status.NO_IK_SOLUTION if res.reason.startswith("IK") else Status.INVALID_PATH
            return PlannerOutput(status=status, message=f"LIN: {res.reason} ({100 * res.fraction:.0f}% of the line done)")
        path = res.path
        # the line must end at a member of the goal set when the goal was given in joint space
        if not isinstance(goal, PoseGoal):
            end = problem.q_goals[0]
            gap = float(np.linalg.norm(robot.distance(path[-1], end)))
            if gap > 1e-3:
                return PlannerOutput(status=Status.INVALID_GOAL, message=(
                    "LIN: the straight line reaches the goal pose in another IK branch than the joint goal "
                    f"(joint distance {gap:.3f} rad)"))
            path = np.vstack([path[:-1], end])
        # collisions along the line (dense), with the evidence
        chk = validate_path(robot, problem.checker, path, problem.settings.validation_resolution)
        if not chk.ok:
            frac = (chk.segment or 0) / max(1, len(path) - 1)
            return PlannerOutput(status=Status.INVALID_PATH, message=(
                f"LIN: the line collides at {100 * frac:.0f}%: {chk.evidence or chk.limit_violation}"))
        return PlannerOutput(status=Status.SOLVED, path=path, params={k: str(v) for k, v in opts.__dict__.items()},
                             vertices=len(path), q_goal=path[-1])


class _TypedParams(Planner):
    """Parameters typed by their registry defaults, ranges checked (``chomp.resolve_params``)."""

    def check_params(self, params: dict[str, Any], *, where: str = "params") -> dict[str, Any]:
        from .params import resolve_params

        return resolve_params(self.name, dict(self.spec.defaults), params)


class ChompPlanner(_TypedParams):
    """CHOMP trajectory optimisation from the straight-line seed (see :mod:`.chomp`)."""

    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        from .chomp import plan_chomp

        return plan_chomp(problem, context)


class RrtConnectChompPlanner(_TypedParams):
    """RRTConnect, shortcut, then CHOMP smoothing kept only if valid (see :mod:`.chomp`)."""

    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        from .chomp import plan_rrtconnect_chomp

        return plan_rrtconnect_chomp(problem, context)


class ApfPlanner(_TypedParams):
    """Artificial potential field on control points along the links (see :mod:`.potential`)."""

    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        from .potential import plan_apf

        return plan_apf(problem, context)


class GridPlanner(Planner):
    """A* (``GridAstar``) or Dijkstra (``GridDijkstra``) over a C-space grid of 2-3 joints."""

    def check_params(self, params: dict[str, Any], *, where: str = "params") -> dict[str, Any]:
        from .grid import GridOptions

        merged = {**self.spec.defaults, **params}
        GridOptions.from_params(merged)
        return merged

    def solve(self, problem: PlanningProblem, context: PlanningContext) -> PlannerOutput:
        from .grid import plan_grid

        return plan_grid(problem, "dijkstra" if self.name == "GridDijkstra" else "astar")
