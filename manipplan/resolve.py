"""From scene files to :class:`~manipplan.planning.PlanningProblem`.

Two sources: a manipplan ``scene.yaml`` (:class:`~manipplan.scene.SceneSpec`) and a MoveIt
``PlanningScene`` + ``MotionPlanRequest`` pair. Errors found while resolving the file against
the robot (unknown joint, wrong length, out-of-limit values) name the file and key path.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import RobotError, SceneError
from .mbm import mbm_pairs  # noqa: F401  (re-exported: manipplan.resolve.mbm_pairs)
from .planning.problem import PlannerSettings, PlanningProblem, build_problem
from .robot import Robot

log = logging.getLogger(__name__)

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
    robot, start_value, notes = _start_state(robot, spec)
    start = _resolve_joint_values(robot, spec, start_value, "start")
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
        prob = build_problem(robot, spec.scene, start, goal, settings_from_spec(spec, **settings),
                             constraints=constraints)
    except (RobotError, SceneError) as exc:
        raise SceneError(f"{spec.source or '<scene>'}: {exc}") from None
    notes += robot.notes
    return replace(prob, notes=(*notes, *prob.notes)) if notes else prob


def _start_state(robot: Robot, spec: SceneSpec) -> tuple[Robot, Any, list[str]]:
    """A scene.yaml ``start`` {joint: value} may name any joint of the URDF, as a MoveIt robot
    state: movable joints outside the group are held there (the robot returned holds them),
    URDF fixed joints are ignored (a note when not 0), mimic joints follow their leader; other
    names are an error naming the key."""
    from .scene.model import JointGoal

    value = spec.start
    values = dict(value.values) if isinstance(value, JointGoal) else value if isinstance(value, dict) else None
    if values is None or all(k in robot.joint_names for k in values):
        return robot, value, []
    try:
        jv = robot.classify_joint_values(values, what="start")
    except RobotError as exc:
        bad = next((k for k in values if k not in robot.joint_names and k not in robot.fixed_joint_names
                    and k not in robot.mimic and k not in robot.urdf.fixed_joints), "")
        raise spec.error(f"start.{bad}" if bad else "start", str(exc).removeprefix("start: ")) from None
    if any(robot.fixed_values.get(n) != v for n, v in jv.held.items()):
        try:
            robot = robot.with_fixed_joints(jv.held)
        except RobotError as exc:
            raise spec.error("start", str(exc)) from None
    return robot, jv.group, list(jv.warnings)


def problem_from_moveit(
    mp: MoveItProblem, robot: str | Robot = "panda", **settings: Any
) -> PlanningProblem:
    """Build the planning problem of a MoveIt scene/request pair, with MoveIt's semantics.

    * Robot state: every joint of the URDF may be named. Group joints are planned; other
      movable joints are held at the given values; URDF fixed joints are ignored (a note if the
      value is not 0); mimic joints follow their leader; other names are an error. Group joints
      nobody names start at the SRDF group state, else at zero clamped into the limits.
    * Group: the request's ``group_name`` when the robot's SRDF has it (else the robot's group).
    * Frames: see :mod:`manipplan.scene.moveit_frames`.
    * Joint goals beyond the model's bounds are read as the bound (a note names the joint and by
      how much), as MoveIt's ``JointConstraint::configure``; tolerances are honoured.
    * ``planner_id``, ``allowed_planning_time``, ``num_planning_attempts`` apply unless ``settings``
      give ``name`` / ``time_limit`` / ``attempts``; the problem's notes say what was used.
    """
    src = str(mp.request_source or "<request>")
    settings = {k: v for k, v in settings.items() if v is not None}
    notes: list[str] = []  # every step adds what it read or chose, in this order
    base = _moveit_group_robot(mp, robot, src, notes)
    r, start = _moveit_start(mp, base, src, notes)
    scene, goal, tolerances = _moveit_goal(mp, r, start, src, notes)
    _moveit_settings(mp, settings, notes)
    notes += r.notes
    try:
        prob = build_problem(r, scene, start, goal, replace(PlannerSettings(), **settings))
        if tolerances and prob.issue is not None and isinstance(goal, np.ndarray):
            alt = _goal_within_tolerance(prob, goal, tolerances)
            if alt is not None:
                notes.append("the goal itself is invalid (" + prob.evidence + "); planning to a state within the "
                             "joint constraints' tolerances")
                prob = build_problem(r, scene, start, alt, replace(PlannerSettings(), **settings))
    except (RobotError, SceneError) as exc:
        raise SceneError(f"{src}: {exc}") from None
    for n in notes:
        if "ignored" in n or "beyond" in n:
            log.warning("%s", n)
    return replace(prob, notes=(*notes, *prob.notes))


def _moveit_group_robot(mp: MoveItProblem, robot: str | Robot, src: str, notes: list[str]) -> Robot:
    """The robot planning the request's ``group_name`` when its SRDF has that group, else the
    robot's own group (with a note)."""
    base = Robot.load(robot) if isinstance(robot, str | Path) else robot
    if base.srdf is not None and mp.group in base.srdf.groups and base.spec.group != mp.group:
        tip = base.spec.tip if base.spec.tip and not base.spec.group else None
        try:
            base = Robot.from_spec(replace(base.spec, group=mp.group, joints=None, chain=None, tip=tip))
        except RobotError as exc:
            raise SceneError(f"{src}: group_name {mp.group!r}: {exc}") from None
    elif mp.group and (base.srdf is None or mp.group not in base.srdf.groups) and base.spec.group != mp.group:
        notes.append(f"group_name {mp.group!r} is not a group of robot {base.name!r}'s SRDF; planning its "
                     f"group ({', '.join(base.joint_names)})")
    return base


