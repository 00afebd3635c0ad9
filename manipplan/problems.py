"""From scene files to :class:`~manipplan.planning.PlanningProblem`.

Two sources: a manipplan ``scene.yaml`` (:class:`~manipplan.scene.SceneSpec`) and a MoveIt
``PlanningScene`` + ``MotionPlanRequest`` pair. Errors found while resolving the file against
the robot (unknown joint, wrong length, out-of-limit values) name the file and key path.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import RobotError, SceneError
from .mbm import mbm_pairs  # noqa: F401  (re-exported: manipplan.problems.mbm_pairs)
from .planning.problem import PlannerSettings, PlanningProblem, build_problem
from .robot import Robot

if TYPE_CHECKING:
    from .scene.moveit import MoveItProblem
    from .scene.spec import SceneSpec


def robot_for_spec(spec: SceneSpec) -> Robot:
    """The robot a scene.yaml names, with its overrides (URDF, SRDF, group, tip, fixed joints)."""
    ref = spec.robot
    overrides: dict[str, Any] = {}
    if ref.srdf is not None:
        overrides["srdf"] = str(ref.srdf)
    if ref.group is not None:
        overrides.update(group=ref.group, joints=None, chain=None)
    if getattr(ref, "joints", None):
        overrides.update(joints=list(ref.joints), group=None, chain=None)
    if ref.tip is not None:
        overrides["tip"] = ref.tip
    if ref.fixed_joints:
        overrides["fixed_joints"] = dict(ref.fixed_joints)
    try:
        if ref.urdf is not None and ref.name is None:
            return Robot.load(str(ref.urdf), **overrides)
        if ref.urdf is not None:
            overrides["urdf"] = str(ref.urdf)
        return Robot.load(ref.name or "", **overrides)
    except RobotError as exc:
        raise spec.error("robot", str(exc)) from None


def _resolve_joint_values(robot: Robot, spec: SceneSpec, value: Any, key: str) -> Any:
    """dict / named state / list → something build_problem takes, with key-path errors."""
    from .scene.model import JointGoal, NamedGoal
    from .scene.spec import JointListGoal

    if isinstance(value, NamedGoal):
        value = value.name
    if isinstance(value, JointListGoal):
        value = tuple(value.values)
    if isinstance(value, JointGoal):
        value = dict(value.values)
    if isinstance(value, str):
        if value not in robot.named_states:
            import difflib

            close = difflib.get_close_matches(value, sorted(robot.named_states), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise spec.error(key, f"robot {robot.name!r} has no named state {value!r}{hint}", expected=
                             ("one of " + ", ".join(sorted(robot.named_states))) if robot.named_states else
                             "joint values (this robot has no named states)")
        return robot.named_state(value)
    if isinstance(value, dict):
        for j in value:
            if j not in robot.joint_names:
                import difflib

                close = difflib.get_close_matches(j, robot.joint_names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                what = "a joint of the planning group" if j not in robot.fixed_joint_names else \
                    "a planning-group joint (it is held fixed; set it under robot.fixed_joints)"
                raise spec.error(f"{key}.{j}", f"unknown joint {j!r}{hint}", expected=what +
                                 " (" + ", ".join(robot.joint_names) + ")")
        missing = [j for j in robot.joint_names if j not in value]
        if missing:
            raise spec.error(key, f"missing joints {', '.join(missing)}", expected="a value for every group joint")
        return np.array([value[j] for j in robot.joint_names], dtype=float)
    arr = np.asarray(value, dtype=float)
    if arr.shape != (robot.dof,):
        raise spec.error(key, f"expected {robot.dof} values in group order ({', '.join(robot.joint_names)})",
                         got=[float(x) for x in np.atleast_1d(arr)])
    return arr


def settings_from_spec(spec: SceneSpec, **overrides: Any) -> PlannerSettings:
    """The scene's planner block with ``overrides`` (None values ignored)."""
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return replace(spec.planner, **overrides) if overrides else spec.planner


