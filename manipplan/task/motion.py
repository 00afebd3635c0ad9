"""The stages that move the arm: ``move`` (a joint / named goal, or a tool / place pose through an
IK goal set whose solutions are tried in order of promise, each only if the stages after it up to
the next move are feasible from it: the look-ahead) and ``lin`` (the tool on a straight line), each
through :func:`manipplan.pipeline.run`; their targets with the world as it is at that point. Part
of :mod:`manipplan.task.plan`."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..planning.problem import Status
from .result import StageResult
from .stages import (
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    PlaceTarget,
    ToolTarget,
)
from .world import WorldState
from .world_stages import check_gripper

if TYPE_CHECKING:
    from ..robot import Robot
    from .plan import _Ctx


# --------------------------------------------------------------------------------------------
# Targets
# --------------------------------------------------------------------------------------------


def _translation(v: Any) -> np.ndarray:  # noqa: ANN401
    T = np.eye(4)
    T[:3, 3] = np.asarray(v, dtype=float)
    return T


def _target(ctx: _Ctx, world: WorldState, q: np.ndarray, t: ToolTarget | PlaceTarget) -> tuple[np.ndarray, str]:
    """(T_world_frame, frame) of a tool or place target with the world as it is at ``q``."""
    if isinstance(t, PlaceTarget):
        name = t.object or world.attached[0].name
        att = world.held_object(name)
        if att is None:  # check_sequence makes this impossible for task files
            raise KeyError(name)
        T_place = t.pose.matrix() if t.relative_to is None else world.object_pose(t.relative_to, q) @ t.pose.matrix()
        return T_place @ np.linalg.inv(att.pose.matrix()), att.link
    T = t.pose.matrix()
    if t.relative_to is not None:
        T = world.object_pose(t.relative_to, q) @ T
    return T, t.frame or ctx.tool


def _lin_target(ctx: _Ctx, world: WorldState, q: np.ndarray, st: LinStage) -> tuple[np.ndarray, str]:
    if st.target is not None:
        return _target(ctx, world, q, st.target)
    T0 = world.robot.fk(q, ctx.tool)
    if st.axes == "tool":
        return T0 @ _translation(st.by), ctx.tool
    return _translation(st.by) @ T0, ctx.tool


def _tolerances(t: ToolTarget | PlaceTarget) -> tuple[float, float]:
    return t.position_tolerance, t.orientation_tolerance


# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# Lines and moves
# --------------------------------------------------------------------------------------------


def _lin_geometry(ctx: _Ctx, world: WorldState, q: np.ndarray, st: LinStage) -> tuple[Any, np.ndarray, str]:
    """(LinResult, T_goal, frame) of a lin stage from ``q`` (no collision check)."""
    from ..planning.cartesian import plan_lin

    T, frame = _lin_target(ctx, world, q, st)
    # the same line from the same state is asked for by the look-ahead, then by the stage itself
    key = (np.round(q, 9).tobytes(), np.round(T, 9).tobytes(), frame, tuple(sorted(world.robot.fixed_values.items())))
    if key not in ctx.lin_cache:
        ctx.lin_cache[key] = plan_lin(world.robot, q, T, frame=frame, options=ctx.lin_options)
    return ctx.lin_cache[key], T, frame


def _run_lin(ctx: _Ctx, k: int, st: LinStage, world: WorldState, q: np.ndarray, sr: StageResult) -> StageResult:
    from ..planning.problem import build_problem
    from ..scene.model import Pose, PoseGoal

    res, T, frame = _lin_geometry(ctx, world, q, st)
    sr.line = (world.robot.fk(q, frame)[:3, 3].copy(), T[:3, 3].copy())
    sr.line_frame = frame
    if not res.ok or res.path is None:
        sr.status = Status.NO_IK_SOLUTION if res.reason.startswith("IK") else Status.INVALID_PATH
        sr.message = f"LIN: {res.reason} ({100 * res.fraction:.0f}% of the line done)"
        return sr
    settings = ctx.stage_settings(k, st)
    prob = build_problem(world.robot, world.scene(sr.allow), q, res.path[-1], settings,
                         checker=world.checker(sr.allow, settings.backend))
    if prob.issue is Status.INVALID_GOAL:  # the line ends in collision: say where it first collides
        from ..paths import validate_path

        chk = validate_path(world.robot, prob.checker, res.path, settings.validation_resolution)
        if not chk.ok:
            frac = (chk.segment or 0) / max(1, len(res.path) - 1)
            sr.status = Status.INVALID_PATH
            sr.message = f"LIN: the line collides at {100 * frac:.0f}%: {chk.evidence or chk.limit_violation}"
            return sr
    pos_tol, rot_tol = _tolerances(st.target) if st.target is not None else (1e-4, 1e-3)
    prob = replace(prob, goal=PoseGoal(Pose.from_matrix(T), frame, pos_tol, rot_tol))
    sr = _finish_motion(ctx, prob, world, sr, line=True)
    if sr.ok and not sr.line_deviation <= st.line_tolerance:  # NaN fails too
        sr.status = Status.INVALID_PATH
        sr.message = (f"LIN: the timed tool position leaves the line by {1000 * sr.line_deviation:.3f} mm "
                      f"(1 kHz samples), more than the stage's line_tolerance {1000 * st.line_tolerance:.3f} mm; "
                      "the timed spline bends between the line's IK waypoints; raise the stage's line_tolerance if that is acceptable")
        sr.world_after = None
    elif sr.ok:
        sr.checks.append(f"line: the timed tool position within {1000 * sr.line_deviation:.3f} mm of the line "
                         f"(≤ line_tolerance {1000 * st.line_tolerance:.3f} mm, 1 kHz)")
    return sr


def _finish_motion(ctx: _Ctx, prob: Any, world: WorldState, sr: StageResult, *, line: bool = False,  # noqa: ANN401
                   outcome: Any = None) -> StageResult:  # noqa: ANN401
    """Run the pipeline on ``prob`` (unless ``outcome`` is given) and fill the stage from it."""
    from ..pipeline import run

    out = outcome if outcome is not None else run(prob, ctx.stage_options(sr.index))
    sr.outcome = out
    sr.notes += list(out.warnings) + list(out.plan.notes) + list(prob.notes)
    if not out.ok:
        sr.status, sr.message = out.status, out.message or out.status.value
        return sr
    sr.status = Status.SOLVED
    sr.checks += list(out.checks)
    carried = world.payload_text()
    if carried and math.isfinite(out.peak_torque_pct):
        sr.checks.append(f"torque: {out.peak_torque_pct:.0f} % of the URDF effort limit, {carried}")
    sr.duration = float(out.trajectory.duration)
    # wrapped: continuous joints are unwrapped along the trajectory, the next stage starts wrapped
    sr.q_end = world.robot.wrap(np.asarray(out.trajectory.sample(out.trajectory.duration)[0], dtype=float))
    sr.world_after = world
    if line and sr.line is not None:
        sr.line_deviation = _line_deviation(world.robot, out.trajectory, sr.line, sr.line_frame)
    return sr


def _line_deviation(robot: Robot, traj: Any, line: tuple[np.ndarray, np.ndarray], frame: str | None) -> float:  # noqa: ANN401
    """Largest distance [m] of the timed tool position from the segment (at 1 kHz)."""
    n = max(2, int(math.ceil(traj.duration * 1000.0)) + 1)
    Q = traj.sample(np.linspace(0.0, traj.duration, n))[0]
    return max_line_distance(np.array([robot.fk(q, frame)[:3, 3] for q in Q]), *line)


def max_line_distance(P: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance [m] of the points ``P`` (N, 3) from the segment a–b."""
    d = b - a
    L2 = float(d @ d)
    s = np.clip(((P - a) @ d) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(P))
    return float(np.max(np.linalg.norm(P - (a + s[:, None] * d), axis=1)))


