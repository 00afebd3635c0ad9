"""Solve a :class:`PlanningProblem`: plan, simplify, re-validate. Nothing invalid leaves here.

The returned path has been checked waypoint by waypoint against the joint limits and, densely
(``settings.validation_resolution`` rad between checked states), for collisions with both the
planning backend and the independent one (python-fcl by default). If the simplified path fails,
the raw planner path is tried; if that fails too the status is ``invalid_path`` with evidence.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..paths import path_length, shortcut, validate_path
from .context import PlanningContext
from .problem import EdgeValidation, PlanningProblem, PlanResult, Status
from .protocol import Planner, PlannerOutput
from .registry import get_planner


def validate_for_return(problem: PlanningProblem, path: np.ndarray,  # noqa: ANN201
                        context: PlanningContext | None = None, notes: list[str] | None = None,
                        grazing: list[int] | None = None):
    """Dense check with the planning backend, then with the independent backend.

    With ``settings.edge_validation == "certified"`` the planning backend's check is the
    certified one (every segment proven free as a continuous motion, see
    :mod:`manipplan.collision.certified`) instead of states at ``validation_resolution``; the
    independent backend's dense check follows either way. ``notes`` collects what the report
    should say (a path too close to certify); ``grazing`` the index of the segment that could
    not be certified when the dense check accepted the path instead.
    """
    context = context or PlanningContext(problem)
    res = problem.settings.validation_resolution
    if problem.settings.edge_validation is EdgeValidation.CERTIFIED:
        first = context.certified_validator.validate_path(problem.robot, path)
        clearance = getattr(first, "min_clearance", -1.0)
        if not first.ok and not first.limit_violation and clearance is not None and clearance > 0:
            # the path touches an obstacle within the certificate's tolerance (0.1 mm) without a
            # penetration found: no proof is possible there; fall back to the dense check
            dense = validate_path(problem.robot, problem.checker, path, res)
            if dense.ok:
                note = (f"path passes within {1000 * clearance:.3f} mm of an obstacle: not certifiable, "
                        f"checked densely at {res} rad instead")
                if notes is not None and note not in notes:
                    notes.append(note)
                if grazing is not None and first.segment is not None:
                    grazing.append(int(first.segment))
                first = dense
    else:
        first = validate_path(problem.robot, problem.checker, path, res)
    if not first.ok:
        return first
    indep = context.validator
    if indep is problem.checker:
        return first
    # the independent check passing keeps the first result (it says how the path was proven:
    # certified or dense, and its counts); a failing one is returned for its message
    second = validate_path(problem.robot, indep, path, res)
    return first if second.ok else second


def _replan_segment(problem: PlanningProblem, path: np.ndarray, k: int, deadline: float,
                    context: PlanningContext, certified: bool = False) -> np.ndarray | None:
    """Path with segment k (path[k] → path[k+1]) replaced by an RRTConnect sub-plan checked at the
    validation resolution, or None if that fails within the deadline. ``certified``: the
    sub-plan's edges are certified (a segment that grazes a body within the certificate's
    tolerance passes the sampled check, so only certified edges can route around it)."""
    from dataclasses import replace

    s = problem.settings
    budget = deadline - time.perf_counter()
    if budget <= 0.01:
        return None
    sub = replace(problem, q_start=path[k], q_goals=(path[k + 1],),
                  settings=replace(s, name="RRTConnect", params={}, seed=s.seed + 7919 * (k + 1),
                                   resolution=min(problem.resolution, s.validation_resolution), time_limit=budget, attempts=1))
    if certified:
        from ..collision.certified import CertifiedChecker

        sub = replace(sub, planning_checker=CertifiedChecker(sub.planner_checker, context.certified_validator))
    if not (sub.planner_checker.is_valid(path[k]) and sub.planner_checker.is_valid(path[k + 1])):
        return None
    out = get_planner("RRTConnect").solve(sub, context.for_problem(sub))
    if out.path is None:
        return None
    piece = np.asarray(out.path, dtype=float)
    left = deadline - time.perf_counter()
    if len(piece) > 2 and s.simplify and left > 0:
        piece = _shorten_detour(problem, sub, piece, context, min(s.simplify_time_limit, left))
    return np.vstack([path[:k], piece, path[k + 2 :]])


def _shorten_detour(problem: PlanningProblem, sub: PlanningProblem, piece: np.ndarray, context: PlanningContext,
                    time_limit: float) -> np.ndarray:
    """RRTConnect's raw detour ``piece`` (the sub-problem ``sub``'s path) shortened before it is
    spliced in (a raw detour made the answers that needed one up to 2x longer in time). With
    certified edges: the shortcutter with the planner's own checks, kept when the certificate
    proves it free (else it would need repairing again), else the detour's waypoints reduced with
    certified segments; with discrete edges, the shortcutter with the sub-plan's checks."""
    from ..collision.certified import CertifiedChecker

    robot, seed = problem.robot, sub.settings.seed
    if problem.settings.edge_validation is not EdgeValidation.CERTIFIED:
        return shortcut(robot, sub.planner_checker.is_valid, piece, resolution=sub.resolution, time_limit=time_limit,
                        rng=np.random.default_rng(seed))
    cert = context.certified_validator
    fast = shortcut(robot, problem.planner_checker.is_valid, piece, resolution=sub.resolution,
                    time_limit=time_limit, rng=np.random.default_rng(seed))
    if cert.validate_path(robot, fast).ok:
        return fast
    inner = sub.planner_checker
    checker = inner if isinstance(inner, CertifiedChecker) else CertifiedChecker(inner, cert)
    return shortcut(robot, checker.is_valid, piece, resolution=sub.resolution, time_limit=time_limit,
                    rng=np.random.default_rng(seed), max_attempts=0)