def problem_from_spec(spec: SceneSpec, *, robot: Robot | None = None, **settings: Any) -> PlanningProblem:
    """Build the planning problem of a scene.yaml (``settings`` override its planner block)."""
    from .scene.model import PoseGoal

    robot = robot or robot_for_spec(spec)
    start = _resolve_joint_values(robot, spec, spec.start, "start")
    goal = spec.goal
    if isinstance(goal, PoseGoal):
        if goal.frame is not None and not robot.model.existFrame(goal.frame):
            import difflib

            close = difflib.get_close_matches(goal.frame, robot.frame_names, n=1)
            raise spec.error("goal.frame", f"robot {robot.name!r} has no frame {goal.frame!r}"
                             + (f"; did you mean {close[0]!r}?" if close else ""))
    else:
        goal = _resolve_joint_values(robot, spec, goal, "goal")
    constraints = []
    for i, c in enumerate(spec.constraints):
        from .errors import PlanningError
        from .planning.constraints import OrientationConstraint

        if c.frame is not None and not robot.model.existFrame(c.frame):
            raise spec.error(f"constraints[{i}].frame", f"robot {robot.name!r} has no frame {c.frame!r}")
        try:
            constraints.append(OrientationConstraint(axis=c.axis, direction=c.direction, tolerance=c.tolerance,
                                                     frame=c.frame))
        except PlanningError as exc:
            raise spec.error(f"constraints[{i}]", str(exc)) from None
    try:
        return build_problem(robot, spec.scene, start, goal, settings_from_spec(spec, **settings),
                             constraints=constraints)
    except (RobotError, SceneError) as exc:
        raise SceneError(f"{spec.source or '<scene>'}: {exc}") from None


def problem_from_moveit(
    mp: MoveItProblem, robot: str | Robot = "panda", **settings: Any
) -> PlanningProblem:
    """Build the planning problem of a MoveIt scene/request pair.

    The request's start state gives the group's start and the fixed values of every other joint
    (e.g. the Panda's fingers). The request's ``group_name`` may differ from the robot config's
    group name (MoveIt configs name groups differently); the joint goal must then name exactly the
    group's joints.
    """
    from .scene.model import JointGoal

    src = mp.request_source or "<request>"
    if isinstance(robot, str | Path):
        base = Robot.load(robot)
    else:
        base = robot
    fixed = {n: v for n, v in mp.start.items() if n in base.fixed_joint_names}
    unknown = [n for n in mp.start if n not in base.joint_names and n not in base.fixed_joint_names]
    if unknown:
        model = f" (the scene is for robot_model_name {mp.robot_model_name!r})" if mp.robot_model_name else ""
        raise SceneError(
            f"{src}: start_state.joint_state: joints {', '.join(map(str, unknown))} are not joints of robot "
            f"{base.name!r}{model}; its joints: {', '.join(base.joint_names + base.fixed_joint_names)}. "
            "Is the robot (--robot) right?"
        )
    r = base.with_fixed_joints(fixed) if fixed and any(
        abs(base.fixed_values.get(n, np.nan) - v) > 0 for n, v in fixed.items()) else base
    missing = [j for j in r.joint_names if j not in mp.start]
    if missing:
        raise SceneError(f"{src}: start_state.joint_state lacks group joints {', '.join(missing)}")
    start = np.array([mp.start[j] for j in r.joint_names])
    goal: Any = mp.goal
    if isinstance(goal, JointGoal):
        names = set(goal.values)
        if names != set(r.joint_names):
            extra = sorted(names - set(r.joint_names))
            lack = sorted(set(r.joint_names) - names)
            raise SceneError(
                f"{src}: goal_constraints[0].joint_constraints: joints do not match group {mp.group!r} of robot "
                f"{r.name!r}" + (f"; not in the group: {', '.join(extra)}" if extra else "")
                + (f"; missing: {', '.join(lack)}" if lack else "")
            )
        goal = np.array([goal.values[j] for j in r.joint_names])
    base_settings = PlannerSettings()
    overrides = {k: v for k, v in settings.items() if v is not None}
    return build_problem(r, mp.scene, start, goal, replace(base_settings, **overrides))


def check_planner_params(name: str, params: dict[str, Any], *, where: str = "params") -> None:
    """Refuse unknown planner parameters and values the planner cannot take, before planning.

    ``where`` says where they came from (``"scene.yaml: planner.params"``, ``"--param"``); the
    error names it, the parameter, the value and the planner's parameters (with a "did you mean").
    Each planner checks its own (:meth:`manipplan.planning.protocol.Planner.check_params`).
    """
    from .planning.registry import get_planner

    planner = get_planner(name)
    if params:
        planner.check_params(params, where=where)
