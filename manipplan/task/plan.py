"""Planning a task as a whole: each stage against the world as it is at that point.

* ``move``: a joint / named goal, or a tool / place pose (an IK goal set). For a pose, the
  solutions are tried in order of promise (joint distance from where the stage starts); a
  solution is taken only if the stages that follow it up to the next ``move`` (approach and
  retreat lines, attach, detach, gripper) are feasible from it, and only if the move to it is
  planned; the stage's ``ik`` says which solution was used and why the others were not.
* ``lin``: the tool on a straight line (:mod:`manipplan.planning.cartesian`, the ``LIN`` planner).
* ``attach`` / ``detach`` / ``gripper``: change the world (the object moves with its link from
  then on, or stays where it was left; the held joints take their new values).

Move and lin stages go through :func:`manipplan.pipeline.run`, so their paths and timed
trajectories are re-validated exactly like single plans (certified collision checks with the
objects attached or placed as the task says, every joint limit at 1 kHz, python-fcl with
``independent_check``), and each starts and ends at rest. A gripper stage's finger sweep is
checked at ≤ 1 mm (or 0.01 rad) steps. The first stage that fails ends the task, with its status
and reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..planning.problem import Status
from .result import StageResult, TaskResult
from .spec import (
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    PlaceTarget,
    Stage,
    TaskSpec,
    ToolTarget,
    check_against_robot,
    load_task,
)
from .world import WorldState

if TYPE_CHECKING:
    from ..pipeline import PipelineOptions
    from ..robot import Robot
    from ..settings import PlannerSettings

#: finger sweep of a gripper stage: largest step between checked values (prismatic [m], revolute [rad])
GRIPPER_STEP_M = 0.001
GRIPPER_STEP_RAD = 0.01


class _Ctx:
    """What every stage needs: the spec, the base settings and pipeline options, the tool frame."""

    def __init__(self, spec: TaskSpec, settings: PlannerSettings, options: PipelineOptions, tool: str) -> None:
        self.spec, self.settings, self.options, self.tool = spec, settings, options, tool
        self.lin_cache: dict[Any, Any] = {}
        from ..planning.registry import PLANNERS

        d = PLANNERS["LIN"].defaults
        from ..planning.cartesian import LinOptions

        self.lin_options = LinOptions(max_translation_step=float(d["max_translation_step"]),
                                      max_rotation_step=float(d["max_rotation_step"]),
                                      max_joint_step=float(d["max_joint_step"]))

    def stage_options(self, k: int) -> PipelineOptions:
        """The pipeline options of stage ``k``: the task's, with the stage's ``limits``."""
        lim = getattr(self.spec.stages[k], "limits", None)
        return replace(self.options, **lim) if lim else self.options

    def stage_settings(self, k: int, stage: Stage) -> PlannerSettings:
        from ..settings import SEED_MAX

        s = replace(self.settings, seed=(self.settings.seed + k) % (SEED_MAX + 1))
        if isinstance(stage, LinStage):
            return replace(s, name="LIN", params={})
        if isinstance(stage, MoveStage) and stage.planner:
            over = dict(stage.planner)
            if "name" in over and "params" not in over and over["name"] != s.name:
                over["params"] = {}
            return replace(s, **over)
        return s


def plan_task(
    task: str | Path | TaskSpec,
    *,
    planner: str | None = None,
    time_limit: float | None = None,
    seed: int | None = None,
    velocity_scaling: float | None = None,
    acceleration_scaling: float | None = None,
    independent_check: bool = False,
) -> TaskResult:
    """Plan every stage of a task file (path or :class:`~manipplan.task.TaskSpec`) in order.

    ``planner``, ``time_limit``, ``seed`` override the file's planner block for the move stages
    (stage ``k`` plans with ``seed + k``); the scalings override its limits. With
    ``independent_check`` every path, timed trajectory and gripper sweep is also checked with
    python-fcl at 0.01 rad. Bad input raises :class:`~manipplan.errors.ManipplanError`
    (``SceneError`` naming the file and key); a stage that cannot be planned is the result's
    status, with the stage and the reason.
    """
    from ..loader import PIPELINE_KEYS  # noqa: F401 (the same option names as plan())
    from ..pipeline import PipelineOptions
    from ..resolve import problem_from_spec, robot_for_spec, settings_from_spec

    t0 = time.perf_counter()
    spec = task if isinstance(task, TaskSpec) else load_task(task)
    robot = robot_for_spec(spec.scene)
    check_params = {"name": planner, "time_limit": time_limit, "seed": seed}
    from ..resolve import check_planner_params

    sset = settings_from_spec(spec.scene, **check_params)
    check_planner_params(sset.name, sset.params if planner is None else {},
                         where=f"{spec.source or '<task>'}: planner.params")
    if planner is not None:
        sset = replace(sset, params={})
    if independent_check:
        sset = replace(sset, validation_backend="fcl")
    start = problem_from_spec(spec.scene, robot=robot)  # start resolved as in a scene file (held joints, ...)
    robot = start.robot
    check_against_robot(spec, robot)
    for i, st in enumerate(spec.stages):
        if isinstance(st, MoveStage) and st.planner:
            s = replace(sset, **{k: v for k, v in st.planner.items() if k != "params"})
            check_planner_params(s.name, st.planner.get("params", {}), where=f"{spec.source}: stages[{i}].planner.params")
    lim = spec.scene.limits
    options = PipelineOptions(
        velocity_scaling=velocity_scaling if velocity_scaling is not None else lim.velocity_scaling,
        acceleration_scaling=acceleration_scaling if acceleration_scaling is not None else lim.acceleration_scaling,
        torque_limits=lim.torque, jerk_scaling=lim.jerk, independent_check=independent_check)
    ctx = _Ctx(spec, sset, options, spec.tool or robot.tip_frame)
    held_names = tuple(robot.fixed_joint_names)
    result = TaskResult(spec, Status.SOLVED, "", [], tuple(robot.joint_names), held_names,
                        notes=list(start.notes))
    result.timings["load"] = time.perf_counter() - t0
    world = WorldState.initial(robot, spec.scene.scene)
    q = start.q_start
    if start.issue is not None:
        result.status, result.message = start.issue, f"the task's start is not valid: {start.evidence}"
        result.timings["total"] = time.perf_counter() - t0
        return result
    t_line = 0.0
    for k, st in enumerate(spec.stages):
        ts = time.perf_counter()
        sr = _run_stage(ctx, k, st, world, q)
        sr.timings["total"] = time.perf_counter() - ts
        # planning: everything but the accepted motion's validation, retiming and analysis
        post = sum(sr.outcome.timings.get(x, 0.0) for x in ("validate", "retime", "check", "analysis")) \
            if sr.outcome is not None and sr.ok else 0.0
        sr.timings["planning"] = max(0.0, sr.timings["total"] - post)
        sr.t_start = t_line
        result.stages.append(sr)
        if not sr.ok:
            result.status, result.failed_stage = sr.status, k
            result.message = f"stage {k} '{st.name}' ({st.kind}) failed: {sr.status.value}: {sr.message}"
            break
        t_line += sr.duration
        assert sr.world_after is not None and sr.q_end is not None
        world, q = sr.world_after, sr.q_end
    result.timings["planning"] = sum(s.timings.get("planning", 0.0) for s in result.stages)
    result.timings["stages"] = sum(s.timings["total"] for s in result.stages)
    result.timings["total"] = time.perf_counter() - t0
    return result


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
# Stages
# --------------------------------------------------------------------------------------------


def _run_stage(ctx: _Ctx, k: int, st: Stage, world: WorldState, q: np.ndarray) -> StageResult:
    sr = StageResult(k, st.name, st.kind, world=world, q_start=q.copy(), allow=tuple(getattr(st, "allow", ())),
                     held_start=dict(world.robot.fixed_values))
    sr.held_end = dict(sr.held_start)
    if isinstance(st, AttachStage | DetachStage):
        return _run_attach_detach(ctx, k, st, world, q, sr)
    if isinstance(st, GripperStage):
        return _run_gripper(ctx, st, world, q, sr)
    if isinstance(st, LinStage):
        return _run_lin(ctx, k, st, world, q, sr)
    return _run_move(ctx, k, st, world, q, sr)


def _next_allow(ctx: _Ctx, k: int) -> tuple[tuple[str, str], ...]:
    """The allowed pairs of the next stage that moves something (a state left by attach/detach is
    checked as that stage will start)."""
    for st in ctx.spec.stages[k + 1:]:
        if isinstance(st, MoveStage | LinStage | GripperStage):
            return tuple(st.allow)
    return ()


def _run_attach_detach(ctx: _Ctx, k: int, st: AttachStage | DetachStage, world: WorldState, q: np.ndarray,
                       sr: StageResult) -> StageResult:
    if isinstance(st, AttachStage):
        link = st.link or ctx.tool
        if link not in world.robot.link_names:
            sr.status, sr.message = Status.INVALID_GOAL, (
                f"attach: the tool frame {link!r} is not a link of robot {world.robot.name!r}; give link:")
            return sr
        after = world.attach(st.object, link, st.touch_links, q, st.payload)
        what = f"after attaching {st.object!r} to {link}"
    else:
        after = world.detach(st.object, q)
        sr.placed[st.object] = after.obstacle(st.object).pose  # type: ignore[union-attr]
        what = f"after detaching {st.object!r}"
    allow = _next_allow(ctx, k)
    chk = after.checker(allow)
    sr.q_end, sr.world_after = q.copy(), after
    if not chk.is_valid(q):
        sr.status = Status.INVALID_START
        sr.message = (f"{what}, the robot state collides: {chk.explain(q)} (if that is a support surface or a "
                      "finger, allow the pair on the next stage: allow: [[object, other]], or add it to touch_links)")
        return sr
    sr.status = Status.SOLVED
    sr.checks.append(f"state after the stage: {chk.backend} (with the next stage's allowed pairs)")
    return sr


def _gripper_sweep(world: WorldState, values: dict[str, float]) -> list[dict[str, float]]:
    """Held-joint values from the current ones to ``values`` at ≤ 1 mm / 0.01 rad steps (the last is ``values``)."""
    r = world.robot
    now = {j: r.fixed_values.get(j, 0.0) for j in values}
    n = 1
    for j, v in values.items():
        kind = r.model.joints[r.model.getJointId(j)].shortname()  # JointModelPX / PY / PZ / PrismaticUnaligned
        prismatic = kind.startswith("JointModelP") and not kind.startswith("JointModelPlanar")
        step = GRIPPER_STEP_M if prismatic else GRIPPER_STEP_RAD
        n = max(n, int(math.ceil(abs(v - now[j]) / step)))
    return [{j: now[j] + (v - now[j]) * (i / n) for j, v in values.items()} for i in range(1, n + 1)]


def check_gripper(world: WorldState, q: np.ndarray, values: dict[str, float], allow: tuple[tuple[str, str], ...],
                  backend: str = "coal") -> tuple[bool, str, WorldState]:
    """Every held-joint value of the sweep to ``values`` collision-free with the arm at ``q``:
    (ok, why not, the world with the final values). One private robot whose held joints are
    set per sample (``Robot.set_fixed_joints``) and one full-model checker of it (``coal-plain``
    or ``fcl``: both evaluate the robot's current held values at every query)."""
    from ..collision import make_checker

    after = world.with_held(values)
    probe = world.robot.with_fixed_joints({})  # a private copy: its held values change below
    chk = make_checker(probe, world.scene(allow), "coal-plain" if backend == "coal" else backend)
    for vals in _gripper_sweep(world, values):
        probe.set_fixed_joints(vals)
        if not chk.is_valid(q):
            shown = ", ".join(f"{j} = {v:.4f}" for j, v in vals.items())
            return False, f"the gripper collides at {shown}: {chk.explain(q)}", after
    return True, "", after


def _run_gripper(ctx: _Ctx, st: GripperStage, world: WorldState, q: np.ndarray, sr: StageResult) -> StageResult:
    backends = ["coal"] + (["fcl"] if ctx.options.independent_check else [])
    for b in backends:
        ok, why, after = check_gripper(world, q, st.joints, sr.allow, b)
        if not ok:
            sr.status, sr.message = Status.INVALID_PATH, why
            return sr
    n = len(_gripper_sweep(world, st.joints))
    sr.checks.append(f"gripper sweep: {', '.join(backends)} at {n} held-joint values (≤ 1 mm / 0.01 rad apart)")
    sr.world_after, sr.q_end, sr.duration = after, q.copy(), st.duration
    sr.held_end = dict(after.robot.fixed_values)
    sr.status = Status.SOLVED
    return sr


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

