"""Readers for the fields of MoveIt messages: key paths for errors, numbers, strings, vectors,
poses, shapes (``SolidPrimitive``, ``Mesh``), ``CollisionObject`` operations, ``JointState``,
``AttachedCollisionObject`` and the ``AllowedCollisionMatrix``.

Used by :mod:`manipplan.scene.moveit`, which reads whole ``PlanningScene`` and
``MotionPlanRequest`` messages with them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import SceneError
from .model import AttachedObject, Pose, Shape
from .spec import MISSING, compose_poses, format_key_path, key_path_error

log = logging.getLogger("manipplan.scene.moveit")

_PRIMITIVE_TYPES = {"box": 1, "sphere": 2, "cylinder": 3, "cone": 4}
_PRIMITIVE_NAMES = {v: k for k, v in _PRIMITIVE_TYPES.items()}
_OPERATIONS = {"add": 0, "remove": 1, "append": 2, "move": 3}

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
