"""The pydantic models of scene.yaml (private; :func:`manipplan.scene.spec.parse_scene` turns
a validated file into the public :class:`~manipplan.scene.spec.SceneSpec`)."""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Tag,
    create_model,
    model_validator,
)

from ..errors import SceneError
from .keypath import (  # noqa: F401
    MISSING,
    _Missing,
    _suggest,
    format_key_path,
    key_path_error,
    show_value,
)
from .model import (
    Pose,
    PoseGoal,
)
from .rotations import compose_poses, quat_multiply_xyzw, rpy_to_quat_xyzw  # noqa: F401 (public names)
from .spec_fields import (  # noqa: F401
    _FLOAT_RE,
    RPY,
    Bool,
    Int,
    JointList,
    JointMap,
    Name,
    NonNegNum,
    Num,
    Pair,
    Param,
    Position,
    PosNum,
    Quat,
    Scale,
    Scaling,
    Seed,
    SimplifyLimit,
    Size,
    TimeLimit,
    _boolean,
    _err,
    _integer,
    _jerk,
    _name,
    _non_negative,
    _nonempty,
    _number,
    _pair,
    _param,
    _positive,
    _quaternion,
    _scale,
    _scaling,
    _seed,
    _simplify_limit,
    _time_limit,
    _vector,
)

SHAPE_KINDS: tuple[str, ...] = ("box", "sphere", "cylinder", "capsule", "mesh")

# --------------------------------------------------------------------------------------------
# Schema models (private: the public result is SceneSpec)
# --------------------------------------------------------------------------------------------

_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "box": ("size",),
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),
    "capsule": ("radius", "length"),
    "mesh": ("path", "scale"),
}