def _moveit_start(mp: MoveItProblem, base: Robot, src: str, notes: list[str]) -> tuple[Robot, np.ndarray]:
    """The start state read as MoveIt reads a robot state: the robot with the held joints where
    the state puts them, and the group configuration (joints it does not name at their defaults)."""
    try:
        jv = base.classify_joint_values(mp.start, what=f"{src}: start_state.joint_state")
    except RobotError as exc:
        model = f" (the scene is for robot_model_name {mp.robot_model_name!r})" if mp.robot_model_name else ""
        raise SceneError(f"{exc}{model} Is the robot (--robot) right?") from None
    notes += list(jv.warnings)
    if mp.robot_model_name and mp.robot_model_name != base.name:
        notes.append(f"the scene is for robot_model_name {mp.robot_model_name!r}; planning with robot "
                     f"{base.name!r} ({base.urdf_path})")
    r = base
    if any(n not in base.fixed_values or base.fixed_values[n] != v for n, v in jv.held.items()):
        r = base.with_fixed_joints(jv.held)
    missing = [j for j in r.joint_names if j not in jv.group]
    defaults = default_group_values(r)
    if missing:
        notes.append(f"start_state names no value for group joints {', '.join(missing)}; using "
                     + ", ".join(f"{j}={defaults[j]:g}" for j in missing))
    return r, np.array([jv.group.get(j, defaults[j]) for j in r.joint_names])


def _moveit_goal(mp: MoveItProblem, r: Robot, start: np.ndarray, src: str,
                 notes: list[str]) -> tuple[Any, Any, dict[str, tuple[float, float]]]:
    """The scene and goal in the robot's frames, with the joint goal's tolerances (a pose goal's
    link must be a frame of the robot)."""
    from .scene.model import JointGoal, PoseGoal

    scene, goal = _resolve_moveit_frames(mp, r, start)
    tolerances: dict[str, tuple[float, float]] = {}
    if isinstance(goal, JointGoal):
        goal, tolerances, goal_notes = _moveit_joint_goal(r, mp, goal, src)
        notes += goal_notes
    elif isinstance(goal, PoseGoal) and goal.frame is not None and not r.model.existFrame(goal.frame):
        import difflib

        close = difflib.get_close_matches(goal.frame, r.link_names, n=1)
        raise SceneError(f"{src}: goal_constraints[0].position_constraints[0].link_name: robot {r.name!r} has no "
                         f"link {goal.frame!r}" + (f"; did you mean {close[0]!r}?" if close else ""))
    return scene, goal, tolerances


def _moveit_settings(mp: MoveItProblem, settings: dict[str, Any], notes: list[str]) -> None:
    """Fill ``settings`` from the request (planner_id, allowed_planning_time,
    num_planning_attempts) where the caller gave none; the notes say which applied."""
    from .planning.problem import TIME_LIMIT_MAX
    from .scene.moveit import planner_for_id
    from .settings import ATTEMPTS_MAX

    if "name" not in settings:
        name, why = planner_for_id(mp.planner_id)
        settings["name"] = name
        notes.append(why)
    else:
        notes.append(f"planner {settings['name']} (given; the request's planner_id {mp.planner_id!r} not used)")
    if "time_limit" not in settings:
        settings["time_limit"] = min(mp.time_limit, TIME_LIMIT_MAX)
        notes.append(f"planning budget {settings['time_limit']:g} s from allowed_planning_time"
                     + ("" if mp.time_limit_given else " (absent or 0: MoveIt's default)"))
    else:
        notes.append(f"planning budget {settings['time_limit']:g} s (given; allowed_planning_time "
                     f"{mp.time_limit:g} s not used)")
    if "attempts" not in settings:
        settings["attempts"] = min(mp.attempts, ATTEMPTS_MAX)
        if mp.attempts > 1:
            notes.append(f"num_planning_attempts {mp.attempts}: up to {settings['attempts']} planning attempts within "
                         "the budget, the shortest path kept (OMPL planners; run one after another)")
    elif mp.attempts != settings["attempts"]:
        notes.append(f"{settings['attempts']} planning attempts (given; num_planning_attempts {mp.attempts} not used)")
    notes.append(f"velocity scaling {mp.velocity_scaling:g}, acceleration scaling {mp.acceleration_scaling:g} "
                 "(max_*_scaling_factor; 0 or absent means 1.0)")


