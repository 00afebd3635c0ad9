"""Read MoveIt ``moveit_msgs/PlanningScene`` and ``moveit_msgs/MotionPlanRequest`` YAML.

The functions here take already-parsed YAML (``dict``) and produce :mod:`manipplan.scene.model`
values; :func:`manipplan.scene.load_moveit` does the file reading.

What is read (anything else is ignored, missing optional fields take the message defaults):

* ``world.collision_objects[]``: ``id``, ``header.frame_id``, ``pose`` (newer MoveIt: the
  primitive and mesh poses are relative to it), ``primitives[]`` + ``primitive_poses[]``
  (``type`` by name or number: BOX=1, SPHERE=2, CYLINDER=3; CONE=4 is refused; ``dimensions``:
  box ``[x, y, z]`` full extents, sphere ``[radius]``, cylinder ``[height, radius]`` — MoveIt's
  order), ``meshes[]`` + ``mesh_poses[]`` (vertices and triangles inline), ``operation``
  (REMOVE drops the object, APPEND adds shapes to it, ADD replaces it).
* ``allowed_collision_matrix``: ``entry_names`` + ``entry_values[i]`` (a list of booleans or
  ``{enabled: [...]}``) and ``default_entry_names``/``default_entry_values``.
* ``robot_state``: ``joint_state`` (name/position) and ``attached_collision_objects``.
* ``fixed_frame_transforms``: frames that objects may be given in.

An object with several shapes becomes one :class:`~manipplan.scene.model.Obstacle` per shape,
named ``<id>/<k>``; allowed-collision entries for ``<id>`` are expanded to all its parts.

Messages may be bare or wrapped in one outer key (``{planning_scene: {...}}``, ``{request: ...}``);
poses and vectors may be lists (``[x, y, z, w]``) or mappings (``{x:, y:, z:, w:}``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import SceneError
from .model import AttachedObject, JointGoal, Obstacle, Pose, PoseGoal, Scene, Shape
from .spec import MISSING, compose_poses, format_key_path, key_path_error

__all__ = [
    "MoveItProblem",
    "MoveItRequest",
    "MoveItScene",
    "motion_plan_request_from_dict",
    "moveit_problem",
    "normalize_planner_id",
    "planner_for_id",
    "planning_scene_from_dict",
]

log = logging.getLogger(__name__)

SCENE_KEYS = frozenset(
    {
        "name",
        "robot_state",
        "robot_model_name",
        "fixed_frame_transforms",
        "allowed_collision_matrix",
        "link_padding",
        "link_scale",
        "object_colors",
        "world",
        "is_diff",
    }
)
REQUEST_KEYS = frozenset(
    {
        "workspace_parameters",
        "start_state",
        "goal_constraints",
        "path_constraints",
        "trajectory_constraints",
        "reference_trajectories",
        "pipeline_id",
        "planner_id",
        "group_name",
        "num_planning_attempts",
        "allowed_planning_time",
        "max_velocity_scaling_factor",
        "max_acceleration_scaling_factor",
        "cartesian_speed_end_effector_link",
        "max_cartesian_speed",
    }
)

_PRIMITIVE_TYPES = {"box": 1, "sphere": 2, "cylinder": 3, "cone": 4}
_PRIMITIVE_NAMES = {v: k for k, v in _PRIMITIVE_TYPES.items()}
_OPERATIONS = {"add": 0, "remove": 1, "append": 2, "move": 3}
_WORLD_FRAMES = ("", "world", "/world")
DEFAULT_PLANNING_TIME = 5.0  # [s], MoveIt's default when allowed_planning_time is 0 or missing


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MoveItScene:
    """A parsed ``PlanningScene``: the world, the robot state it carries, and where it came from.

    ``parts`` maps each MoveIt object id to the obstacle names made from it; ``base_pose`` is the
    robot's ``virtual_joint`` transform (identity unless the robot base is moved).
    """

    scene: Scene
    joint_state: dict[str, float] = field(default_factory=dict)
    robot_model_name: str = ""
    parts: dict[str, tuple[str, ...]] = field(default_factory=dict)
    base_pose: Pose = field(default_factory=Pose)
    source: Path | None = None
    # obstacle / attached-object name -> (frame, key path): poses given relative to a frame that
    # is not the world (a robot link, or a frame only the robot knows); resolved with the robot
    # state by :func:`manipplan.scene.moveit_frames.resolve_frames`
    anchors: dict[str, tuple[str, str]] = field(default_factory=dict)


@dataclass(frozen=True)
class MoveItRequest:
    """A parsed ``MotionPlanRequest`` (goal from ``goal_constraints[0]``).

    ``goal_tolerances`` maps joint names to (above, below) tolerances [rad or m] when the request
    gives them; scaling factors of 0 (MoveIt's "use the default") are read as 1.
    """

    group: str
    start: dict[str, float]
    goal: JointGoal | PoseGoal
    planner_id: str = ""
    pipeline_id: str = ""
    time_limit: float = DEFAULT_PLANNING_TIME  # [s]
    attempts: int = 1
    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    goal_tolerances: dict[str, tuple[float, float]] = field(default_factory=dict)
    n_goal_sets: int = 1
    start_attached: tuple[AttachedObject, ...] = ()
    source: Path | None = None
    # pose goals: header.frame_id of the position and the orientation constraint
    goal_frames: tuple[str, str] = ("", "")
    start_anchors: dict[str, tuple[str, str]] = field(default_factory=dict)
    attempts_given: bool = False
    time_limit_given: bool = False


@dataclass(frozen=True)
class MoveItProblem:
    """A MoveIt planning problem: scene + request merged.

    ``start`` holds every joint value given (scene robot state, overridden by the request's start
    state), including non-group joints such as fingers; ``scene.attached`` merges the attached
    objects of both.
    """

    scene: Scene
    group: str
    start: dict[str, float]
    goal: JointGoal | PoseGoal
    planner_id: str
    time_limit: float  # [s]
    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    goal_tolerances: dict[str, tuple[float, float]] = field(default_factory=dict)
    robot_model_name: str = ""
    base_pose: Pose = field(default_factory=Pose)
    parts: dict[str, tuple[str, ...]] = field(default_factory=dict)
    scene_source: Path | None = None
    request_source: Path | None = None
    anchors: dict[str, tuple[str, str]] = field(default_factory=dict)
    goal_frames: tuple[str, str] = ("", "")
    attempts: int = 1
    time_limit_given: bool = False

    @property
    def planner_name(self) -> str:
        """``planner_id`` without MoveIt decorations (see :func:`normalize_planner_id`)."""
        return normalize_planner_id(self.planner_id)


_PLANNER_ALIASES = {"KPIECE": "KPIECE1", "BKPIECE": "BKPIECE1", "LBKPIECE": "LBKPIECE1",
                    "INFORMEDRRTSTAR": "InformedRRTstar", "SORRTSTAR": "SORRTstar", "BITSTAR": "BITstar"}
_CONFIG_SUFFIXES = ("kConfigDefault", "ConfigDefault", "Default", "Good", "Fast", "Slow", "Config")


def planner_for_id(planner_id: str, default: str = "RRTConnect") -> tuple[str, str]:
    """The manipplan planner a MoveIt ``planner_id`` names, and a note saying so.

    MoveIt configuration names (``RRTConnectkConfigDefault``, ``BKPIECEGood``,
    ``geometric::PRM``, ``panda_arm[RRTstarkConfigDefault]``) map to the OMPL planner they
    configure; an empty id or one that names no planner gives ``default`` (the note says why).
    """
    from ..planning.registry import PLANNERS

    raw = planner_id.strip()
    if not raw:
        return default, f"planner {default} (the request's planner_id is empty: the default)"
    s = normalize_planner_id(raw)
    by_lower = {n.lower(): n for n in PLANNERS}
    cands = [s]
    for suf in _CONFIG_SUFFIXES:
        if s.endswith(suf) and len(s) > len(suf):
            cands.append(s[: -len(suf)])
    for c in cands:
        hit = by_lower.get(c.lower()) or _PLANNER_ALIASES.get(c.upper())
        if hit is not None and (hit in PLANNERS):
            return hit, f"planner {hit} from the request's planner_id {raw!r}"
    log.warning("planner_id %r names no planner manipplan has; using %s", raw, default)
    return default, (f"planner {default}: the request's planner_id {raw!r} names no planner manipplan has "
                     "(see `manipplan planners`); using the default")


def normalize_planner_id(planner_id: str) -> str:
    """``"panda_arm[RRTConnectkConfigDefault]"`` → ``"RRTConnect"``; ``"BKPIECEGood"`` is kept."""
    s = planner_id.strip()
    if s.endswith("]") and "[" in s:
        s = s[s.index("[") + 1 : -1]
    s = s.removeprefix("geometric::")
    return s.removesuffix("kConfigDefault")


# --------------------------------------------------------------------------------------------
# Walking a message with key paths
# --------------------------------------------------------------------------------------------


class _At:
    """A place in a message: the source file and the key path, for error messages."""

    __slots__ = ("source", "path")

    def __init__(self, source: Path | None, path: tuple[str | int, ...] = ()) -> None:
        self.source = source
        self.path = path

    def __truediv__(self, key: str | int) -> _At:
        return _At(self.source, (*self.path, key))

    def error(self, message: str, got: Any = MISSING) -> SceneError:
        return key_path_error(self.source, format_key_path(self.path), message, got)


def _map(at: _At, v: Any, what: str) -> dict:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise at.error(f"expected {what} (a mapping)", v)
    return v


def _list(at: _At, v: Any, what: str) -> list:
    if v is None:
        return []
    if not isinstance(v, list):
        raise at.error(f"expected {what} (a list)", v)
    return v


def _num(at: _At, v: Any, what: str = "a finite number") -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise at.error(f"expected {what}", v)
    try:
        x = float(v)
    except OverflowError:  # an integer beyond the float range
        raise at.error(f"expected {what}; this integer is too large", v) from None
    if not math.isfinite(x):
        raise at.error(f"expected {what}; NaN and infinity are not allowed", v)
    return x


def _str(at: _At, v: Any, what: str, *, required: bool = False) -> str:
    if v is None:
        v = ""
    if isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) < 1e300:
        v = str(v)
    if not isinstance(v, str):
        raise at.error(f"expected {what} (a string)", v)
    if required and not v.strip():
        raise at.error(f"expected {what} (a non-empty string)", v)
    return v


def _vec(at: _At, v: Any, keys: tuple[str, ...], what: str) -> tuple[float, ...]:
    if v is None:
        return tuple(0.0 for _ in keys)
    if isinstance(v, dict):
        unknown = [k for k in v if k not in keys]
        if unknown:
            raise at.error(
                f"expected {what} with keys {', '.join(keys)}; unknown key {unknown[0]!r}", v
            )
        return tuple(_num(at / k, v.get(k, 0.0)) for k in keys)
    if isinstance(v, list) and len(v) == len(keys):
        return tuple(_num(at / i, x) for i, x in enumerate(v))
    raise at.error(f"expected {what}: a list [{', '.join(keys)}] or a mapping", v)


def _pose(at: _At, v: Any) -> Pose:
    """A ``geometry_msgs/Pose`` (``position`` + ``orientation``) or ``Transform``."""
    m = _map(at, v, "a pose")
    pos_key = "position" if "translation" not in m else "translation"
    rot_key = "orientation" if "rotation" not in m else "rotation"
    p = _vec(at / pos_key, m.get(pos_key), ("x", "y", "z"), "a position")
    if m.get(rot_key) is None:
        q: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
    else:
        q = _vec(at / rot_key, m[rot_key], ("x", "y", "z", "w"), "a quaternion [x, y, z, w]")
    if math.sqrt(sum(c * c for c in q)) < 1e-9:
        # MoveIt: "Empty quaternion found in pose message. Setting to neutral orientation."
        log.warning("%s: zero quaternion, using identity", format_key_path((at / rot_key).path))
        q = (0.0, 0.0, 0.0, 1.0)
    return Pose(p, q)  # type: ignore[arg-type]


def _unwrap(data: Any, keys: frozenset[str], what: str, source: Path | None) -> tuple[dict, _At]:
    """The message itself, or the one mapping under an outer key that looks like it."""
    where = str(source) if source is not None else "<message>"
    if data is None:
        raise SceneError(f"{where}: the file is empty; expected a {what} message")
    if not isinstance(data, dict):
        raise SceneError(
            f"{where}: expected a {what} message (a mapping), got {type(data).__name__}"
        )
    at = _At(source)
    if keys & data.keys():
        return data, at
    inner = [(k, v) for k, v in data.items() if isinstance(v, dict) and keys & v.keys()]
    if len(inner) == 1:
        return inner[0][1], at / inner[0][0]
    raise SceneError(
        f"{where}: does not look like a {what} message: none of its keys "
        f"({', '.join(sorted(keys)[:6])}, ...) found (got keys: {', '.join(map(str, data)) or 'none'})"
    )


def _operation(at: _At, v: Any) -> str:
    if v is None:
        return "add"
    if isinstance(v, bool):
        raise at.error("expected an operation ADD, REMOVE, APPEND or MOVE (or 0..3)", v)
    if isinstance(v, int) and v in _OPERATIONS.values():
        return next(k for k, n in _OPERATIONS.items() if n == v)
    if isinstance(v, str) and v.strip().lower() in _OPERATIONS:
        return v.strip().lower()
    if isinstance(v, str):  # a byte field as ROS 2 echoes it: b'\x01', or a raw control char
        text = v.strip()
        byte = {f"b'\\x0{i}'": i for i in range(4)}.get(text)
        if byte is None and len(v) == 1 and ord(v) < 4:
            byte = ord(v)
        if byte is not None:
            return next(k for k, n in _OPERATIONS.items() if n == byte)
    raise at.error("expected an operation ADD, REMOVE, APPEND or MOVE (or 0..3)", v)


# --------------------------------------------------------------------------------------------
# Shapes and objects
# --------------------------------------------------------------------------------------------


def _dims(at: _At, dims: list, n: int, what: str) -> list[float]:
    if len(dims) != n:
        raise at.error(f"expected {what}", dims)
    out = [_num(at / i, d) for i, d in enumerate(dims)]
    for i, d in enumerate(out):
        if d <= 0:
            raise at.error(f"expected {what}; element {i} must be > 0", dims)
    return out


def _primitive(at: _At, v: Any) -> Shape:
    m = _map(at, v, "a shape_msgs/SolidPrimitive")
    t = m.get("type")
    if isinstance(t, str) and t.strip().lower() in _PRIMITIVE_TYPES:
        kind = t.strip().lower()
    elif isinstance(t, int) and not isinstance(t, bool) and t in _PRIMITIVE_NAMES:
        kind = _PRIMITIVE_NAMES[t]
    else:
        raise (at / "type").error("expected a primitive type box|sphere|cylinder (or 1|2|3)", t)
    dims = _list(at / "dimensions", m.get("dimensions"), "dimensions")
    if kind == "cone":
        raise (at / "type").error("cone primitives are not supported (use a cylinder or a mesh)", t)
    if kind == "box":
        x, y, z = _dims(at / "dimensions", dims, 3, "box dimensions [x, y, z] (full extents, m)")
        return Shape("box", size=(x, y, z))
    if kind == "sphere":
        (r,) = _dims(at / "dimensions", dims, 1, "sphere dimensions [radius] (m)")
        return Shape("sphere", radius=r)
    h, r = _dims(
        at / "dimensions", dims, 2, "cylinder dimensions [height, radius] (m; MoveIt order)"
    )
    return Shape("cylinder", radius=r, length=h)


def _mesh(at: _At, v: Any) -> Shape:
    m = _map(at, v, "a shape_msgs/Mesh")
    verts = _list(at / "vertices", m.get("vertices"), "vertices")
    tris = _list(at / "triangles", m.get("triangles"), "triangles")
    if not verts or not tris:
        raise at.error(
            "expected a mesh with vertices and triangles",
            f"{len(verts)} vertices, {len(tris)} triangles",
        )
    V = tuple(
        _vec(at / "vertices" / i, p, ("x", "y", "z"), "a vertex") for i, p in enumerate(verts)
    )
    F = []
    for i, t in enumerate(tris):
        ta = at / "triangles" / i
        idx = t.get("vertex_indices") if isinstance(t, dict) else t
        if not isinstance(idx, list) or len(idx) != 3:
            raise ta.error("expected a triangle {vertex_indices: [i, j, k]}", t)
        for j in idx:
            if isinstance(j, bool) or not isinstance(j, int) or not 0 <= j < len(V):
                raise ta.error(f"expected vertex indices in 0..{len(V) - 1}", idx)
        F.append((idx[0], idx[1], idx[2]))
    return Shape("mesh", mesh_vertices=V, mesh_triangles=tuple(F))  # type: ignore[arg-type]


def _frame_pose(at: _At, obj: dict, frames: Mapping[str, tuple[str, Pose]]) -> tuple[str, Pose]:
    """(root, T_root_frame) of an object's ``header.frame_id``: root ``""`` is the world; a frame
    not known here (a robot link, say) is its own root, resolved later with the robot state."""
    header = _map(at / "header", obj.get("header"), "a header")
    frame = _str(at / "header" / "frame_id", header.get("frame_id"), "a frame id").strip()
    return frames.get(frame, (frame, Pose()))


def _object_shapes(at: _At, obj: dict, T_world_frame: Pose) -> list[tuple[Shape, Pose]]:
    """All shapes of a ``CollisionObject`` with their poses in the frame's parent (world)."""
    T_frame_obj = _pose(at / "pose", obj["pose"]) if obj.get("pose") is not None else Pose()
    T = compose_poses(T_world_frame, T_frame_obj)
    out: list[tuple[Shape, Pose]] = []
    for shapes_key, poses_key, read in (
        ("primitives", "primitive_poses", _primitive),
        ("meshes", "mesh_poses", _mesh),
    ):
        shapes = _list(at / shapes_key, obj.get(shapes_key), shapes_key)
        poses = _list(at / poses_key, obj.get(poses_key), poses_key)
        if len(shapes) != len(poses):
            raise (at / poses_key).error(
                f"expected one pose per entry of {shapes_key} ({len(shapes)})",
                f"{len(poses)} poses",
            )
        for i, (s, p) in enumerate(zip(shapes, poses, strict=True)):
            shape = read(at / shapes_key / i, s)
            out.append((shape, compose_poses(T, _pose(at / poses_key / i, p))))
    if _list(at / "planes", obj.get("planes"), "planes"):
        raise (at / "planes").error(
            "plane shapes are not supported (use a thin box)", obj["planes"]
        )
    return out


def _collision_objects(
    at: _At, objects: list, frames: dict[str, tuple[str, Pose]], roots: dict[str, tuple[str, str]]
) -> dict[str, list[tuple[Shape, Pose]]]:
    """Apply the ADD/REMOVE/APPEND operations in order: object id → shapes (poses relative to
    the object's root frame; ``roots`` gets object id → (root, key path) for non-world roots).
    Each object's id becomes a frame later objects may name (MoveIt's object frames)."""
    result: dict[str, list[tuple[Shape, Pose]]] = {}
    for i, v in enumerate(objects):
        oat = at / i
        obj = _map(oat, v, "a moveit_msgs/CollisionObject")
        oid = _str(oat / "id", obj.get("id"), "an object id", required=True)
        op = _operation(oat / "operation", obj.get("operation"))
        if op == "remove":
            result.pop(oid, None)
            continue
        if op == "move":
            log.warning("%s: MOVE operation on %r ignored", format_key_path(oat.path), oid)
            continue
        root, T_root_frame = _frame_pose(oat, obj, frames)
        if op == "append" and oid in result and roots.get(oid, ("", ""))[0] != root:
            raise (oat / "header" / "frame_id").error(
                f"APPEND to object {oid!r} in another root frame than the object's", root
            )
        shapes = _object_shapes(oat, obj, T_root_frame)
        if root:
            roots[oid] = (root, format_key_path((oat / "header" / "frame_id").path))
        if op == "append":
            result.setdefault(oid, []).extend(shapes)
        else:
            result[oid] = shapes
            T_obj = _pose(oat / "pose", obj["pose"]) if obj.get("pose") is not None else Pose()
            frames.setdefault(oid, (root, compose_poses(T_root_frame, T_obj)))
    return result


def _name_parts(oid: str, shapes: list) -> list[str]:
    return [oid] if len(shapes) == 1 else [f"{oid}/{k}" for k in range(len(shapes))]


def _joint_state(at: _At, v: Any) -> dict[str, float]:
    m = _map(at, v, "a sensor_msgs/JointState")
    names = _list(at / "name", m.get("name"), "joint names")
    pos = _list(at / "position", m.get("position"), "joint positions")
    if not pos and names:
        log.warning("%s: joint names without positions ignored", format_key_path(at.path))
        return {}
    if len(names) != len(pos):
        raise (at / "position").error(f"expected one position per joint name ({len(names)})", pos)
    out: dict[str, float] = {}
    for i, (n, p) in enumerate(zip(names, pos, strict=True)):
        name = _str(at / "name" / i, n, "a joint name", required=True)
        if name in out:
            raise (at / "name" / i).error("duplicate joint name", name)
        out[name] = _num(at / "position" / i, p, "a joint position [rad or m]")
    return out


def _attached_objects(
    at: _At, objects: list, anchors: dict[str, tuple[str, str]] | None = None
) -> list[tuple[str, AttachedObject]]:
    """(object id, attached object) for each shape of each ``AttachedCollisionObject``. Poses
    given in a frame other than the link's (``""`` = the link) are recorded in ``anchors``
    (part name -> (frame, key path)) and converted with the robot state later."""
    out: list[tuple[str, AttachedObject]] = []
    anchors = {} if anchors is None else anchors
    for i, v in enumerate(objects):
        aat = at / i
        a = _map(aat, v, "a moveit_msgs/AttachedCollisionObject")
        link = _str(aat / "link_name", a.get("link_name"), "a link name", required=True)
        obj = _map(aat / "object", a.get("object"), "a CollisionObject")
        oat = aat / "object"
        oid = _str(oat / "id", obj.get("id"), "an object id", required=True)
        if _operation(oat / "operation", obj.get("operation")) == "remove":
            continue
        frame = _str(
            oat / "header" / "frame_id",
            _map(oat / "header", obj.get("header"), "a header").get("frame_id"),
            "a frame id",
        )
        frame = frame.strip()
        touch = [link] + [
            _str(aat / "touch_links" / k, t, "a link name", required=True)
            for k, t in enumerate(_list(aat / "touch_links", a.get("touch_links"), "touch links"))
        ]
        shapes = _object_shapes(oat, obj, Pose())
        for name, (shape, pose) in zip(_name_parts(oid, shapes), shapes, strict=True):
            out.append((oid, AttachedObject(name, link, shape, pose, tuple(dict.fromkeys(touch)))))
            if frame not in ("", link):
                anchors[name] = (frame, format_key_path((oat / "header" / "frame_id").path))
    return out


def _acm(
    at: _At, v: Any, expand: Mapping[str, tuple[str, ...]], all_names: Iterable[str]
) -> set[frozenset[str]]:
    """Allowed pairs from an ``AllowedCollisionMatrix`` (MoveIt semantics: later rows win)."""
    m = _map(at, v, "an allowed_collision_matrix")
    names = [
        _str(at / "entry_names" / i, n, "an entry name", required=True)
        for i, n in enumerate(_list(at / "entry_names", m.get("entry_names"), "entry names"))
    ]
    rows = _list(at / "entry_values", m.get("entry_values"), "entry values")
    if len(rows) != len(names):
        raise (at / "entry_values").error(
            f"expected one row per entry name ({len(names)} rows)", f"{len(rows)} rows"
        )
    allowed: dict[frozenset[str], bool] = {}
    for i, row in enumerate(rows):
        rat = at / "entry_values" / i
        vals = row.get("enabled") if isinstance(row, dict) else row
        if isinstance(row, dict):
            rat = rat / "enabled"
        if not isinstance(vals, list) or len(vals) != len(names):
            raise rat.error(f"expected {len(names)} booleans, one per entry name", vals)
        for j, b in enumerate(vals):
            if not isinstance(b, bool):
                raise (rat / j).error("expected true or false", b)
            if i != j:
                allowed[frozenset((names[i], names[j]))] = b
    pairs = {p for p, ok in allowed.items() if ok}
    dnames = _list(at / "default_entry_names", m.get("default_entry_names"), "default entry names")
    dvals = _list(
        at / "default_entry_values", m.get("default_entry_values"), "default entry values"
    )
    if len(dnames) != len(dvals):
        raise (at / "default_entry_values").error(
            f"expected one value per default entry name ({len(dnames)})", dvals
        )
    everyone = list(dict.fromkeys([*names, *all_names]))
    for i, (n, b) in enumerate(zip(dnames, dvals, strict=True)):
        if not isinstance(b, bool):
            raise (at / "default_entry_values" / i).error("expected true or false", b)
        if b:
            pairs |= {
                frozenset((n, o)) for o in everyone if o != n and frozenset((n, o)) not in allowed
            }
    # object ids → their part names
    out: set[frozenset[str]] = set()
    for p in pairs:
        a, b = tuple(p)
        out |= {
            frozenset((x, y)) for x in expand.get(a, (a,)) for y in expand.get(b, (b,)) if x != y
        }
    return out


# --------------------------------------------------------------------------------------------
# Public parsers
# --------------------------------------------------------------------------------------------


def planning_scene_from_dict(
    data: Any, source: str | Path | None = None, *, world_frames: Iterable[str] = ()
) -> MoveItScene:
    """Read a ``moveit_msgs/PlanningScene`` (parsed YAML) into a :class:`MoveItScene`.

    Objects may be given in the world frame (``""``, ``world``), a frame of
    ``fixed_frame_transforms``, or one of ``world_frames`` (frames known to coincide with the
    world, e.g. the robot's root link).
    """
    src = Path(source) if source is not None else None
    msg, at = _unwrap(data, SCENE_KEYS, "moveit_msgs/PlanningScene", src)
    frames: dict[str, tuple[str, Pose]] = {f: ("", Pose()) for f in (*_WORLD_FRAMES, *world_frames)}
    for i, t in enumerate(
        _list(at / "fixed_frame_transforms", msg.get("fixed_frame_transforms"), "transforms")
    ):
        tat = at / "fixed_frame_transforms" / i
        tm = _map(tat, t, "a geometry_msgs/TransformStamped")
        parent = _str(
            tat / "header" / "frame_id",
            _map(tat / "header", tm.get("header"), "a header").get("frame_id"),
            "a frame id",
        )
        child = _str(tat / "child_frame_id", tm.get("child_frame_id"), "a frame id", required=True).strip()
        parent = parent.strip()
        root, T_root_parent = frames.get(parent, (parent, Pose()))  # unknown: a robot frame, resolved later
        T = _pose(tat / "transform", tm.get("transform"))
        if child in _WORLD_FRAMES and not root:
            continue  # the world relative to the world (MotionBenchMaker writes "" -> world, identity)
        # (a transform from a robot frame to "world" says where the world is: objects given in
        # "world" then hang from that robot frame)
        frames[child] = (root, compose_poses(T_root_parent, T))

    world = _map(at / "world", msg.get("world"), "a PlanningSceneWorld")
    roots: dict[str, tuple[str, str]] = {}
    by_id = _collision_objects(
        at / "world" / "collision_objects",
        _list(
            at / "world" / "collision_objects", world.get("collision_objects"), "collision objects"
        ),
        frames,
        roots,
    )
    parts: dict[str, tuple[str, ...]] = {}
    obstacles: list[Obstacle] = []
    anchors: dict[str, tuple[str, str]] = {}
    for oid, shapes in by_id.items():
        names = _name_parts(oid, shapes)
        parts[oid] = tuple(names)
        obstacles += [Obstacle(n, s, p) for n, (s, p) in zip(names, shapes, strict=True)]
        if oid in roots:
            anchors.update({n: roots[oid] for n in names})
    if world.get("octomap"):
        log.warning("%s: octomap ignored", format_key_path((at / "world" / "octomap").path))

    rs = _map(at / "robot_state", msg.get("robot_state"), "a moveit_msgs/RobotState")
    joints = _joint_state(at / "robot_state" / "joint_state", rs.get("joint_state"))
    attached = []
    for oid, a in _attached_objects(
        at / "robot_state" / "attached_collision_objects",
        _list(
            at / "robot_state" / "attached_collision_objects",
            rs.get("attached_collision_objects"),
            "attached objects",
        ),
        anchors,
    ):
        parts[oid] = (*parts.get(oid, ()), a.name)
        attached.append(a)
    base_pose = Pose()
    mdof = _map(
        at / "robot_state" / "multi_dof_joint_state",
        rs.get("multi_dof_joint_state"),
        "a MultiDOFJointState",
    )
    transforms = _list(
        at / "robot_state" / "multi_dof_joint_state" / "transforms",
        mdof.get("transforms"),
        "transforms",
    )
    if transforms:
        base_pose = _pose(
            at / "robot_state" / "multi_dof_joint_state" / "transforms" / 0, transforms[0]
        )

    all_names = [*(o.name for o in obstacles), *(a.name for a in attached), *parts]
    pairs = _acm(
        at / "allowed_collision_matrix", msg.get("allowed_collision_matrix"), parts, all_names
    )
    name = _str(at / "name", msg.get("name"), "a scene name") or (src.stem if src else "scene")
    try:
        scene = Scene(
            obstacles=tuple(obstacles),
            attached=tuple(attached),
            allowed_pairs=frozenset(pairs),
            name=name,
        )
    except SceneError as exc:
        raise SceneError(f"{src or '<message>'}: {exc}") from exc
    return MoveItScene(
        scene=scene,
        joint_state=joints,
        robot_model_name=_str(at / "robot_model_name", msg.get("robot_model_name"), "a robot name"),
        parts=parts,
        base_pose=base_pose,
        source=src,
        anchors=anchors,
    )


def _pose_goal(at: _At, c: dict) -> tuple[PoseGoal, tuple[str, str]]:
    pcs = _list(at / "position_constraints", c.get("position_constraints"), "position constraints")
    ocs = _list(
        at / "orientation_constraints", c.get("orientation_constraints"), "orientation constraints"
    )
    if not pcs:
        raise (at / "position_constraints").error(
            "a pose goal needs a position constraint (orientation-only goals are not supported)",
            ocs,
        )
    if len(pcs) > 1 or len(ocs) > 1:
        raise at.error(
            "expected at most one position and one orientation constraint",
            f"{len(pcs)} and {len(ocs)}",
        )
    pat = at / "position_constraints" / 0
    pc = _map(pat, pcs[0], "a PositionConstraint")
    link = _str(pat / "link_name", pc.get("link_name"), "a link name")
    frame = _str(
        pat / "header" / "frame_id",
        _map(pat / "header", pc.get("header"), "a header").get("frame_id"),
        "a frame id",
    )
    frame = frame.strip()
    ofr = frame
    offset = _vec(
        pat / "target_point_offset", pc.get("target_point_offset"), ("x", "y", "z"), "an offset"
    )
    if any(abs(x) > 1e-12 for x in offset):
        raise (pat / "target_point_offset").error(
            "a non-zero target_point_offset is not supported", offset
        )
    region = _map(pat / "constraint_region", pc.get("constraint_region"), "a BoundingVolume")
    rat = pat / "constraint_region"
    prims = _list(rat / "primitives", region.get("primitives"), "primitives")
    poses = _list(rat / "primitive_poses", region.get("primitive_poses"), "primitive poses")
    if len(prims) != 1 or len(poses) != 1:
        raise rat.error(
            "expected one primitive and one primitive pose in the constraint region", region
        )
    shape = _primitive(rat / "primitives" / 0, prims[0])
    center = _pose(rat / "primitive_poses" / 0, poses[0])
    if shape.kind == "sphere":
        pos_tol = float(shape.radius or 0)
    elif shape.kind == "box":
        pos_tol = min(shape.size or (0.0,)) / 2
    else:
        pos_tol = min(float(shape.radius or 0), float(shape.length or 0) / 2)
    quat: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
    ori_tol = math.pi  # no orientation constraint: any orientation
    if ocs:
        oat = at / "orientation_constraints" / 0
        oc = _map(oat, ocs[0], "an OrientationConstraint")
        olink = _str(oat / "link_name", oc.get("link_name"), "a link name")
        if olink != link:
            raise (oat / "link_name").error(
                f"expected the position constraint's link {link!r}", olink
            )
        ofr = _str(
            oat / "header" / "frame_id",
            _map(oat / "header", oc.get("header"), "a header").get("frame_id"),
            "a frame id",
        )
        ofr = ofr.strip()
        quat = _pose(oat, {"orientation": oc.get("orientation")}).quat_xyzw
        tols = [
            _num(oat / k, oc.get(k, math.pi), "a tolerance [rad]")
            for k in (
                "absolute_x_axis_tolerance",
                "absolute_y_axis_tolerance",
                "absolute_z_axis_tolerance",
            )
        ]
        ori_tol = min(tols)
    goal = PoseGoal(
        pose=Pose(center.position, quat),  # type: ignore[arg-type]
        frame=link or None,
        position_tolerance=max(pos_tol, 1e-9),
        orientation_tolerance=max(ori_tol, 1e-9),
    )
    return goal, (frame if frame not in _WORLD_FRAMES else "", ofr if ofr not in _WORLD_FRAMES else "")


def motion_plan_request_from_dict(data: Any, source: str | Path | None = None) -> MoveItRequest:
    """Read a ``moveit_msgs/MotionPlanRequest`` (parsed YAML) into a :class:`MoveItRequest`."""
    src = Path(source) if source is not None else None
    msg, at = _unwrap(data, REQUEST_KEYS, "moveit_msgs/MotionPlanRequest", src)
    group = _str(at / "group_name", msg.get("group_name"), "a planning group name", required=True)
    ss = _map(at / "start_state", msg.get("start_state"), "a moveit_msgs/RobotState")
    start = _joint_state(at / "start_state" / "joint_state", ss.get("joint_state"))
    start_anchors: dict[str, tuple[str, str]] = {}
    attached = [
        a
        for _, a in _attached_objects(
            at / "start_state" / "attached_collision_objects",
            _list(
                at / "start_state" / "attached_collision_objects",
                ss.get("attached_collision_objects"),
                "attached objects",
            ),
            start_anchors,
        )
    ]
    goal_frames = ("", "")

    gat = at / "goal_constraints"
    goals = _list(gat, msg.get("goal_constraints"), "goal constraints")
    if not goals:
        raise gat.error("the request has no goal (expected at least one entry)", goals)
    c = _map(gat / 0, goals[0], "a moveit_msgs/Constraints")
    if _list(
        gat / 0 / "visibility_constraints",
        c.get("visibility_constraints"),
        "visibility constraints",
    ):
        raise (gat / 0 / "visibility_constraints").error("visibility constraints are not supported")
    jcs = _list(gat / 0 / "joint_constraints", c.get("joint_constraints"), "joint constraints")
    tolerances: dict[str, tuple[float, float]] = {}
    goal: JointGoal | PoseGoal
    if jcs:
        if c.get("position_constraints") or c.get("orientation_constraints"):
            raise (gat / 0).error("mixing joint and pose constraints in one goal is not supported")
        values: dict[str, float] = {}
        for i, jc in enumerate(jcs):
            jat = gat / 0 / "joint_constraints" / i
            j = _map(jat, jc, "a JointConstraint")
            name = _str(jat / "joint_name", j.get("joint_name"), "a joint name", required=True)
            if name in values:
                raise (jat / "joint_name").error("duplicate joint in the goal", name)
            if "position" not in j:
                raise (jat / "position").error("required key is missing")
            values[name] = _num(jat / "position", j["position"], "a joint position [rad or m]")
            if "tolerance_above" in j or "tolerance_below" in j:
                tolerances[name] = (
                    _num(jat / "tolerance_above", j.get("tolerance_above", 0.0), "a tolerance"),
                    _num(jat / "tolerance_below", j.get("tolerance_below", 0.0), "a tolerance"),
                )
                for k, tol in zip(("tolerance_above", "tolerance_below"), tolerances[name], strict=True):
                    if tol < 0:
                        raise (jat / k).error("expected a tolerance >= 0 [rad or m]", tol)
        goal = JointGoal(values)
    else:
        goal, goal_frames = _pose_goal(gat / 0, c)

    t = msg.get("allowed_planning_time")
    time_limit = (
        DEFAULT_PLANNING_TIME if t is None else _num(at / "allowed_planning_time", t, "a time [s]")
    )
    if time_limit < 0:
        raise (at / "allowed_planning_time").error("expected a time >= 0 [s]", t)
    time_limit = time_limit or DEFAULT_PLANNING_TIME

    def scaling(key: str) -> float:
        v = msg.get(key)
        x = 0.0 if v is None else _num(at / key, v, "a scaling factor in [0, 1]")
        if not 0 <= x <= 1:
            raise (at / key).error(
                "expected a scaling factor in [0, 1] (0 means the default, 1)", v
            )
        return x or 1.0

    attempts = msg.get("num_planning_attempts")
    return MoveItRequest(
        group=group,
        start=start,
        goal=goal,
        planner_id=_str(at / "planner_id", msg.get("planner_id"), "a planner id"),
        pipeline_id=_str(at / "pipeline_id", msg.get("pipeline_id"), "a pipeline id"),
        time_limit=time_limit,
        attempts=max(1, int(_num(at / "num_planning_attempts", attempts)))
        if attempts is not None
        else 1,
        velocity_scaling=scaling("max_velocity_scaling_factor"),
        acceleration_scaling=scaling("max_acceleration_scaling_factor"),
        goal_tolerances=tolerances,
        n_goal_sets=len(goals),
        start_attached=tuple(attached),
        source=src,
        goal_frames=goal_frames,
        start_anchors=start_anchors,
        attempts_given=attempts is not None,
        time_limit_given=bool(t),
    )


def moveit_problem(scene: MoveItScene, request: MoveItRequest) -> MoveItProblem:
    """Merge a parsed scene and request (the request's start state wins)."""
    attached = {a.name: a for a in scene.scene.attached}
    attached.update({a.name: a for a in request.start_attached})
    world = scene.scene
    try:
        merged = Scene(
            obstacles=world.obstacles,
            attached=tuple(attached.values()),
            allowed_pairs=world.allowed_pairs,
            padding=world.padding,
            name=world.name,
        )
    except SceneError as exc:
        raise SceneError(f"{request.source or '<request>'}: start_state: {exc}") from exc
    return MoveItProblem(
        scene=merged,
        group=request.group,
        start={**scene.joint_state, **request.start},
        goal=request.goal,
        planner_id=request.planner_id,
        time_limit=request.time_limit,
        velocity_scaling=request.velocity_scaling,
        acceleration_scaling=request.acceleration_scaling,
        goal_tolerances=dict(request.goal_tolerances),
        robot_model_name=scene.robot_model_name,
        base_pose=scene.base_pose,
        parts=dict(scene.parts),
        scene_source=scene.source,
        request_source=request.source,
        anchors={**{k: v for k, v in scene.anchors.items() if k not in {a.name for a in request.start_attached}},
                 **request.start_anchors},
        goal_frames=request.goal_frames,
        attempts=request.attempts,
        time_limit_given=request.time_limit_given,
    )