def solve(problem: PlanningProblem, context: PlanningContext | None = None) -> PlanResult:
    """Plan with ``problem.settings.name``; never raises for planning failures (see Status).

    ``context`` holds what is derived from the problem (validators, control points); built here
    when not given (:func:`manipplan.pipeline.run` passes its own, shared with the later checks).
    """
    s = problem.settings
    context = context or PlanningContext(problem)
    planner = get_planner(s.name)
    result = PlanResult(status=Status.TIMEOUT, planner=planner.name, params=dict(s.params), seed=s.seed,
                        q_start=problem.q_start)
    result.timings["ik"] = problem.ik_time_s
    if problem.issue is not None:
        result.status, result.message = problem.issue, problem.evidence
        return result
    out = _plan(problem, planner, context, result)
    if out.path is None:
        result.status = out.status
        result.message = out.message or f"{planner.name} found no path within {s.time_limit:g} s"
        return result
    raw = result.raw_path = np.asarray(out.path, dtype=float)
    q_goals = (out.q_goal,) if out.q_goal is not None else problem.q_goals
    why = _endpoint_gap(problem, raw, q_goals)
    if why:  # planners must connect the given start to a goal-set member
        result.status = Status.INVALID_PATH
        result.message = f"{planner.name} returned a path that does not connect start and goal ({why}); discarded"
        return result
    result.length_raw = path_length(problem.robot, raw)
    d = [np.linalg.norm(problem.robot.distance(raw[-1], g)) for g in q_goals]
    result.q_goal = q_goals[int(np.argmin(d))]  # which goal-set member was reached

    t1 = time.perf_counter()
    if s.edge_validation is EdgeValidation.CERTIFIED and _shortcuts(problem, planner, raw):
        context.prefetch_certified_validator()  # built while the shortcutter runs in compiled code
    path, why = _simplify(problem, planner, raw)
    result.timings["simplify"] = time.perf_counter() - t1
    if path is None:
        result.status, result.message = Status.INVALID_PATH, why
        return result
    t2 = time.perf_counter()
    path, check = _validate(problem, planner, context, raw, path, result)
    result.timings["validate"] = time.perf_counter() - t2
    result.validation = check
    if not check.ok:
        result.status = Status.INVALID_PATH
        where = check.limit_violation or check.evidence
        result.message = (
            f"the planned path failed re-validation at {check.resolution} rad on segment {check.segment}: {where}"
        )
        return result
    result.path = path
    result.length = path_length(problem.robot, path)
    result.status = Status.SOLVED
    return result


def _plan(problem: PlanningProblem, planner: Planner, context: PlanningContext, result: PlanResult) -> PlannerOutput:
    """Run the planner; record its timings, counters, parameters and evidence in ``result``."""
    t0 = time.perf_counter()
    pchecker = problem.planner_checker
    checks0 = pchecker.n_checks
    out = planner.solve(problem, context)
    if not isinstance(out, PlannerOutput):
        raise TypeError(f"planner {planner.name}: solve() must return a PlannerOutput, got {type(out).__name__}")
    result.timings["plan"] = out.plan_time if out.plan_time is not None else time.perf_counter() - t0
    if out.params is not None:
        result.params = dict(out.params)
    result.planner_data_vertices = out.vertices
    result.n_motion_checks = out.n_motion_checks
    result.extra = dict(out.extra)
    from .attempts import describe

    note = describe(result.extra, problem.settings.time_limit)  # num_planning_attempts > 1
    if note:
        result.notes.append(note)
    result.n_checks = pchecker.n_checks - checks0
    result.timings["setup"] = time.perf_counter() - t0 - result.timings["plan"]
    return out


