"""The schema of manipplan's ``scene.yaml`` and its conversion to :mod:`manipplan.scene.model`.

The file is validated with pydantic v2 (``extra="forbid"`` everywhere) and turned into a frozen
:class:`SceneSpec`. Every problem is reported as one :class:`~manipplan.errors.SceneError` whose
message names the file, the key path (``obstacles[2].size``), the bad value and what was
expected; unknown keys get a "did you mean".

Checks that need the robot (unknown joint or link names, joint limits) happen when the planning
problem is built; :meth:`SceneSpec.error` and :func:`key_path_error` let that code report them in
the same format.

Conventions (see ``docs/scene-format.md``): SI units; box ``size`` is the full extent;
quaternions are ``[x, y, z, w]``; ``rpy`` is fixed-axis XYZ in radians (roll about x, then pitch
about y, then yaw about z, all about the fixed frame's axes: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``);
cylinder and capsule ``length`` runs along the local z axis.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Tag,
    ValidationError,
    create_model,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ..errors import SceneError
from ..settings import SEED_MAX, TIME_LIMIT_MAX, PlannerSettings
from .model import (
    AttachedObject,
    JointGoal,
    NamedGoal,
    Obstacle,
    Pose,
    PoseGoal,
    Scene,
    Shape,
)

__all__ = [
    "JointListGoal",
    "LimitSettings",
    "PlannerSettings",
    "RobotRef",
    "SceneSpec",
    "SpecGoal",
    "compose_poses",
    "format_key_path",
    "joint_values_from_list",
    "key_path_error",
    "parse_scene",
    "quat_multiply_xyzw",
    "rpy_to_quat_xyzw",
]

SHAPE_KINDS: tuple[str, ...] = ("box", "sphere", "cylinder", "capsule", "mesh")

# --------------------------------------------------------------------------------------------
# Error formatting (shared with moveit.py and the problem builder)
# --------------------------------------------------------------------------------------------


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


MISSING: Any = _Missing()


def format_key_path(loc: Iterable[str | int]) -> str:
    """``("obstacles", 2, "size")`` → ``"obstacles[2].size"`` (``~tags`` are internal, dropped)."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif isinstance(part, str) and part.startswith("~"):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def show_value(value: Any, limit: int = 80) -> str:
    """A short, readable rendering of a bad value for an error message."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * 0.30103)} digits"
    if isinstance(value, float):
        if math.isnan(value):
            text = ".nan"
        elif math.isinf(value):
            text = ".inf" if value > 0 else "-.inf"
        else:
            text = repr(value)
    elif isinstance(value, dict):
        text = (
            "a mapping {" + ", ".join(f"{k}: {show_value(v, 20)}" for k, v in value.items()) + "}"
        )
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show_value(v, 20) for v in value) + "]"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def key_path_error(
    source: str | Path | None,
    key: str | Iterable[str | int],
    message: str,
    got: Any = MISSING,
    *,
    expected: str | None = None,
) -> SceneError:
    """Build a :class:`SceneError` ``"<file>: <key.path>: <message> (got <value>); expected ..."``.

    ``key`` is a dotted path (``"obstacles[2].size"``) or a sequence of parts. Use it for errors
    found after parsing (unknown joint, out of limits) so they read like the parser's errors.
    """
    where = str(source) if source is not None else "<scene>"
    path = key if isinstance(key, str) else format_key_path(key)
    text = f"{where}: {path}: {message}"
    if got is not MISSING:
        text += f" (got {show_value(got)})"
    if expected:
        text += f"; expected {expected}"
    return SceneError(text)


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=3, cutoff=0.6)
    if not close:
        return ""
    return "; did you mean " + " or ".join(repr(c) for c in close) + "?"


# --------------------------------------------------------------------------------------------
# Rotations (numpy only: no pinocchio at import or in parsing)
# --------------------------------------------------------------------------------------------


def rpy_to_quat_xyzw(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Fixed-axis XYZ roll-pitch-yaw [rad] → unit quaternion ``(x, y, z, w)``.

    Roll about x, then pitch about the fixed y, then yaw about the fixed z:
    ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (the URDF ``rpy`` convention).
    """
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quat_multiply_xyzw(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product ``a * b`` of quaternions stored ``(x, y, z, w)`` (rotate by b, then a)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def compose_poses(a: Pose, b: Pose) -> Pose:
    """``a ∘ b``: the pose ``b`` (given in frame ``a``) expressed in ``a``'s parent frame."""
    p = np.asarray(a.position) + a.rotation @ np.asarray(b.position)
    return Pose(
        (float(p[0]), float(p[1]), float(p[2])), quat_multiply_xyzw(a.quat_xyzw, b.quat_xyzw)
    )


# --------------------------------------------------------------------------------------------
# Field validators (raise PydanticCustomError; ctx "key" extends the key path, "got" overrides
# the reported value, "no_got" suppresses it)
# --------------------------------------------------------------------------------------------

_FLOAT_RE = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")


def _err(kind: str, message: str, **ctx: Any) -> PydanticCustomError:
    return PydanticCustomError(kind, message, ctx or None)


def _number(v: Any, what: str = "a number") -> float:
    """A finite real number. Numeric strings are accepted because PyYAML reads ``1e-3`` as text."""
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise _err("number", f"expected {what}")
    if isinstance(v, str):
        if not _FLOAT_RE.fullmatch(v.strip()):
            raise _err("number", f"expected {what}")
        v = float(v)
    try:
        x = float(v)
    except OverflowError:  # an integer beyond the float range (e.g. 10**400)
        raise _err("finite", "expected a finite number; this integer is too large") from None
    if not math.isfinite(x):
        raise _err("finite", "expected a finite number, not NaN or infinity")
    return x


def _positive(v: Any) -> float:
    x = _number(v, "a positive number")
    if x <= 0:
        raise _err("positive", "expected a number > 0")
    return x


def _non_negative(v: Any) -> float:
    x = _number(v, "a number >= 0")
    if x < 0:
        raise _err("non_negative", "expected a number >= 0")
    return x


def _scaling(v: Any) -> float:
    x = _number(v, "a scaling factor in (0, 1]")
    if not 0 < x <= 1:
        raise _err("scaling", "expected a scaling factor in (0, 1]")
    return x


def _jerk(v: Any) -> float | None:
    """``limits.jerk``: true (the robot's jerk limits), false/absent (none) or a scaling in (0, 1]."""
    if v is None or v is False:
        return None
    if v is True:
        return 1.0
    try:
        return _scaling(v)
    except PydanticCustomError:
        raise _err("jerk", "expected true, false or a jerk-limit scaling factor in (0, 1]") from None


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err("integer", "expected an integer")
    return v


def _seed(v: Any) -> int:
    x = _integer(v)
    if not 0 <= x <= SEED_MAX:
        raise _err("seed", f"expected a seed in 0 .. {SEED_MAX} (2^32 - 1)")
    return x


def _time_limit(v: Any) -> float:
    x = _positive(v)
    if x > TIME_LIMIT_MAX:
        raise _err("time_limit", f"expected a time limit in (0, {TIME_LIMIT_MAX:g}] seconds")
    return x


def _simplify_limit(v: Any) -> float:
    x = _non_negative(v)
    if x > TIME_LIMIT_MAX:
        raise _err("time_limit", f"expected a time limit in [0, {TIME_LIMIT_MAX:g}] seconds")
    return x


def _boolean(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _err("boolean", "expected true or false")
    return v


def _name(v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise _err("name", "expected a non-empty string (quote it if it looks like a number)")
    try:
        v.encode("utf-8")
    except UnicodeEncodeError:  # lone surrogates: could not be printed or written to JSON
        raise _err("name", "expected a string of valid Unicode characters") from None
    return v


def _vector(n: int, what: str, *, positive: bool = False):
    def check(v: Any) -> tuple[float, ...]:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise _err("vector", f"expected {what}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float, str)):
                raise _err("vector", f"expected {what}; element {i} is not a number")
            try:
                y = _number(x)
            except PydanticCustomError:
                raise _err(
                    "vector", f"expected {what}; element {i} is not a finite number"
                ) from None
            if positive and y <= 0:
                raise _err("vector", f"expected {what}; element {i} must be > 0")
            out.append(y)
        return tuple(out)

    return check


def _quaternion(v: Any) -> tuple[float, ...]:
    q = _vector(4, "a quaternion [x, y, z, w] of 4 finite numbers")(v)
    if math.hypot(*q) < 1e-9:
        raise _err("quaternion", "quaternion [x, y, z, w] has zero norm; identity is [0, 0, 0, 1]")
    return q


def _scale(v: Any) -> tuple[float, ...]:
    if isinstance(v, (int, float, str)) and not isinstance(v, bool):
        s = _positive(v)
        return (s, s, s)
    return _vector(3, "a mesh scale: one number > 0 or [sx, sy, sz] > 0", positive=True)(v)


def _nonempty(v: Any) -> Any:
    if len(v) == 0:
        raise _err("empty", "expected at least one joint value")
    return v


def _pair(v: Any) -> tuple[str, str]:
    if (
        not isinstance(v, (list, tuple))
        or len(v) != 2
        or not all(isinstance(x, str) and x.strip() for x in v)
    ):
        raise _err("pair", "expected a pair [name, name] of two object or link names")
    if v[0] == v[1]:
        raise _err("pair", "expected two different names")
    return (v[0], v[1])


def _param(v: Any) -> bool | int | float | str:
    if isinstance(v, (bool, int, str)):
        return v
    if isinstance(v, float):
        return _number(v)
    raise _err("param", "expected a planner parameter value: a number, string or true/false")


Num = Annotated[float, BeforeValidator(_number)]
PosNum = Annotated[float, BeforeValidator(_positive)]
NonNegNum = Annotated[float, BeforeValidator(_non_negative)]
Scaling = Annotated[float, BeforeValidator(_scaling)]
Int = Annotated[int, BeforeValidator(_integer)]
Seed = Annotated[int, BeforeValidator(_seed)]
TimeLimit = Annotated[float, BeforeValidator(_time_limit)]
SimplifyLimit = Annotated[float, BeforeValidator(_simplify_limit)]
Bool = Annotated[bool, BeforeValidator(_boolean)]
Name = Annotated[str, BeforeValidator(_name)]
Position = Annotated[
    tuple[float, float, float], BeforeValidator(_vector(3, "a position [x, y, z] in metres"))
]
RPY = Annotated[
    tuple[float, float, float],
    BeforeValidator(_vector(3, "angles [roll, pitch, yaw] in radians")),
]
Quat = Annotated[tuple[float, float, float, float], BeforeValidator(_quaternion)]
Size = Annotated[
    tuple[float, float, float],
    BeforeValidator(_vector(3, "3 full extents [x, y, z] in metres, each > 0", positive=True)),
]
Scale = Annotated[tuple[float, float, float], BeforeValidator(_scale)]
Pair = Annotated[tuple[str, str], BeforeValidator(_pair)]
Param = Annotated[Union[bool, int, float, str], BeforeValidator(_param)]  # noqa: UP007
JointMap = Annotated[dict[Name, Num], AfterValidator(_nonempty)]
JointList = Annotated[list[Num], AfterValidator(_nonempty)]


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
    """Base: forbid unknown keys, with a "did you mean" and the list of allowed keys."""

    model_config = ConfigDict(extra="forbid", frozen=True)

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

StartIn = Annotated[
    Union[  # noqa: UP007
        Annotated[JointMap, Tag("~joints")],
        Annotated[Name, Tag("~named")],
        Annotated[JointList, Tag("~list")],
    ],
    Discriminator(
        _joint_values_tag,
        custom_error_type="joint_values",
        custom_error_message=f"expected joint values: {_JOINTS_HELP}",
    ),
]
GoalIn = Annotated[
    Union[  # noqa: UP007
        Annotated[JointMap, Tag("~joints")],
        Annotated[Name, Tag("~named")],
        Annotated[JointList, Tag("~list")],
        Annotated[_PoseGoalIn, Tag("~pose")],
    ],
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


class _SceneFileIn(_Strict):
    name: Name | None = None
    description: Annotated[str, BeforeValidator(lambda v: "" if v is None else v)] = ""
    robot: Annotated[_RobotIn, BeforeValidator(_robot_shorthand)]
    start: StartIn
    goal: GoalIn
    obstacles: list[ObstacleIn] = []  # type: ignore[valid-type]
    attached: list[AttachedIn] = []  # type: ignore[valid-type]
    allowed_collisions: list[Pair] = []
    padding: NonNegNum = 0.0
    planner: _PlannerIn = _PlannerIn()
    limits: _LimitsIn = _LimitsIn()
    constraints: list[_OrientationConstraintIn] = []

    @model_validator(mode="before")
    @classmethod
    def _nulls(cls, data: Any) -> Any:
        # `obstacles:` with nothing after it is YAML null; read it as "none".
        if isinstance(data, dict):
            data = {k: v for k, v in data.items() if not (v is None and k in _OPTIONAL_LISTS)}
        return data


_OPTIONAL_LISTS = frozenset({"obstacles", "attached", "allowed_collisions", "planner", "limits", "constraints"})


# --------------------------------------------------------------------------------------------
# The public result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotRef:
    """Which robot a scene is for: a registry ``name`` and/or explicit URDF/SRDF files.

    ``urdf``/``srdf`` (absolute after loading) override the registry's files; ``group`` and
    ``tip`` override the robot config's planning group and tip frame; ``fixed_joints`` pins
    joints (e.g. fingers) at the given values [rad or m].
    """

    name: str | None = None
    urdf: Path | None = None
    srdf: Path | None = None
    group: str | None = None
    tip: str | None = None
    fixed_joints: dict[str, float] = field(default_factory=dict)
    joints: tuple[str, ...] | None = None  # plan only these joints; the others stay fixed


@dataclass(frozen=True)
class JointListGoal:
    """A goal given as a list of joint values in planning-group order (resolved with the robot)."""

    values: tuple[float, ...]

    def resolve(
        self, joint_names: Sequence[str], *, source: str | Path | None = None, key: str = "goal"
    ) -> JointGoal:
        """The :class:`JointGoal` for the group's ``joint_names`` (lengths must match)."""
        return JointGoal(joint_values_from_list(self.values, joint_names, source=source, key=key))


SpecGoal = JointGoal | NamedGoal | PoseGoal | JointListGoal


def joint_values_from_list(
    values: Sequence[float],
    joint_names: Sequence[str],
    *,
    source: str | Path | None = None,
    key: str = "start",
) -> dict[str, float]:
    """Pair a list of joint values with the group's joint names, or raise a :class:`SceneError`."""
    if len(values) != len(joint_names):
        raise key_path_error(
            source,
            key,
            f"expected {len(joint_names)} joint values, one per group joint in order "
            f"({', '.join(joint_names)})",
            list(values),
        )
    return {n: float(v) for n, v in zip(joint_names, values, strict=True)}


@dataclass(frozen=True)
class LimitSettings:
    """Scaling of the robot's velocity/acceleration limits, each in (0, 1]; torque limits on/off."""

    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    torque: bool = False
    jerk: float | None = None  # jerk-limited timing at this fraction of the robot's jerk limits


@dataclass(frozen=True)
class ConstraintSpec:
    """A path constraint from ``constraints:`` (type ``orientation``: keep the tool ``axis``
    along the world ``direction`` within ``tolerance`` [rad] for the whole motion)."""

    type: str
    frame: str | None
    axis: tuple[float, float, float]
    direction: tuple[float, float, float]
    tolerance: float


@dataclass(frozen=True)
class SceneSpec:
    """A validated ``scene.yaml``: robot, start, goal, world, planner and timing settings.

    ``start`` is a joint mapping, a named state, or a tuple of values in group order; ``goal`` may
    be a :class:`JointListGoal` for the list form. Both are resolved against the robot later; use
    :meth:`error` to report what goes wrong then with file and key path.
    """

    source: Path | None
    name: str
    description: str
    robot: RobotRef
    start: dict[str, float] | str | tuple[float, ...]
    goal: SpecGoal
    scene: Scene
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    limits: LimitSettings = field(default_factory=LimitSettings)
    constraints: tuple[ConstraintSpec, ...] = ()

    def error(
        self, key: str, message: str, got: Any = MISSING, *, expected: str | None = None
    ) -> SceneError:
        """A :class:`SceneError` naming this scene's file and ``key`` (e.g. ``"start.panda_joint4"``)."""
        return key_path_error(self.source, key, message, got, expected=expected)


# --------------------------------------------------------------------------------------------
# Conversion
# --------------------------------------------------------------------------------------------


def _format_validation_error(
    exc: ValidationError, source: str | Path | None, limit: int = 3
) -> str:
    lines = []
    for e in exc.errors(include_url=False):
        loc = list(e["loc"])
        ctx = e.get("ctx") or {}
        if "key" in ctx:
            loc.append(ctx["key"])
        if e["type"] == "missing":
            msg = "required key is missing"
        elif e["type"] == "extra_forbidden":
            msg, ctx = "unknown key", {**ctx, "no_got": True}
        else:
            msg = e["msg"]
            msg = msg[0].lower() + msg[1:] if msg else msg
            msg = msg.removeprefix("value error, ")
        line = f"{format_key_path(loc)}: {msg}"
        got = ctx.get("got", e.get("input", MISSING))
        if e["type"] != "missing" and not ctx.get("no_got"):
            line += f" (got {show_value(got)})"
        if line not in lines:
            lines.append(line)
    where = str(source) if source is not None else "<scene>"
    if len(lines) == 1:
        return f"{where}: {lines[0]}"
    shown = lines[:limit]
    more = f"\n  ... and {len(lines) - limit} more" if len(lines) > limit else ""
    return f"{where}: {len(lines)} problems:\n  " + "\n  ".join(shown) + more


def _resolve_file(path: str, base: Path, source: Path | None, key: str, what: str) -> Path:
    try:
        p = Path(path).expanduser()
        if not p.is_absolute():
            p = base / p
        p = p.resolve()
        is_file = p.is_file()
    except (ValueError, OSError, RuntimeError) as exc:  # NUL byte, name too long, unknown ~user
        raise key_path_error(source, key, f"{what} not a usable file path: {exc}", path) from None
    if not is_file:
        raise key_path_error(
            source,
            key,
            f"{what} file not found: {p} (relative paths are relative to the scene file)",
            path,
        )
    return p


def _load_mesh_check(path: Path, name: str, source: Path | None, key: str) -> None:
    try:
        import trimesh  # lazy: heavy

        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:
        raise key_path_error(
            source, key, f"obstacle {name!r}: cannot load mesh {path}: {exc}"
        ) from exc
    faces = getattr(mesh, "faces", None)
    verts = getattr(mesh, "vertices", None)
    if faces is not None and len(faces) and (verts is None or not np.all(np.isfinite(verts))):
        raise key_path_error(
            source, key, f"obstacle {name!r}: {path} has vertices that are not finite numbers (NaN or infinity)"
        )
    if faces is None or len(faces) == 0:
        raise key_path_error(
            source,
            key,
            f"obstacle {name!r}: {path} holds no triangles (expected a mesh file: stl, obj, dae, ply, ...)",
        )


def _shape(m: Any, base: Path, source: Path | None, key: str) -> Shape:
    kind = m.type
    if kind == "box":
        return Shape("box", size=m.size)
    if kind == "sphere":
        return Shape("sphere", radius=m.radius)
    if kind in ("cylinder", "capsule"):
        return Shape(kind, radius=m.radius, length=m.length)
    path = _resolve_file(m.path, base, source, f"{key}.path", f"mesh of {m.name!r}:")
    _load_mesh_check(path, m.name, source, f"{key}.path")
    return Shape("mesh", mesh_path=str(path), scale=m.scale)


def _unencodable_text(data: Any) -> tuple[str | int, ...] | None:
    """The key path of the first string (key or value) that is not valid Unicode (lone
    surrogates, which only Python callers can pass; they would break the validator's messages)."""
    stack: list[tuple[tuple[str | int, ...], Any]] = [((), data)]
    while stack:
        path, v = stack.pop()
        items: Iterable[tuple[Any, Any]]
        if isinstance(v, dict):
            items = v.items()
        elif isinstance(v, (list, tuple)):
            items = enumerate(v)
        else:
            items = ()
        for k, x in items:
            for text in (k, x):
                if isinstance(text, str):
                    try:
                        text.encode("utf-8")
                    except UnicodeEncodeError:
                        label = k if isinstance(k, int) else (
                            k.encode("utf-8", "replace").decode() if isinstance(k, str) else repr(k))
                        return (*path, label)
            if isinstance(x, (dict, list, tuple)) and len(path) < 100:
                stack.append(((*path, k if isinstance(k, (str, int)) else str(k)), x))
    return None


def parse_scene(data: Any, source: str | Path | None = None) -> SceneSpec:
    """Validate the parsed YAML of a ``scene.yaml`` and build a :class:`SceneSpec`.

    ``source`` (the file) is used for messages and to resolve relative paths; without it,
    relative paths are relative to the current directory.
    """
    src = Path(source) if source is not None else None
    where = str(src) if src is not None else "<scene>"
    if data is None:
        raise SceneError(
            f"{where}: the scene file is empty; expected a mapping with robot, start, goal, ..."
        )
    if not isinstance(data, dict):
        raise SceneError(
            f"{where}: expected a mapping of scene keys (robot, start, goal, obstacles, ...) at the top "
            f"level, got {type(data).__name__} {show_value(data, 60)}"
        )
    bad = _unencodable_text(data)
    if bad is not None:
        raise key_path_error(src, bad, "expected text of valid Unicode characters (found a lone surrogate)")
    try:
        m = _SceneFileIn.model_validate(data)
    except ValidationError as exc:
        raise SceneError(_format_validation_error(exc, src)) from None
    base = src.resolve().parent if src is not None else Path.cwd()

    r = m.robot
    robot = RobotRef(
        name=r.name,
        urdf=_resolve_file(r.urdf, base, src, "robot.urdf", "URDF") if r.urdf else None,
        srdf=_resolve_file(r.srdf, base, src, "robot.srdf", "SRDF") if r.srdf else None,
        group=r.group,
        tip=r.tip,
        fixed_joints=dict(r.fixed_joints),
        joints=tuple(r.joints) if r.joints else None,
    )

    seen: dict[str, str] = {}

    def check_name(name: str, key: str) -> None:
        if name in seen:
            raise key_path_error(
                src, f"{key}.name", f"duplicate object name (also at {seen[name]})", name
            )
        seen[name] = key

    obstacle_models: list[Any] = list(m.obstacles)
    attached_models: list[Any] = list(m.attached)
    obstacles = []
    for i, o in enumerate(obstacle_models):
        key = f"obstacles[{i}]"
        check_name(o.name, key)
        pose = o.pose.to_pose() if o.pose else Pose()
        obstacles.append(Obstacle(o.name, _shape(o, base, src, key), pose))
    attached = []
    for i, a in enumerate(attached_models):
        key = f"attached[{i}]"
        check_name(a.name, key)
        pose = a.pose.to_pose() if a.pose else Pose()
        touch = tuple(dict.fromkeys([a.link, *a.touch_links]))
        attached.append(AttachedObject(a.name, a.link, _shape(a, base, src, key), pose, touch))

    name = m.name or (src.stem if src is not None else "scene")
    scene = Scene(
        obstacles=tuple(obstacles),
        attached=tuple(attached),
        allowed_pairs=frozenset(frozenset(p) for p in m.allowed_collisions),
        padding=m.padding,
        name=name,
    )

    start: dict[str, float] | str | tuple[float, ...]
    if isinstance(m.start, dict):
        start = dict(m.start)
    elif isinstance(m.start, list):
        start = tuple(m.start)
    else:
        start = m.start

    goal: SpecGoal
    if isinstance(m.goal, _PoseGoalIn):
        goal = m.goal.to_goal()
    elif isinstance(m.goal, dict):
        goal = JointGoal(dict(m.goal))
    elif isinstance(m.goal, list):
        goal = JointListGoal(tuple(m.goal))
    else:
        goal = NamedGoal(m.goal)

    p = m.planner
    return SceneSpec(
        source=src,
        name=name,
        description=m.description,
        robot=robot,
        start=start,
        goal=goal,
        scene=scene,
        planner=_planner_settings(p, src),
        limits=LimitSettings(
            velocity_scaling=m.limits.velocity_scaling,
            acceleration_scaling=m.limits.acceleration_scaling,
            torque=m.limits.torque,
            jerk=m.limits.jerk,
        ),
        constraints=tuple(
            ConstraintSpec(c.type, c.frame, c.axis, c.direction, c.tolerance) for c in m.constraints
        ),
    )


def _planner_settings(p: Any, src: Path | None) -> PlannerSettings:
    """The ``planner:`` block as the one :class:`~manipplan.settings.PlannerSettings`."""
    from ..errors import PlanningError

    try:
        return PlannerSettings(name=p.name, time_limit=p.time_limit, seed=p.seed, simplify=p.simplify,
                               simplify_time_limit=p.simplify_time_limit, params=dict(p.params))
    except PlanningError as exc:
        raise SceneError(f"{src or '<scene>'}: planner: {exc}") from None
