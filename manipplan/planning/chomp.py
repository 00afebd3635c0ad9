"""CHOMP-style trajectory optimisation (Ratliff et al., "CHOMP: Gradient optimization
techniques for efficient motion planning", ICRA 2009).

The trajectory is ``K`` joint-space waypoints ``xi`` (K, dof) between the fixed start and goal,
on a uniform time grid ``dt = 1 / (K + 1)`` over [0, 1]. The objective is

    U(xi) = U_smooth + lambda * U_obs
    U_smooth = 1/2 * integral |xi'(t)|^2 dt      = 1 / (2 dt) * sum_k |xi_{k+1} - xi_k|^2
    U_obs    = integral sum_b c(d_b(xi(t))) dt  = dt * sum_k sum_b c(d_b(xi_k))
               (times |x_b'(t)|, the workspace speed of the ball, with ``velocity_weighting``)

where ``b`` runs over the *control points*: the covering spheres of the robot's collision meshes
(and attached objects) that the sphere broadphase builds (``SphereBroadphaseChecker.model``: centre in
its joint frame, radius). ``d_b`` is the signed distance from ball ``b`` to the nearest world
obstacle it is checked against (allowed-collision pairs are skipped), minus the checker's
padding; obstacles are solid primitives with analytic signed distance and gradient (box, sphere,
cylinder, capsule; meshes as their local bounding box, as the broadphase does). ``c`` is CHOMP's
cost: 0 for d > eps, (eps - d)^2 / (2 eps) for 0 <= d <= eps, eps / 2 - d for d < 0.

The gradient of the ball cost is mapped to joint space through the point Jacobian of the ball
centre, from the compiled FK's joint placements (``a x (p - o)`` per revolute joint: Pinocchio's
world-aligned joint Jacobian shifted to the point, which the tests compare it with). The
objective and the optimiser are in :mod:`manipplan.planning.chomp_optimise`; this module holds
the planners (CHOMP, RRTConnect+CHOMP), the smoother and their helpers.
The update is CHOMP's covariant step ``xi <- xi - eta * M^-1 grad U`` with the smoothness metric
``M = A / dt`` (A = tridiag(-1, 2, -1), inverted once), so the smoothness part is exactly
``eta * (xi - straight line)``; the step is capped at ``max_step`` rad per waypoint and
projected onto the joint limits.

The balls cover the link meshes (conservative) and self-collision is not in the objective, so
the optimiser never decides validity: iterates are checked densely with the problem's planning
checker at ``problem.dense_resolution`` and only a checked iterate is ever returned as valid.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from .chomp_optimise import (  # noqa: F401  (public here too)
    SUBSTEPS,
    ChompObjective,
    ChompRun,
    ObstacleStats,
    chomp_cost,
    optimise,
)
from .control_points import ControlPoints, control_points, primitive_sdf  # noqa: F401  (public here too)
from .params import resolve_params, spec_defaults
from .problem import Status
from .protocol import PlannerOutput, nearest_goal, refuse_constraints

if TYPE_CHECKING:
    from ..collision.base import CollisionChecker
    from ..paths import PathCheck
    from ..robot import Robot
    from .context import PlanningContext
    from .problem import PlanningProblem

LIMIT_MARGIN = 0.02  # [rad] optimised waypoints keep this far inside the joint limits


# --------------------------------------------------------------------------- helpers
def waypoint_box(robot: Robot, q_start: np.ndarray, q_goal: np.ndarray, K: int, *,
                 margin: float = LIMIT_MARGIN, ramp: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """Per-waypoint bounds (K, dof) for K interior waypoints: the joint limits shrunk by
    ``margin`` [rad], relaxed near an end that lies within the margin (linearly over ``ramp`` of
    the trajectory), so the path leaves such an end instead of riding along the limit."""
    lo0, hi0 = joint_box(robot, margin=margin)
    s = (np.arange(1, K + 1, dtype=float) / (K + 1))[:, None]
    w0 = np.clip(1.0 - s / ramp, 0.0, 1.0)  # weight of the start's relaxation
    w1 = np.clip(1.0 - (1.0 - s) / ramp, 0.0, 1.0)
    with np.errstate(invalid="ignore"):  # inf - inf on continuous joints
        lo = lo0 - w0 * np.maximum(0.0, lo0 - q_start) - w1 * np.maximum(0.0, lo0 - q_goal)
        hi = hi0 + w0 * np.maximum(0.0, q_start - hi0) + w1 * np.maximum(0.0, q_goal - hi0)
    lo = np.where(robot.continuous, -np.inf, lo)
    hi = np.where(robot.continuous, np.inf, hi)
    return lo, hi


def joint_box(robot: Robot, *ends: np.ndarray, margin: float = LIMIT_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits shrunk by ``margin`` [rad] (continuous joints: unbounded), widened again
    to contain the given end configurations. Optimised paths are projected onto this box: a path
    riding exactly on a limit makes the timed spline overshoot it."""
    lo = np.where(robot.continuous, -np.inf, robot.lower + margin)
    hi = np.where(robot.continuous, np.inf, robot.upper - margin)
    for q in ends:
        lo = np.minimum(lo, q)
        hi = np.maximum(hi, q)
    return lo, hi