def default_group_values(robot: Robot) -> dict[str, float]:
    """MoveIt-style defaults of the group joints: the SRDF/config's first named state of the
    group, else zero clamped into each joint's limits."""
    if robot.named_states:
        q = robot.home
    else:
        q = np.where(robot.continuous, 0.0, np.clip(0.0, robot.lower, robot.upper))
    return {j: float(v) for j, v in zip(robot.joint_names, q, strict=True)}


def _resolve_moveit_frames(mp: MoveItProblem, robot: Robot, start: np.ndarray) -> tuple[Any, Any]:
    import pinocchio as pin

    from .scene.model import PoseGoal
    from .scene.moveit_frames import resolve_frames, resolve_pose_goal, root_transform

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pin(start))

    def link_pose(name: str) -> np.ndarray:
        return np.asarray(data.oMf[robot.frame_id(name)].homogeneous)

    T_pin_world = np.linalg.inv(mp.base_pose.matrix())
    T_of = root_transform(robot, T_pin_world, link_pose)
    where = str(mp.scene_source or "<scene>")
    try:
        scene = resolve_frames(mp.scene, mp.anchors, lambda f, w: T_of(f, f"{where}: {w}"), T_pin_world, link_pose)
        goal = mp.goal
        if isinstance(goal, PoseGoal):
            goal = resolve_pose_goal(goal, mp.goal_frames, T_of,
                                     f"{mp.request_source or '<request>'}: goal_constraints[0]")
    except RobotError as exc:  # an attached object's link the robot lacks
        raise SceneError(f"{where}: {exc}") from None
    return scene, goal


def _moveit_joint_goal(robot: Robot, mp: MoveItProblem, goal: Any, src: str
                       ) -> tuple[np.ndarray, dict[str, tuple[float, float]], list[str]]:
    at = f"{src}: goal_constraints[0].joint_constraints"
    try:
        jv = robot.classify_joint_values(goal.values, what=at)
    except RobotError as exc:
        raise SceneError(str(exc)) from None
    notes = list(jv.warnings)
    for n, v in jv.held.items():
        held = robot.fixed_values.get(n, np.nan)
        if abs(held - v) > 1e-6:
            notes.append(f"{at}: joint {n!r} is not in group {mp.group!r}; it stays at its start value {held:g} "
                         f"(goal {v:g} ignored)")
    lack = [j for j in robot.joint_names if j not in jv.group]
    if lack:
        raise SceneError(f"{at}: joints do not match group {mp.group!r} of robot {robot.name!r}; missing: "
                         f"{', '.join(lack)}")
    q = []
    for j in robot.joints:
        v = jv.group[j.name]
        if not j.continuous and v < j.lower:
            notes.append(f"{at}: goal of {j.name!r} is {j.lower - v:.3g} beyond its lower bound {j.lower:g}; "
                         "using the bound (as MoveIt does)")
            v = j.lower
        elif not j.continuous and v > j.upper:
            notes.append(f"{at}: goal of {j.name!r} is {v - j.upper:.3g} beyond its upper bound {j.upper:g}; "
                         "using the bound (as MoveIt does)")
            v = j.upper
        q.append(v)
    tol = {k: v for k, v in mp.goal_tolerances.items() if k in robot.joint_names and max(v) > 0}
    return np.array(q), tol, notes


def _goal_within_tolerance(prob: PlanningProblem, goal: np.ndarray, tol: dict[str, tuple[float, float]],
                           samples: int = 400) -> np.ndarray | None:
    """A valid state within the joint constraints' tolerance box around ``goal`` (seeded), the
    closest of those found; None if none is found."""
    r = prob.robot
    lo, hi = goal.copy(), goal.copy()
    for k, j in enumerate(r.joint_names):
        if j in tol:
            above, below = tol[j]
            lo[k], hi[k] = goal[k] - below, goal[k] + above
    lo = np.where(r.continuous, lo, np.maximum(lo, r.lower))
    hi = np.where(r.continuous, hi, np.minimum(hi, r.upper))
    rng = np.random.default_rng(prob.settings.seed)
    Q = rng.uniform(lo, hi, size=(samples, r.dof))
    Q = Q[np.argsort(np.linalg.norm(Q - goal, axis=1))]
    for q in Q:
        if prob.checker.is_valid(q):
            return q
    return None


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
