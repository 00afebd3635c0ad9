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

This module runs the stages in order; the stages themselves are beside it:
:mod:`~manipplan.task.motion` (move with the IK look-ahead, lin) and
:mod:`~manipplan.task.world_stages` (attach, detach, gripper). Every name stays importable from here.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..planning.problem import Status
from .motion import _line_deviation, _run_lin, _run_move, max_line_distance  # noqa: F401  (re-exported)
from .result import StageResult, TaskResult
from .spec import (
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    PlaceTarget,  # noqa: F401  (importable from here, as before)
    Stage,
    TaskSpec,
    ToolTarget,  # noqa: F401
    check_against_robot,
    load_task,
)
from .world import WorldState
from .world_stages import (  # noqa: F401  (re-exported: manipplan.task.plan.<name> stays importable)
    GRIPPER_STEP_M,
    GRIPPER_STEP_RAD,
    _run_attach_detach,
    _run_gripper,
    check_gripper,
)

if TYPE_CHECKING:
    from ..pipeline import PipelineOptions
    from ..settings import PlannerSettings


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
    from ..resolve import problem_from_spec, robot_for_spec

    t0 = time.perf_counter()
    spec = task if isinstance(task, TaskSpec) else load_task(task)
    robot = robot_for_spec(spec.scene)
    sset = _task_settings(spec, planner, time_limit, seed, independent_check)
    start = problem_from_spec(spec.scene, robot=robot)  # start resolved as in a scene file (held joints, ...)
    robot = start.robot
    check_against_robot(spec, robot)
    _check_stage_planners(spec, sset)
    options = _task_options(spec, velocity_scaling, acceleration_scaling, independent_check)
    ctx = _Ctx(spec, sset, options, spec.tool or robot.tip_frame)
    held_names = tuple(robot.fixed_joint_names)
    result = TaskResult(spec, Status.SOLVED, "", [], tuple(robot.joint_names), held_names,
                        notes=list(start.notes))
    result.timings["load"] = time.perf_counter() - t0
    world = WorldState.initial(robot, spec.scene.scene)
    if start.issue is not None:
        result.status, result.message = start.issue, f"the task's start is not valid: {start.evidence}"
        result.timings["total"] = time.perf_counter() - t0
        return result
    _run_stages(ctx, result, world, start.q_start)
    result.timings["planning"] = sum(s.timings.get("planning", 0.0) for s in result.stages)
    result.timings["stages"] = sum(s.timings["total"] for s in result.stages)
    result.timings["total"] = time.perf_counter() - t0
    return result


def _task_settings(spec: TaskSpec, planner: str | None, time_limit: float | None, seed: int | None,
                   independent_check: bool) -> PlannerSettings:
    """The task's planner settings: the file's planner block with the caller's overrides (its
    parameters checked; a planner given by the caller plans with its defaults)."""
    from ..resolve import check_planner_params, settings_from_spec

    sset = settings_from_spec(spec.scene, name=planner, time_limit=time_limit, seed=seed)
    check_planner_params(sset.name, sset.params if planner is None else {},
                         where=f"{spec.source or '<task>'}: planner.params")
    if planner is not None:
        sset = replace(sset, params={})
    if independent_check:
        sset = replace(sset, validation_backend="fcl")
    return sset


def _check_stage_planners(spec: TaskSpec, sset: PlannerSettings) -> None:
    """The parameters a move stage's ``planner`` gives suit the planner it names."""
    from ..resolve import check_planner_params

    for i, st in enumerate(spec.stages):
        if isinstance(st, MoveStage) and st.planner:
            s = replace(sset, **{k: v for k, v in st.planner.items() if k != "params"})
            check_planner_params(s.name, st.planner.get("params", {}), where=f"{spec.source}: stages[{i}].planner.params")


def _task_options(spec: TaskSpec, velocity_scaling: float | None, acceleration_scaling: float | None,
                  independent_check: bool) -> PipelineOptions:
    """The pipeline options of the task: the file's limits with the caller's scalings."""
    from ..pipeline import PipelineOptions

    lim = spec.scene.limits
    return PipelineOptions(
        velocity_scaling=velocity_scaling if velocity_scaling is not None else lim.velocity_scaling,
        acceleration_scaling=acceleration_scaling if acceleration_scaling is not None else lim.acceleration_scaling,
        torque_limits=lim.torque, jerk_scaling=lim.jerk, independent_check=independent_check)


def _run_stages(ctx: _Ctx, result: TaskResult, world: WorldState, q: np.ndarray) -> None:
    """Each stage from the world and state the one before left, on the task's time line, until
    one fails (the result's status then names it)."""
    t_line = 0.0
    for k, st in enumerate(ctx.spec.stages):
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
            return
        t_line += sr.duration
        assert sr.world_after is not None and sr.q_end is not None
        world, q = sr.world_after, sr.q_end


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