def _unwrap(robot: Robot, path: np.ndarray) -> np.ndarray:
    """The path with continuous joints unwrapped (consecutive differences taken the short way)."""
    path = np.asarray(path, dtype=float)
    out = np.empty_like(path)
    out[0] = path[0]
    for i in range(1, len(path)):
        out[i] = out[i - 1] + robot.distance(path[i - 1], path[i])
    return out


def _assemble(robot: Robot, q_start: np.ndarray, xi: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    mid = robot.wrap(xi) if robot.continuous.any() else xi
    return np.vstack([q_start, mid, q_goal])


def resample_keep_vertices(path: np.ndarray, segments: int) -> np.ndarray:
    """The polyline ``path`` (M, dof) resampled to about ``segments`` segments of similar length,
    keeping every vertex (so the resampled path is the same polyline)."""
    path = np.asarray(path, dtype=float)
    L = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = float(L.sum())
    if total <= 0 or len(path) < 2:
        return path.copy()
    n = np.maximum(1, np.round(segments * L / total).astype(int))
    parts = [path[:1]]
    for i in range(len(L)):
        s = np.arange(1, n[i] + 1, dtype=float)[:, None] / n[i]
        parts.append(path[i] + s * (path[i + 1] - path[i]))
    return np.vstack(parts)


def _validator(problem: PlanningProblem, checker: CollisionChecker, q_start: np.ndarray,
               q_goal: np.ndarray) -> Callable[[np.ndarray], PathCheck]:
    from ..paths import validate_path

    robot = problem.robot
    res = problem.dense_resolution

    def check(xi: np.ndarray) -> PathCheck:
        return validate_path(robot, checker, _assemble(robot, q_start, xi, q_goal), res)

    return check


def _evidence(check: PathCheck | None, n_segments: int) -> str:
    if check is None:
        return "no dense check failed (time ran out first)"
    where = f"segment {check.segment} of {n_segments}" if check.segment is not None else "?"
    return f"{check.evidence or check.limit_violation} on {where}"


# --------------------------------------------------------------------------- planner / smoother
def _points(problem: PlanningProblem, context: PlanningContext | None) -> ControlPoints:
    return context.control_points if context is not None else control_points(problem)


def plan_chomp(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "CHOMP" planner: optimise from the straight joint-space line to the nearest goal."""
    refuse_constraints(problem, "CHOMP")
    s = problem.settings
    t0 = time.perf_counter()
    p = resolve_params("CHOMP", spec_defaults("CHOMP"), s.params)
    robot = problem.robot
    q0 = problem.q_start
    qg = nearest_goal(problem, q0)
    qg_unwrapped = q0 + robot.distance(q0, qg)
    pts = _points(problem, context)
    obj = ChompObjective(pts, q0, qg_unwrapped, p["waypoints"], epsilon=p["epsilon"],
                         weight=p["obstacle_weight"], velocity_weighting=p["velocity_weighting"])
    xi0 = obj.line.copy()
    U0 = obj.value(xi0)
    lo, hi = waypoint_box(robot, q0, qg_unwrapped, obj.K)
    run = optimise(obj, xi0, validate=_validator(problem, problem.planner_checker, q0, qg), lower=lo, upper=hi,
                   learning_rate=p["learning_rate"], max_step=p["max_step"], iterations=p["iterations"],
                   t_end=t0 + s.time_limit, restarts=p["restarts"], rng=np.random.default_rng(s.seed))
    params = {k: str(v) for k, v in p.items()}
    extra: dict[str, Any] = {
        "objective_before": U0,
        "objective_after": run.objective,
        "iterations": run.iterations,
        "attempts": run.attempts,
        "min_sphere_clearance": run.stats.min_clearance if run.stats else math.nan,
    }
    if run.valid:
        return PlannerOutput(status=Status.SOLVED, path=_assemble(robot, q0, run.xi, qg), params=params,
                             vertices=obj.K + 2, extra=extra)
    status = Status.TIMEOUT if run.timed_out else Status.APPROXIMATE
    why = (f"time limit {s.time_limit:g} s reached" if run.timed_out
           else f"converged in collision ({run.attempts} attempt(s))")
    msg = (f"CHOMP: the optimised trajectory still collides after {run.iterations} iterations, {why}: "
           f"{_evidence(run.check, obj.K + 1)}")
    return PlannerOutput(status=status, message=msg, params=params, vertices=obj.K + 2, extra=extra)


@dataclass(frozen=True)
class SmoothResult:
    """What :func:`chomp_smooth` returns: ``path`` is the smoothed path when ``improved``, else
    the input path; the objectives are of the resampled input and of ``path``."""

    path: np.ndarray
    improved: bool
    objective_before: float
    objective_after: float
    iterations: int
    message: str = ""


def chomp_smooth(
    problem: PlanningProblem,
    path: np.ndarray,
    *,
    params: dict[str, Any] | None = None,
    time_limit: float | None = None,
    checker: CollisionChecker | None = None,
    context: PlanningContext | None = None,
) -> SmoothResult:
    """CHOMP-optimise a (valid) path between its ends; keep the result only if it passes the
    dense check with ``checker`` (default: the problem's planning checker) at
    ``problem.dense_resolution``, else return ``path`` unchanged.

    The path is resampled to about ``waypoints`` + 1 segments keeping its vertices (the same
    polyline), so ``objective_before`` is the objective of the input path itself.
    ``params``: the CHOMP parameters (``iterations``, ``learning_rate``, ``obstacle_weight``,
    ``epsilon``, ``waypoints``, ``max_step``, ``velocity_weighting``); ``time_limit`` [s]
    defaults to ``settings.simplify_time_limit``.
    """
    defaults = {k: v for k, v in spec_defaults("CHOMP").items() if k != "restarts"}
    p = resolve_params("chomp_smooth", defaults, params or {})
    t0 = time.perf_counter()
    robot = problem.robot
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if len(path) < 2:
        raise PlanningError("chomp_smooth needs a path of at least 2 waypoints")
    checker = checker or problem.planner_checker
    un = _unwrap(robot, path)
    dense = resample_keep_vertices(un, p["waypoints"] + 1)
    q0, qg = path[0], path[-1]
    obj = ChompObjective(_points(problem, context), un[0], un[-1], len(dense) - 2, epsilon=p["epsilon"],
                         weight=p["obstacle_weight"], velocity_weighting=p["velocity_weighting"])
    U0 = obj.value(dense[1:-1])  # the input path itself
    validate = _validator(problem, checker, q0, qg)
    lo, hi = waypoint_box(robot, un[0], un[-1], obj.K)
    xi0 = np.clip(dense[1:-1], lo, hi)  # off the joint limits (the input may ride on one)
    start_valid = validate(xi0).ok
    budget = problem.settings.simplify_time_limit if time_limit is None else float(time_limit)
    run = optimise(obj, xi0, validate=validate, lower=lo, upper=hi, learning_rate=p["learning_rate"],
                   max_step=p["max_step"], iterations=p["iterations"], t_end=t0 + budget,
                   start_valid=start_valid)
    if run.valid and run.objective < U0 - 1e-12:
        return SmoothResult(_assemble(robot, q0, run.xi, qg), True, U0, run.objective, run.iterations)
    why = "no smoothed iterate passed the dense check" if not run.valid else "no lower-objective valid iterate"
    return SmoothResult(path, False, U0, U0, run.iterations, why)


def plan_rrtconnect_chomp(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "RRTConnect+CHOMP" planner: OMPL RRTConnect, shortcutting, then CHOMP smoothing."""
    refuse_constraints(problem, "RRTConnect+CHOMP")
    from dataclasses import replace

    from ..paths import shortcut
    from .context import PlanningContext
    from .registry import get_planner

    s = problem.settings
    name = "RRTConnect+CHOMP"
    p = resolve_params(name, spec_defaults(name), s.params)
    # RRTConnect through the planner protocol, on the same problem with RRTConnect's settings
    rrt = replace(problem, settings=replace(s, name="RRTConnect", params={"range": p["range"]}))
    out = get_planner("RRTConnect").solve(rrt, context.for_problem(rrt) if context else PlanningContext(rrt))
    params = {k: str(v) for k, v in p.items()}
    if out.path is None:
        return PlannerOutput(status=out.status, params=params, vertices=out.vertices,
                             message=f"RRTConnect+CHOMP: {out.message or 'RRTConnect found no path'}")
    extra: dict[str, Any] = {}
    raw = np.asarray(out.path, dtype=float)
    budget = s.simplify_time_limit
    t0 = time.perf_counter()
    pc = problem.planner_checker
    src = raw
    if p["shortcut"] and len(raw) > 2:
        src = shortcut(problem.robot, pc.is_valid, raw, resolution=problem.dense_resolution, time_limit=0.4 * budget,
                       rng=np.random.default_rng(s.seed))
    chomp_p = {k: v for k, v in p.items() if k not in ("range", "shortcut")}
    left = max(0.05, budget - (time.perf_counter() - t0))
    sm = chomp_smooth(problem, src, params=chomp_p, time_limit=left, context=context)
    extra.update({
        "objective_before": sm.objective_before,
        "objective_after": sm.objective_after,
        "iterations": sm.iterations,
        "smoothed": sm.improved,
        "rrt_waypoints": len(raw),
    })
    if not sm.improved and sm.message:
        extra["smoothing_note"] = sm.message
    return PlannerOutput(status=Status.SOLVED, path=sm.path, params=params, vertices=out.vertices, extra=extra)