def _lookahead(ctx: _Ctx, k: int, world: WorldState, q: np.ndarray) -> str:
    """"" when the stages after stage ``k`` up to the next move are feasible from ``q`` (lines by
    IK with a dense collision check, attach / detach, gripper sweeps), else why not."""
    from ..paths import validate_path

    for j in range(k + 1, len(ctx.spec.stages)):
        st = ctx.spec.stages[j]
        if isinstance(st, MoveStage):
            return ""
        label = f"stage {j} '{st.name}'"
        if isinstance(st, LinStage):
            res, _T, _f = _lin_geometry(ctx, world, q, st)
            if not res.ok or res.path is None:
                return f"{label} (lin): {res.reason}"
            chk = validate_path(world.robot, world.checker(tuple(st.allow)), res.path, ctx.settings.validation_resolution)
            if not chk.ok:
                frac = (chk.segment or 0) / max(1, len(res.path) - 1)
                return f"{label} (lin): the line collides at {100 * frac:.0f}%: {chk.evidence or chk.limit_violation}"
            q = res.path[-1]
        elif isinstance(st, AttachStage):
            world = world.attach(st.object, st.link or ctx.tool, st.touch_links, q, st.payload)
        elif isinstance(st, DetachStage):
            world = world.detach(st.object, q)
        elif isinstance(st, GripperStage):
            ok, why, world = check_gripper(world, q, st.joints, tuple(st.allow))
            if not ok:
                return f"{label} (gripper): {why}"
    return ""


