"""The task file: a scene plus an ordered list of stages (``docs/tasks.md``).

A task file has the keys of a ``scene.yaml`` (robot, start, obstacles, attached, allowed
collisions, padding, planner, limits) except ``goal``, plus ``tool`` (the frame pose goals and
LIN stages move, default: the robot's tip) and ``stages``. It is validated with the scene
schema's machinery (pydantic, ``extra="forbid"``, key paths, did-you-mean) and turned into a frozen
:class:`TaskSpec`; the scene part is parsed by :func:`manipplan.scene.spec.parse_scene`, so
obstacles, shapes, meshes and the robot mean exactly what they mean in a scene file.

The order of the stages is checked here (an unknown object, ``detach`` of an object that is not
attached at that point, ``attach`` of one that already is, ``place`` without the object in hand);
what needs the robot (links, joints, frames, named states) is checked by
:func:`check_against_robot` when the task is planned, with the same messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BeforeValidator, Discriminator, Tag, ValidationError, model_validator

from ..errors import SceneError
from ..scene.keypath import _suggest, key_path_error
from ..scene.model import JointGoal, NamedGoal, Pose
from ..scene.rotations import rpy_to_quat_xyzw
from ..scene.spec import (
    JointListGoal,
    SceneSpec,
    _format_validation_error,
    check_file_mapping,
    joint_values_goal,
    parse_scene,
)
from ..scene.spec_fields import (
    RPY,
    Bool,
    Name,
    Pair,
    Param,
    Position,
    PosNum,
    Quat,
    Scaling,
    Seed,
    SimplifyLimit,
    TimeLimit,
    _err,
)
from ..scene.spec_schema import (
    StartIn,
    _Strict,
    _WorldFileIn,
)

__all__ = ["AttachStage", "DetachStage", "GripperStage", "LinStage", "MoveStage", "Payload", "PlaceTarget", "Stage",
           "TaskSpec", "ToolTarget", "check_against_robot", "load_task", "parse_task"]

STAGE_TYPES: tuple[str, ...] = ("move", "lin", "attach", "detach", "gripper")
#: default largest distance [m] of the timed tool position from a lin stage's line (issue 17: 1 mm)
LINE_TOLERANCE = 1e-3
#: default tolerances of task pose goals (tighter than a scene's: a placed object must land within 1 mm)
POSITION_TOLERANCE = 1e-4  # [m]
ORIENTATION_TOLERANCE = 1e-3  # [rad]


# --------------------------------------------------------------------------------------------
# The public result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ToolTarget:
    """A pose of the robot frame ``frame`` (None: the task's tool) in the world, or, with
    ``relative_to``, in the frame of that object as it is at that point of the task
    (``T_object_frame``, e.g. a grasp pose ``T_object_grasp``)."""

    pose: Pose
    frame: str | None = None
    relative_to: str | None = None
    position_tolerance: float = POSITION_TOLERANCE
    orientation_tolerance: float = ORIENTATION_TOLERANCE


@dataclass(frozen=True)
class PlaceTarget:
    """A world pose for an attached ``object`` (None: the one object in hand), or a pose in the
    frame of the object ``relative_to`` as it is at that point: the link ``object`` is attached to
    is moved so that the object lands there."""

    pose: Pose
    object: str | None = None
    position_tolerance: float = POSITION_TOLERANCE
    orientation_tolerance: float = ORIENTATION_TOLERANCE
    relative_to: str | None = None  # the pose is in this object's frame (as it is then), e.g. a tray


@dataclass(frozen=True)
class MoveStage:
    """Plan a collision-free motion to a joint / named goal or a tool / place pose (IK goal set)."""

    name: str
    goal: JointGoal | NamedGoal | JointListGoal | ToolTarget | PlaceTarget
    planner: dict[str, Any] = field(default_factory=dict)  # PlannerSettings fields for this stage
    allow: tuple[tuple[str, str], ...] = ()  # pairs allowed to touch during this stage
    limits: dict[str, float] = field(default_factory=dict)  # velocity/acceleration_scaling for this stage
    kind: str = "move"


@dataclass(frozen=True)
class LinStage:
    """The tool on a straight line: ``by`` [m] (in the tool's axes, or the world's with
    ``axes == "world"``) from where it is, or to an absolute tool / place ``target``."""

    name: str
    by: tuple[float, float, float] | None = None
    axes: str = "tool"
    target: ToolTarget | PlaceTarget | None = None
    allow: tuple[tuple[str, str], ...] = ()
    limits: dict[str, float] = field(default_factory=dict)  # velocity/acceleration_scaling for this stage
    line_tolerance: float = LINE_TOLERANCE  # [m] the timed tool position's largest distance from the line
    kind: str = "lin"


@dataclass(frozen=True)
class Payload:
    """Mass properties of an attached object: ``mass`` [kg], ``center_of_mass`` [m] in the object's
    frame, ``inertia`` [kg m²] about the centre of mass in the object's axes as (ixx, iyy, izz, ixy,
    ixz, iyz) (zero: a point mass)."""

    mass: float
    center_of_mass: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class AttachStage:
    """``object`` (a world obstacle) becomes part of the robot, rigidly on ``link`` (None: the
    tool's link) where it is now; ``touch_links`` (and ``link``) may touch it."""

    name: str
    object: str
    link: str | None = None
    touch_links: tuple[str, ...] = ()
    payload: Payload | None = None  # mass properties for the carrying stages' dynamics (None: not modelled)
    kind: str = "attach"


@dataclass(frozen=True)
class DetachStage:
    """``object`` leaves the robot and stays in the world where it is now."""

    name: str
    object: str
    kind: str = "detach"


@dataclass(frozen=True)
class GripperStage:
    """Set held (not planned) joints, e.g. the fingers, over ``duration`` [s] with the arm at rest."""

    name: str
    joints: dict[str, float]
    duration: float = 0.5
    allow: tuple[tuple[str, str], ...] = ()
    kind: str = "gripper"


Stage = MoveStage | LinStage | AttachStage | DetachStage | GripperStage


@dataclass(frozen=True)
class TaskSpec:
    """A validated task file: the scene (robot, start, world, planner, limits; its ``goal`` is
    the start and unused) and the stages in order."""

    source: Path | None
    name: str
    description: str
    scene: SceneSpec
    stages: tuple[Stage, ...]
    tool: str | None = None

    def error(self, key: str, message: str, got: Any = None, *, expected: str | None = None) -> SceneError:
        """A :class:`SceneError` naming this task's file and ``key`` (e.g. ``"stages[2].link"``)."""
        from ..scene.keypath import MISSING

        return key_path_error(self.source, key, message, MISSING if got is None else got, expected=expected)


# --------------------------------------------------------------------------------------------
# Schema (private)
# --------------------------------------------------------------------------------------------


def _rotation(m: Any) -> tuple[float, float, float, float]:
    if m.rpy is not None:
        return rpy_to_quat_xyzw(*m.rpy)
    return m.quat_xyzw or (0.0, 0.0, 0.0, 1.0)


class _TargetBase(_Strict):
    position: Position
    quat_xyzw: Quat | None = None
    rpy: RPY | None = None
    position_tolerance: PosNum = POSITION_TOLERANCE
    orientation_tolerance: PosNum = ORIENTATION_TOLERANCE

    @model_validator(mode="after")
    def _one_rotation(self) -> _TargetBase:
        if self.quat_xyzw is not None and self.rpy is not None:
            raise _err("pose_rotation", "give the orientation as quat_xyzw or rpy, not both")
        if self.quat_xyzw is None and self.rpy is None:
            raise _err("pose_rotation", "a target pose needs an orientation: quat_xyzw [x, y, z, w] or rpy [r, p, y]")
        return self


class _ToolPoseIn(_TargetBase):
    frame: Name | None = None
    relative_to: Name | None = None

    def convert(self) -> ToolTarget:
        return ToolTarget(Pose(self.position, _rotation(self)), self.frame, self.relative_to,
                          self.position_tolerance, self.orientation_tolerance)


class _PlaceIn(_TargetBase):
    object: Name | None = None
    relative_to: Name | None = None

    def convert(self) -> PlaceTarget:
        return PlaceTarget(Pose(self.position, _rotation(self)), self.object,
                           self.position_tolerance, self.orientation_tolerance, self.relative_to)


class _StagePlannerIn(_Strict):
    name: Name | None = None
    time_limit: TimeLimit | None = None
    seed: Seed | None = None
    simplify: Bool | None = None
    simplify_time_limit: SimplifyLimit | None = None
    params: dict[Name, Param] | None = None


class _StageBase(_Strict):
    name: Name | None = None


def _one_of(m: Any, keys: tuple[str, ...], what: str) -> None:
    given = [k for k in keys if getattr(m, k) is not None]
    if len(given) != 1:
        raise _err("stage_target", f"{what}: give exactly one of {', '.join(keys)}"
                   + (f" (got {', '.join(given)})" if given else ""))


class _StageLimitsIn(_Strict):
    velocity_scaling: Scaling | None = None
    acceleration_scaling: Scaling | None = None


class _MoveIn(_StageBase):
    type: Literal["move"]
    goal: StartIn | None = None  # joint values: named state, {joint: value} or a list
    pose: _ToolPoseIn | None = None
    place: _PlaceIn | None = None
    planner: _StagePlannerIn | None = None
    allow: list[Pair] = []
    limits: _StageLimitsIn | None = None

    @model_validator(mode="after")
    def _target(self) -> _MoveIn:
        _one_of(self, ("goal", "pose", "place"), "a move stage needs a target")
        return self


class _LinIn(_StageBase):
    type: Literal["lin"]
    by: Position | None = None
    axes: Literal["tool", "world"] = "tool"
    pose: _ToolPoseIn | None = None
    place: _PlaceIn | None = None
    allow: list[Pair] = []
    limits: _StageLimitsIn | None = None
    line_tolerance: PosNum = LINE_TOLERANCE

    @model_validator(mode="before")
    @classmethod
    def _axes(cls, data: Any) -> Any:
        if isinstance(data, dict) and "axes" in data and data["axes"] not in ("tool", "world"):
            raise _err("axes", f"expected 'tool' or 'world'{_suggest(str(data['axes']), ('tool', 'world'))}",
                       key="axes", got=data["axes"])
        return data

    @model_validator(mode="after")
    def _target(self) -> _LinIn:
        _one_of(self, ("by", "pose", "place"), "a lin stage needs a motion")
        return self


class _AttachIn(_StageBase):
    type: Literal["attach"]
    object: Name
    link: Name | None = None
    touch_links: list[Name] = []
    mass: PosNum | None = None
    center_of_mass: Position | None = None
    inertia: Annotated[tuple[float, float, float, float, float, float], BeforeValidator(lambda v: _inertia(v))] | None = None

    @model_validator(mode="after")
    def _mass_given(self) -> _AttachIn:
        for k in ("center_of_mass", "inertia"):
            if getattr(self, k) is not None and self.mass is None:
                raise _err("payload", f"{k} needs mass [kg] beside it", key=k, no_got=True)
        return self


class _DetachIn(_StageBase):
    type: Literal["detach"]
    object: Name


class _GripperIn(_StageBase):
    type: Literal["gripper"]
    joints: dict[Name, Annotated[float, BeforeValidator(lambda v: _finite(v))]]
    duration: PosNum = 0.5
    allow: list[Pair] = []

    @model_validator(mode="after")
    def _some(self) -> _GripperIn:
        if not self.joints:
            raise _err("empty", "a gripper stage needs joints: {joint: value}")
        return self


def _inertia(v: Any) -> Any:  # noqa: ANN401
    """(ixx, iyy, izz, ixy, ixz, iyz) [kg m²]: finite, and a physical inertia (positive
    semi-definite, triangle inequality within 1e-9)."""
    import numpy as np

    if not isinstance(v, list | tuple) or len(v) != 6:
        raise _err("inertia", "expected [ixx, iyy, izz, ixy, ixz, iyz] [kg m²] about the centre of mass")
    x = [_finite(a) for a in v]
    ixx, iyy, izz, ixy, ixz, iyz = x
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    ev = np.linalg.eigvalsh(inertia)
    if ev[0] < -1e-9 or any(ev[i] + ev[j] < ev[k] - 1e-9 for i, j, k in ((0, 1, 2), (0, 2, 1), (1, 2, 0))):
        raise _err("inertia", "not a physical inertia (principal moments must be >= 0 and satisfy the "
                   "triangle inequality)")
    return tuple(x)


def _finite(v: Any) -> float:
    from ..scene.spec_fields import _number

    return _number(v)


_STAGE_MODELS = {"move": _MoveIn, "lin": _LinIn, "attach": _AttachIn, "detach": _DetachIn, "gripper": _GripperIn}


def _stage_tag(v: Any) -> str | None:
    return f"~{v['type']}" if isinstance(v, dict) and v.get("type") in STAGE_TYPES else None


def _check_stage_type(v: Any) -> Any:
    if isinstance(v, dict) and "type" not in v and len(v) == 1 and next(iter(v)) in STAGE_TYPES:
        # the short form `- attach: {object: box, ...}` / `- detach: box`
        kind, body = next(iter(v.items()))
        if isinstance(body, str) and kind in ("attach", "detach"):
            body = {"object": body}
        if not isinstance(body, dict):
            raise _err("stage", f"{kind}: expected a mapping of the stage's keys", key=kind, got=body)
        return {"type": kind, **body}
    if not isinstance(v, dict):
        raise _err("mapping", f"expected a stage mapping {{type: {' | '.join(STAGE_TYPES)}, ...}}")
    if "type" not in v:
        raise _err("stage_type", f"missing key 'type'; expected one of {', '.join(STAGE_TYPES)}",
                   key="type", no_got=True)
    t = v["type"]
    if t not in STAGE_TYPES:
        raise _err("stage_type", f"unknown stage type{_suggest(str(t), STAGE_TYPES)}; expected one of "
                   f"{', '.join(STAGE_TYPES)}", key="type", got=t)
    return v


StageIn: Any = Annotated[
    Union[tuple(Annotated[m, Tag(f"~{k}")] for k, m in _STAGE_MODELS.items())],  # noqa: UP007
    Discriminator(_stage_tag),
    BeforeValidator(_check_stage_type),
]


class _TaskFileIn(_WorldFileIn):
    tool: Name | None = None
    stages: list[StageIn]  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _nonempty(self) -> _TaskFileIn:
        if not self.stages:
            raise _err("stages", "a task needs at least one stage", key="stages", no_got=True)
        return self


_SCENE_KEYS = ("name", "description", "robot", "start", "obstacles", "attached", "allowed_collisions",
               "padding", "planner", "limits")


# --------------------------------------------------------------------------------------------
# Conversion
# --------------------------------------------------------------------------------------------


def load_task(path: str | Path) -> TaskSpec:
    """Read and validate a task file (relative paths are relative to it)."""
    from ..scene.load import read_yaml

    return parse_task(read_yaml(path, what="task file"), source=Path(path))


def parse_task(data: Any, source: str | Path | None = None) -> TaskSpec:
    """Validate the parsed YAML of a task file and build a :class:`TaskSpec` (raises
    :class:`~manipplan.errors.SceneError` naming the file and key path)."""
    src = Path(source) if source is not None else None
    check_file_mapping(data, src, "task", "robot, start, stages", "robot, start, obstacles, stages")
    if "goal" in data:
        raise key_path_error(src, "goal", "a task has no goal; give its motions as stages (type: move, lin, ...)")
    try:
        m = _TaskFileIn.model_validate(data)
    except ValidationError as exc:
        raise SceneError(_format_validation_error(exc, src).replace("<scene>", "<task>")) from None
    scene_data = {k: v for k, v in data.items() if k in _SCENE_KEYS}
    scene_data["goal"] = data["start"]  # unused: the stages are the motions
    scene = parse_scene(scene_data, source=src)
    stages = tuple(_stage(s, i) for i, s in enumerate(m.stages))
    spec = TaskSpec(source=src, name=scene.name, description=scene.description, scene=scene, stages=stages,
                    tool=m.tool)
    check_sequence(spec)
    return spec


def _stage(s: Any, i: int) -> Stage:
    name = s.name or f"{i}:{s.type}"
    allow = tuple(getattr(s, "allow", ()) or ())
    if isinstance(s, _MoveIn):
        goal: Any
        if s.pose is not None:
            goal = s.pose.convert()
        elif s.place is not None:
            goal = s.place.convert()
        else:  # _MoveIn._target: exactly one of goal, pose, place
            assert s.goal is not None
            goal = joint_values_goal(s.goal)
        planner = {} if s.planner is None else {k: getattr(s.planner, k) for k in s.planner.model_fields_set
                                                if getattr(s.planner, k) is not None}
        return MoveStage(name, goal, planner, allow, _limits(s.limits))
    if isinstance(s, _LinIn):
        target = s.pose.convert() if s.pose is not None else s.place.convert() if s.place is not None else None
        return LinStage(name, s.by, s.axes, target, allow, _limits(s.limits), float(s.line_tolerance))
    if isinstance(s, _AttachIn):
        com = s.center_of_mass or (0.0, 0.0, 0.0)
        ine = s.inertia or (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        payload = None if s.mass is None else Payload(
            float(s.mass), (float(com[0]), float(com[1]), float(com[2])),
            (ine[0], ine[1], ine[2], ine[3], ine[4], ine[5]))
        return AttachStage(name, s.object, s.link, tuple(dict.fromkeys(s.touch_links)), payload)
    if isinstance(s, _DetachIn):
        return DetachStage(name, s.object)
    return GripperStage(name, dict(s.joints), float(s.duration), allow)


def _limits(m: Any) -> dict[str, float]:  # noqa: ANN401
    return {} if m is None else {k: float(v) for k in ("velocity_scaling", "acceleration_scaling")
                                 if (v := getattr(m, k)) is not None}


def check_sequence(spec: TaskSpec) -> None:
    """Objects named by the stages exist and are in the right state at that point (attached or
    in the world); stage names are unique."""
    world = {o.name for o in spec.scene.scene.obstacles}
    held = {a.name for a in spec.scene.scene.attached}
    every = sorted(world | held)
    names: dict[str, int] = {}

    def unknown(key: str, name: str) -> SceneError:
        return spec.error(key, f"unknown object {name!r}{_suggest(name, every)}", name,
                          expected="an object of the task's obstacles or attached (" + (", ".join(every) or "none") + ")")

    for i, st in enumerate(spec.stages):
        key = f"stages[{i}]"
        if st.name in names:
            raise spec.error(f"{key}.name", f"duplicate stage name (also stages[{names[st.name]}])", st.name)
        names[st.name] = i
        if isinstance(st, AttachStage):
            if st.object not in world | held:
                raise unknown(f"{key}.object", st.object)
            if st.object in held:
                raise spec.error(f"{key}.object", f"{st.object!r} is already attached at this point; detach it "
                                 "first", st.object)
            world.discard(st.object)
            held.add(st.object)
        elif isinstance(st, DetachStage):
            if st.object not in world | held:
                raise unknown(f"{key}.object", st.object)
            if st.object not in held:
                raise spec.error(f"{key}.object", f"detach before attach: {st.object!r} is not attached at this "
                                 "point (attach it in an earlier stage, or list it under attached:)", st.object)
            held.discard(st.object)
            world.add(st.object)
        elif isinstance(st, MoveStage | LinStage):
            t = st.goal if isinstance(st, MoveStage) else st.target
            sub = "pose" if isinstance(t, ToolTarget) else "place"
            if isinstance(t, ToolTarget) and t.relative_to is not None and t.relative_to not in world | held:
                raise unknown(f"{key}.pose.relative_to", t.relative_to)
            if isinstance(t, PlaceTarget):
                if t.object is None and len(held) != 1:
                    raise spec.error(f"{key}.{sub}", f"place: name the object (held at this point: "
                                     f"{', '.join(sorted(held)) or 'none'})")
                obj = t.object or next(iter(held))
                if obj not in world | held:
                    raise unknown(f"{key}.place.object", obj)
                if obj not in held:
                    raise spec.error(f"{key}.place.object", f"place needs {obj!r} in hand, but it is not attached "
                                     "at this point (attach it in an earlier stage)", obj)
                if t.relative_to is not None and t.relative_to not in world | held:
                    raise unknown(f"{key}.place.relative_to", t.relative_to)
                if t.relative_to == obj:
                    raise spec.error(f"{key}.place.relative_to", "a place pose cannot be relative to the object "
                                     "being placed", t.relative_to)


def check_against_robot(spec: TaskSpec, robot: Any) -> None:  # noqa: ANN401 (a Robot)
    """Names the stages give that need the robot: links, frames, held joints and their limits,
    named states, allowed pairs. Raises :class:`SceneError` with the stage's key path."""
    links = list(robot.link_names)
    frames = list(robot.frame_names)
    objects = {o.name for o in spec.scene.scene.obstacles} | {a.name for a in spec.scene.scene.attached}

    def frame_ok(key: str, name: str | None) -> None:
        if name is not None and not robot.model.existFrame(name):
            raise spec.error(key, f"robot {robot.name!r} has no frame {name!r}{_suggest(name, frames)}", name)

    frame_ok("tool", spec.tool)
    held_now = dict(robot.fixed_values)  # the held joints' values at this point of the task
    for i, st in enumerate(spec.stages):
        key = f"stages[{i}]"
        if isinstance(st, AttachStage):
            for k, n in ([("link", st.link)] if st.link else []) + [(f"touch_links[{j}]", t)
                                                                    for j, t in enumerate(st.touch_links)]:
                if n not in links:
                    raise spec.error(f"{key}.{k}", f"robot {robot.name!r} has no link {n!r}{_suggest(n, links)}", n)
        if isinstance(st, MoveStage):
            g = st.goal
            if isinstance(g, NamedGoal) and g.name not in robot.named_states:
                raise spec.error(f"{key}.goal", f"robot {robot.name!r} has no named state {g.name!r}"
                                 f"{_suggest(g.name, sorted(robot.named_states))}", g.name,
                                 expected="one of " + (", ".join(sorted(robot.named_states)) or "(none)"))
            if isinstance(g, JointGoal):
                for j in g.values:
                    if j not in robot.joint_names:
                        raise spec.error(f"{key}.goal.{j}", f"unknown joint {j!r}{_suggest(j, robot.joint_names)}",
                                         expected="a planning-group joint (" + ", ".join(robot.joint_names) + ")")
                missing = [j for j in robot.joint_names if j not in g.values]
                if missing:
                    raise spec.error(f"{key}.goal", f"missing joints {', '.join(missing)}",
                                     expected="a value for every planning-group joint")
            if isinstance(g, JointListGoal) and len(g.values) != robot.dof:
                raise spec.error(f"{key}.goal", f"expected {robot.dof} values in group order "
                                 f"({', '.join(robot.joint_names)})", list(g.values))
            if isinstance(g, ToolTarget):
                frame_ok(f"{key}.pose.frame", g.frame)
        if isinstance(st, LinStage) and isinstance(st.target, ToolTarget):
            frame_ok(f"{key}.pose.frame", st.target.frame)
        if isinstance(st, GripperStage):
            for j, v in st.joints.items():
                if j not in robot.fixed_joint_names:
                    what = " (a planning-group joint: plan it with a move stage)" if j in robot.joint_names else ""
                    raise spec.error(f"{key}.joints.{j}", f"not a held joint of robot {robot.name!r}{what}"
                                     f"{_suggest(j, robot.fixed_joint_names)}", j,
                                     expected=("one of " + ", ".join(robot.fixed_joint_names)) if robot.fixed_joint_names
                                     else "a held joint, but this robot holds none (robot.fixed_joints, or a start "
                                          "state naming joints outside the group, make joints held)")
                lo, hi = held_joint_limits(robot, j)
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    raise spec.error(f"{key}.joints.{j}", "outside the joint limits", v, expected=f"[{lo:g}, {hi:g}]")
            _check_gripper_speed(spec, key, st, robot, held_now)
            held_now.update(st.joints)
        for m, pair in enumerate(getattr(st, "allow", ())):
            for n in pair:
                if n not in objects and n not in links:
                    raise spec.error(f"{key}.allow[{m}]", f"unknown object or link {n!r}"
                                     f"{_suggest(n, sorted(objects) + links)}", list(pair))


def _check_gripper_speed(spec: TaskSpec, key: str, st: GripperStage, robot: Any,  # noqa: ANN401
                         held_now: dict[str, float]) -> None:
    """A gripper stage moves its joints linearly over ``duration``: |Δ| / duration must not exceed
    any moved joint's URDF velocity limit (none given, i.e. 0 or infinite: not checked)."""
    need, worst = 0.0, ""
    for j, v in st.joints.items():
        jm = robot.model.joints[robot.model.getJointId(j)]
        vlim = float(robot.model.velocityLimit[jm.idx_v])
        if not (0.0 < vlim < math.inf):
            continue
        delta = abs(v - float(held_now.get(j, 0.0)))
        if delta / vlim > need:
            need, worst = delta / vlim, f"{j} moves {delta:g} in {st.duration:g} s ({delta / st.duration:g}/s), " \
                f"over its URDF velocity limit {vlim:g}/s"
    if need > st.duration * (1 + 1e-9):
        raise spec.error(f"{key}.duration", f"too short: {worst}", st.duration,
                         expected=f"a duration of at least {need:.3g} s")


def held_joint_limits(robot: Any, joint: str) -> tuple[float, float]:  # noqa: ANN401
    """Position limits [rad or m] of a held (non-group) joint from the URDF; a continuous joint
    (two coordinates in pinocchio, cos and sin, whose "limits" are not angles) has none:
    (-inf, inf)."""
    jid = robot.model.getJointId(joint)
    jm = robot.model.joints[jid]
    if jm.nq != 1:
        return -math.inf, math.inf
    iq = jm.idx_q
    return float(robot.model.lowerPositionLimit[iq]), float(robot.model.upperPositionLimit[iq])