def _endpoint_gap(problem: PlanningProblem, raw: np.ndarray, q_goals: tuple[np.ndarray, ...]) -> str:
    """"" when ``raw`` runs from the start to a goal-set member, else how far off it is (e.g. AORRTC
    in the ompl 2.0.1 wheel can return a zero-length goal-to-goal path)."""
    robot = problem.robot
    d_start = float(np.linalg.norm(robot.distance(raw[0], problem.q_start)))
    d_goal = min(float(np.linalg.norm(robot.distance(raw[-1], g))) for g in q_goals)
    if d_start > 1e-6 or d_goal > 1e-6:
        return f"first waypoint {d_start:.3g} rad from the start, last {d_goal:.3g} rad from the goal"
    return ""


def _shortcuts(problem: PlanningProblem, planner: Planner, raw: np.ndarray) -> bool:
    """Whether :func:`_simplify` shortcuts ``raw``."""
    s = problem.settings
    return not problem.constraints and s.simplify and planner.spec.simplify and len(raw) > 2


def _simplify(problem: PlanningProblem, planner: Planner, raw: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The path to validate: a constrained path checked against its constraints (never shortcut:
    shortcuts would leave the constraint manifold), else shortcut when the planner's spec allows.
    (None, why) when a constraint is broken."""
    s, robot = problem.settings, problem.robot
    if problem.constraints:
        from ..paths import densify
        from .constraints import check_path

        dense = densify(robot, raw, s.validation_resolution)
        for c in problem.constraints:
            ok, k, worst = check_path(robot, c, dense)
            if not ok:
                return None, f"the constrained path breaks '{c.describe()}' at dense state {k} (angle {worst:.4f} rad)"
        return raw, ""
    if _shortcuts(problem, planner, raw):
        return shortcut(robot, problem.planner_checker.is_valid, raw, resolution=problem.dense_resolution,
                        time_limit=s.simplify_time_limit, rng=np.random.default_rng(s.seed)), ""
    return raw, ""


def _validate(problem: PlanningProblem, planner: Planner, context: PlanningContext, raw: np.ndarray,
              path: np.ndarray, result: PlanResult) -> tuple[np.ndarray, Any]:
    """Re-validate ``path``; re-plan grazing segments (sampling planners), fall back to ``raw``.
    Returns the path to return and its check."""
    s = problem.settings
    deadline = time.perf_counter() + max(0.5 * s.time_limit, 0.2)
    notes: list[str] = []
    grazing: list[int] = []
    check = validate_for_return(problem, path, context, notes, grazing)
    repairs = 0
    while (not check.ok and check.segment is not None and not check.limit_violation or check.ok and grazing) \
            and repairs < 4 and planner.repairs_segments and not problem.constraints \
            and time.perf_counter() < deadline:
        # a segment planned at `resolution` grazes an obstacle between its checked states, or
        # passes within the certificate's tolerance (0.1 mm) of a body, so that neither it nor
        # the timed spline around it can be certified: re-plan just that segment (at the
        # validation resolution; with certified edges when it grazes) and splice it in
        k = grazing[0] if check.ok else check.segment
        fixed = _replan_segment(problem, path, k, deadline, context, certified=check.ok)
        repairs += 1
        if fixed is None:
            break
        notes2: list[str] = []
        grazing2: list[int] = []
        check2 = validate_for_return(problem, fixed, context, notes2, grazing2)
        if check.ok and not check2.ok:  # keep the densely checked path rather than none
            break
        path, check, notes, grazing = fixed, check2, notes2, grazing2
    for note in notes:
        if note not in result.notes:
            result.notes.append(note)
    result.extra["segment_repairs"] = repairs
    if not check.ok and path is not raw:
        grazing = []
        check_raw = validate_for_return(problem, raw, context, result.notes, grazing)
        if check_raw.ok:
            path, check = raw, check_raw
    # the returned path was checked densely, not certified (it grazes a body within the
    # certificate's tolerance): its timed spline cannot be certified either
    result.extra["grazing_segments"] = list(grazing) if check.ok else []
    return path, check