def _run_move(ctx: _Ctx, k: int, st: MoveStage, world: WorldState, q: np.ndarray, sr: StageResult) -> StageResult:
    from ..pipeline import run
    from ..planning.problem import build_problem
    from ..scene.model import NamedGoal, Pose, PoseGoal
    from ..scene.spec import JointListGoal

    settings = ctx.stage_settings(k, st)
    scene = world.scene(sr.allow)
    g = st.goal
    t0 = time.perf_counter()
    if not isinstance(g, ToolTarget | PlaceTarget):
        goal: Any = g.name if isinstance(g, NamedGoal) else tuple(g.values) if isinstance(g, JointListGoal) else g
        prob = build_problem(world.robot, scene, q, goal, settings, checker=world.checker(sr.allow, settings.backend))
        return _finish_motion(ctx, prob, world, sr)
    T, frame = _target(ctx, world, q, g)
    pos_tol, rot_tol = _tolerances(g)
    prob = build_problem(world.robot, scene, q, PoseGoal(Pose.from_matrix(T), frame, pos_tol, rot_tol), settings,
                         checker=world.checker(sr.allow, settings.backend))
    sr.timings["ik"] = time.perf_counter() - t0
    if prob.issue is not None:
        sr.status, sr.message = prob.issue, prob.evidence
        return sr
    robot = world.robot
    order = sorted(range(len(prob.q_goals)), key=lambda i: float(np.linalg.norm(robot.distance(q, prob.q_goals[i]))))
    cands = [prob.q_goals[i] for i in order]
    ik: dict[str, Any] = {"solutions": len(cands), "order": "joint distance from the stage's start",
                          "used": None, "rejected": []}
    sr.ik = ik
    t_look = 0.0
    last = None
    passed = 0
    for i, qg in enumerate([*cands, None]):
        if qg is None:  # none passed the look-ahead: go on with the most promising one, so that
            if passed or not cands:  # the stage that cannot be done fails itself, with its reason
                break
            first = ik["rejected"][0]["reason"] if ik["rejected"] else ""
            ik["note"] = (f"none of them passed the look-ahead of the following stages (solution 1: {first}); "
                          "planned to solution 1, so that the stage that cannot be done fails with its own reason")
            i, qg = 0, cands[0]
        else:
            tl = time.perf_counter()
            why = _lookahead(ctx, k, world, qg)
            t_look += time.perf_counter() - tl
            if why:
                ik["rejected"].append({"solution": i + 1, "reason": why})
                continue
            passed += 1
        sub = replace(prob, q_goals=(qg,))
        out = run(sub, ctx.stage_options(k))
        if out.ok:
            ik["used"] = i + 1
            ik["q"] = [float(x) for x in qg]
            Tg = robot.fk(qg, frame)
            ik["position_error_m"] = float(np.linalg.norm(Tg[:3, 3] - T[:3, 3]))
            sr.timings["lookahead"] = t_look
            return _finish_motion(ctx, sub, world, sr, outcome=out)
        ik["rejected"].append({"solution": i + 1, "reason": f"the move to it failed: {out.status.value}: {out.message}"})
        last = out
    sr.timings["lookahead"] = t_look
    if last is not None and all("move to it failed" in r["reason"] for r in ik["rejected"]):
        sr.outcome = last
        sr.status, sr.message = last.status, (f"no move to any of the {len(cands)} IK solutions: "
                                              + "; ".join(f"{r['solution']}: {r['reason']}" for r in ik["rejected"][:3]))
        return sr
    sr.status = last.status if last is not None else Status.NO_IK_SOLUTION
    sr.message = ("no move to an IK solution of the pose goal that lets the task go on: "
                  + "; ".join(f"solution {r['solution']}: {r['reason']}" for r in ik["rejected"][:3])
                  + (f" (and {len(ik['rejected']) - 3} more)" if len(ik["rejected"]) > 3 else ""))
    if last is not None:
        sr.outcome = last
    return sr