class _Strict(BaseModel):
    """Base: forbid unknown keys, with a "did you mean" and the list of allowed keys.

    ``defer_build``: a model's validator is built when it first validates, not when its class is
    made; a scene file builds the one validator of the file model (its nested models inlined),
    not one per nested model and per task-file model (start-up time of ``manipplan plan``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)

    @model_validator(mode="before")
    @classmethod
    def _check_keys(cls, data: Any) -> Any:
        allowed = list(cls.model_fields)
        if not isinstance(data, dict):
            raise _err("mapping", f"expected a mapping with keys: {', '.join(allowed)}")
        for key in data:
            if key in cls.model_fields:
                continue
            kind = data.get("type") if "type" in cls.model_fields else None
            kind = kind if isinstance(kind, str) else None
            hint = _suggest(str(key), allowed)
            if kind in _SHAPE_KEYS:
                users = [k for k, keys in _SHAPE_KEYS.items() if key in keys]
                if users:
                    hint += f"; {key!r} belongs to {', '.join(users)}, not {kind}"
            raise _err(
                "unknown_key",
                f"unknown key {key!r}{hint} (allowed here: {', '.join(allowed)})",
                key=key,
                no_got=True,
            )
        return data


class _PoseIn(_Strict):
    position: Position = (0.0, 0.0, 0.0)
    quat_xyzw: Quat | None = None
    rpy: RPY | None = None

    @model_validator(mode="after")
    def _one_rotation(self) -> _PoseIn:
        if self.quat_xyzw is not None and self.rpy is not None:
            raise _err("pose_rotation", "give the orientation as quat_xyzw or rpy, not both")
        return self

    def to_pose(self) -> Pose:
        if self.rpy is not None:
            return Pose(self.position, rpy_to_quat_xyzw(*self.rpy))
        return Pose(self.position, self.quat_xyzw or (0.0, 0.0, 0.0, 1.0))


class _ObjectBase(_Strict):
    name: Name
    pose: _PoseIn | None = None


class _AttachedBase(_ObjectBase):
    link: Name
    touch_links: list[Name] = []


_SHAPE_FIELD_TYPES: dict[str, dict[str, Any]] = {
    "box": {"size": (Size, ...)},
    "sphere": {"radius": (PosNum, ...)},
    "cylinder": {"radius": (PosNum, ...), "length": (PosNum, ...)},
    "capsule": {"radius": (PosNum, ...), "length": (PosNum, ...)},
    "mesh": {"path": (Name, ...), "scale": (Scale, (1.0, 1.0, 1.0))},
}


def _shape_models(base: type[_Strict], prefix: str) -> dict[str, type[_Strict]]:
    return {
        kind: create_model(  # type: ignore[call-overload]
            f"{prefix}{kind.title()}",
            __base__=base,
            type=(Literal[kind], ...),  # type: ignore[arg-type]
            **fields,
        )
        for kind, fields in _SHAPE_FIELD_TYPES.items()
    }


def _shape_tag(v: Any) -> str | None:
    return f"~{v['type']}" if isinstance(v, dict) and v.get("type") in SHAPE_KINDS else None


def _check_shape_type(v: Any) -> Any:
    if not isinstance(v, dict):
        raise _err("mapping", "expected a mapping {name, type, <shape keys>, pose}")
    if "type" not in v:
        raise _err(
            "shape_type",
            f"missing key 'type'; expected one of {', '.join(SHAPE_KINDS)}",
            key="type",
            no_got=True,
        )
    t = v["type"]
    if t not in SHAPE_KINDS:
        raise _err(
            "shape_type",
            f"unknown shape type{_suggest(str(t), SHAPE_KINDS)}; expected one of {', '.join(SHAPE_KINDS)}",
            key="type",
            got=t,
        )
    return v


def _shape_union(models: Mapping[str, type[_Strict]]) -> Any:
    members = tuple(Annotated[m, Tag(f"~{k}")] for k, m in models.items())
    return Annotated[
        Union[members],  # noqa: UP007
        Discriminator(_shape_tag),
        BeforeValidator(_check_shape_type),
    ]


_OBSTACLE_MODELS = _shape_models(_ObjectBase, "_Obstacle")
_ATTACHED_MODELS = _shape_models(_AttachedBase, "_Attached")
ObstacleIn = _shape_union(_OBSTACLE_MODELS)
AttachedIn = _shape_union(_ATTACHED_MODELS)


class _RobotIn(_Strict):
    name: Name | None = None
    urdf: Name | None = None
    srdf: Name | None = None
    group: Name | None = None
    joints: list[Name] | None = None
    tip: Name | None = None
    fixed_joints: dict[Name, Num] = {}

    @model_validator(mode="after")
    def _name_or_urdf(self) -> _RobotIn:
        if self.name is None and self.urdf is None:
            raise _err("robot", "a robot needs a registry 'name' or a 'urdf' file")
        if self.joints is not None and self.group is not None:
            raise _err("robot", "give either 'group' or 'joints' (the joints to plan), not both")
        if self.joints is not None and not self.joints:
            raise _err("robot.joints", "expected a non-empty list of joint names")
        if self.srdf is not None and self.urdf is None:
            raise _err("robot", "'srdf' needs a 'urdf' beside it (a registry robot brings its own)")
        return self


def _robot_shorthand(v: Any) -> Any:
    if isinstance(v, str):
        return {"name": v}
    if v is None:
        raise _err(
            "robot", "expected a robot registry name (e.g. panda) or a mapping {name, urdf, ...}"
        )
    return v


_POSE_GOAL_KEYS = frozenset(
    {"frame", "position", "quat_xyzw", "rpy", "position_tolerance", "orientation_tolerance"}
)


class _PoseGoalIn(_Strict):
    frame: Name | None = None
    position: Position
    quat_xyzw: Quat | None = None
    rpy: RPY | None = None
    position_tolerance: PosNum = 1e-3
    orientation_tolerance: PosNum = 1e-2

    @model_validator(mode="after")
    def _one_rotation(self) -> _PoseGoalIn:
        if self.quat_xyzw is not None and self.rpy is not None:
            raise _err("pose_rotation", "give the orientation as quat_xyzw or rpy, not both")
        if self.quat_xyzw is None and self.rpy is None:
            raise _err(
                "pose_rotation",
                "a pose goal needs an orientation: quat_xyzw [x, y, z, w] or rpy [r, p, y] "
                "(for a position-only goal give any orientation and orientation_tolerance: 3.15)",
            )
        return self

    def to_goal(self) -> PoseGoal:
        # _one_rotation guarantees exactly one of rpy / quat_xyzw
        q = rpy_to_quat_xyzw(*self.rpy) if self.rpy is not None else self.quat_xyzw
        if q is None:
            raise SceneError("pose goal without an orientation")
        return PoseGoal(
            pose=Pose(self.position, q),
            frame=self.frame,
            position_tolerance=self.position_tolerance,
            orientation_tolerance=self.orientation_tolerance,
        )


def _joint_values_tag(v: Any) -> str | None:
    if isinstance(v, str):
        return "~named"
    if isinstance(v, list):
        return "~list"
    if isinstance(v, dict):
        return "~joints"
    return None


def _goal_tag(v: Any) -> str | None:
    # a pose goal: a pose key, or a list/dict value under a key that looks like a misspelt pose
    # key ({positon: [...]}); a joint mapping with a bad value ({panda_joint1: [0.1]}) is joints
    if isinstance(v, dict) and (
        any(k in _POSE_GOAL_KEYS for k in v)
        or any(
            isinstance(x, (list, dict))
            and difflib.get_close_matches(str(k), list(_POSE_GOAL_KEYS), n=1, cutoff=0.6)
            for k, x in v.items()
        )
    ):
        return "~pose"
    return _joint_values_tag(v)


_JOINTS_HELP = "a mapping {joint: value}, a named state (string) or a list of values in group order"

#: the three forms of joint values, tagged by _joint_values_tag (a start; a goal adds a pose)
_JOINT_VALUE_FORMS = (
    Annotated[JointMap, Tag("~joints")],
    Annotated[Name, Tag("~named")],
    Annotated[JointList, Tag("~list")],
)
StartIn = Annotated[
    Union[_JOINT_VALUE_FORMS],  # noqa: UP007
    Discriminator(
        _joint_values_tag,
        custom_error_type="joint_values",
        custom_error_message=f"expected joint values: {_JOINTS_HELP}",
    ),
]
GoalIn = Annotated[
    Union[(*_JOINT_VALUE_FORMS, Annotated[_PoseGoalIn, Tag("~pose")])],  # noqa: UP007
    Discriminator(
        _goal_tag,
        custom_error_type="goal",
        custom_error_message=f"expected a goal: {_JOINTS_HELP}, or a pose {{position, quat_xyzw | rpy}}",
    ),
]


class _PlannerIn(_Strict):
    name: Name = "RRTConnect"
    time_limit: TimeLimit = 1.0
    seed: Seed = 0
    simplify: Bool = True
    simplify_time_limit: SimplifyLimit = 0.5
    params: dict[Name, Param] = {}


class _LimitsIn(_Strict):
    velocity_scaling: Scaling = 1.0
    acceleration_scaling: Scaling = 1.0
    torque: Bool = False
    jerk: Annotated[float | None, BeforeValidator(_jerk)] = None


class _OrientationConstraintIn(_Strict):
    type: Literal["orientation"] = "orientation"
    frame: Name | None = None
    axis: Annotated[tuple[float, float, float], BeforeValidator(_vector(3, "a tool-frame axis [x, y, z]"))] = (0.0, 0.0, 1.0)
    direction: Annotated[tuple[float, float, float], BeforeValidator(_vector(3, "a world direction [x, y, z]"))] = (0.0, 0.0, 1.0)
    tolerance: PosNum = 0.05


class _WorldFileIn(_Strict):
    """The keys a scene file and a task file share: the robot, its start and the world."""

    name: Name | None = None
    description: Annotated[str, BeforeValidator(lambda v: "" if v is None else v)] = ""
    robot: Annotated[_RobotIn, BeforeValidator(_robot_shorthand)]
    start: StartIn
    obstacles: list[ObstacleIn] = []  # type: ignore[valid-type]
    attached: list[AttachedIn] = []  # type: ignore[valid-type]
    allowed_collisions: list[Pair] = []
    padding: NonNegNum = 0.0
    planner: _PlannerIn = _PlannerIn()
    limits: _LimitsIn = _LimitsIn()
    #: the keys whose YAML null (``obstacles:`` with nothing after it) reads as "none"
    _nullable: ClassVar[frozenset[str]] = frozenset({"obstacles", "attached", "allowed_collisions", "planner",
                                                     "limits"})

    @model_validator(mode="before")
    @classmethod
    def _nulls(cls, data: Any) -> Any:
        if isinstance(data, dict):
            data = {k: v for k, v in data.items() if not (v is None and k in cls._nullable)}
        return data


class _SceneFileIn(_WorldFileIn):
    goal: GoalIn
    constraints: list[_OrientationConstraintIn] = []
    _nullable: ClassVar[frozenset[str]] = _WorldFileIn._nullable | {"constraints"}


_OPTIONAL_LISTS = _SceneFileIn._nullable
