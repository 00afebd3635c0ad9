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

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import (
    ValidationError,
)

from ..errors import SceneError
from ..settings import SEED_MAX, TIME_LIMIT_MAX, PlannerSettings  # noqa: F401 (the bounds: re-exported)
from .keypath import (  # noqa: F401
    MISSING,
    _Missing,
    _suggest,
    format_key_path,
    key_path_error,
    show_value,
)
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
from .spec_schema import (  # noqa: F401
    _ATTACHED_MODELS,
    _JOINTS_HELP,
    _OBSTACLE_MODELS,
    _OPTIONAL_LISTS,
    _POSE_GOAL_KEYS,
    _SHAPE_FIELD_TYPES,
    _SHAPE_KEYS,
    SHAPE_KINDS,
    AttachedIn,
    GoalIn,
    ObstacleIn,
    StartIn,
    _AttachedBase,
    _check_shape_type,
    _goal_tag,
    _joint_values_tag,
    _LimitsIn,
    _ObjectBase,
    _OrientationConstraintIn,
    _PlannerIn,
    _PoseGoalIn,
    _PoseIn,
    _robot_shorthand,
    _RobotIn,
    _SceneFileIn,
    _shape_models,
    _shape_tag,
    _shape_union,
    _Strict,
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
    from .. import _cache

    hit = _cache.load_for_file("mesh", path, "V", "F")  # stored by collision.meshes for files that pass
    if hit is not None and len(hit["F"]):  # these checks, keyed by the file's content: no trimesh
        return
    try:
        import trimesh  # lazy: heavy

        # unprocessed: trimesh's processing drops non-finite vertices (and their triangles) silently
        mesh = trimesh.load(str(path), force="mesh", process=False)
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



def joint_values_goal(value: dict[str, float] | list[float] | str) -> JointGoal | JointListGoal | NamedGoal:
    """A goal given as joint values, as scene and task files write it: ``{joint: value}``, a list
    in the group's joint order, or the name of a named state."""
    if isinstance(value, dict):
        return JointGoal(dict(value))
    if isinstance(value, list | tuple):
        return JointListGoal(tuple(value))
    return NamedGoal(str(value))

def parse_scene(data: Any, source: str | Path | None = None) -> SceneSpec:
    """Validate the parsed YAML of a ``scene.yaml`` and build a :class:`SceneSpec`.

    ``source`` (the file) is used for messages and to resolve relative paths; without it,
    relative paths are relative to the current directory.
    """
    src = Path(source) if source is not None else None
    check_file_mapping(data, src, "scene", "robot, start, goal", "robot, start, goal, obstacles")
    try:
        m = _SceneFileIn.model_validate(data)
    except ValidationError as exc:
        raise SceneError(_format_validation_error(exc, src)) from None
    base = src.resolve().parent if src is not None else Path.cwd()
    robot = _robot_ref(m.robot, base, src)
    name = m.name or (src.stem if src is not None else "scene")
    scene = _world(m, base, src, name)
    start: dict[str, float] | str | tuple[float, ...]
    if isinstance(m.start, dict):
        start = dict(m.start)
    elif isinstance(m.start, list):
        start = tuple(m.start)
    else:
        start = m.start
    goal: SpecGoal = m.goal.to_goal() if isinstance(m.goal, _PoseGoalIn) else joint_values_goal(m.goal)
    return SceneSpec(
        source=src,
        name=name,
        description=m.description,
        robot=robot,
        start=start,
        goal=goal,
        scene=scene,
        planner=_planner_settings(m.planner, src),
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


def check_file_mapping(data: Any, src: Path | None, kind: str, needs: str, keys: str) -> None:
    """The parsed YAML of a ``kind`` file (scene, task) is a mapping of valid text: ``needs``
    names what an empty file lacks, ``keys`` the top-level keys a wrong type should have."""
    where = str(src) if src is not None else f"<{kind}>"
    if data is None:
        raise SceneError(
            f"{where}: the {kind} file is empty; expected a mapping with {needs}, ..."
        )
    if not isinstance(data, dict):
        raise SceneError(
            f"{where}: expected a mapping of {kind} keys ({keys}, ...) at the top "
            f"level, got {type(data).__name__} {show_value(data, 60)}"
        )
    bad = _unencodable_text(data)
    if bad is not None:
        raise key_path_error(src, bad, "expected text of valid Unicode characters (found a lone surrogate)")


def _robot_ref(r: Any, base: Path, src: Path | None) -> RobotRef:
    """The ``robot:`` block, its URDF / SRDF paths resolved against the file's folder."""
    return RobotRef(
        name=r.name,
        urdf=_resolve_file(r.urdf, base, src, "robot.urdf", "URDF") if r.urdf else None,
        srdf=_resolve_file(r.srdf, base, src, "robot.srdf", "SRDF") if r.srdf else None,
        group=r.group,
        tip=r.tip,
        fixed_joints=dict(r.fixed_joints),
        joints=tuple(r.joints) if r.joints else None,
    )


def _world(m: Any, base: Path, src: Path | None, name: str) -> Scene:
    """The world of the file: obstacles and attached objects (names unique across both, meshes
    resolved and checked), allowed pairs and padding."""
    seen: dict[str, str] = {}

    def check_name(name: str, key: str) -> None:
        if name in seen:
            raise key_path_error(
                src, f"{key}.name", f"duplicate object name (also at {seen[name]})", name
            )
        seen[name] = key

    obstacles = []
    obstacle_models: list[Any] = list(m.obstacles)
    for i, o in enumerate(obstacle_models):
        key = f"obstacles[{i}]"
        check_name(o.name, key)
        pose = o.pose.to_pose() if o.pose else Pose()
        obstacles.append(Obstacle(o.name, _shape(o, base, src, key), pose))
    attached = []
    attached_models: list[Any] = list(m.attached)
    for i, a in enumerate(attached_models):
        key = f"attached[{i}]"
        check_name(a.name, key)
        pose = a.pose.to_pose() if a.pose else Pose()
        touch = tuple(dict.fromkeys([a.link, *a.touch_links]))
        attached.append(AttachedObject(a.name, a.link, _shape(a, base, src, key), pose, touch))
    return Scene(
        obstacles=tuple(obstacles),
        attached=tuple(attached),
        allowed_pairs=frozenset(frozenset(p) for p in m.allowed_collisions),
        padding=m.padding,
        name=name,
    )


def _planner_settings(p: Any, src: Path | None) -> PlannerSettings:
    """The ``planner:`` block as the one :class:`~manipplan.settings.PlannerSettings`."""
    from ..errors import PlanningError

    try:
        return PlannerSettings(name=p.name, time_limit=p.time_limit, seed=p.seed, simplify=p.simplify,
                               simplify_time_limit=p.simplify_time_limit, params=dict(p.params))
    except PlanningError as exc:
        raise SceneError(f"{src or '<scene>'}: planner: {exc}") from None
