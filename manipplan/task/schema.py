"""The task file's schema (pydantic, ``extra="forbid"``, on the scene schema's machinery): target
poses, the five stage kinds (long form ``{type: attach, ...}`` or short ``- attach: box``), the
file's keys; and the conversion of a validated stage to its :mod:`manipplan.task.stages` value.
Private: :func:`manipplan.task.spec.parse_task` is its entry."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BeforeValidator, Discriminator, Tag, model_validator

from ..scene.keypath import _suggest
from ..scene.model import Pose
from ..scene.rotations import rpy_to_quat_xyzw
from ..scene.spec import joint_values_goal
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
from .stages import (
    LINE_TOLERANCE,
    ORIENTATION_TOLERANCE,
    POSITION_TOLERANCE,
    STAGE_TYPES,
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    Payload,
    PlaceTarget,
    Stage,
    ToolTarget,
)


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


def stage_from_model(s: Any, i: int) -> Stage:
    """Stage ``i`` of a validated task file as its value (unnamed: ``<i>:<type>``)."""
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
