"""Plain, validated value types for a planning scene.

These are what every loader (``scene.yaml``, MoveIt ``PlanningScene``/``MotionPlanRequest``)
produces and what the collision checkers and planners consume. They hold no backend objects.

Conventions (all SI units, world frame unless said otherwise):

* A :class:`Pose` is a position [m] and a unit quaternion stored **x, y, z, w**.
* Box ``size`` is the *full* extent along x, y, z [m].
* Cylinder and capsule: ``radius`` [m] and ``length`` [m] along the local z axis; for a capsule
  ``length`` is the length of the cylindrical part (the caps add ``radius`` at each end).
* Mesh: a file path (anything trimesh loads) and a per-axis ``scale``, or the triangles inline
  (``mesh_vertices`` [m] and ``mesh_triangles`` vertex indices, e.g. from a MoveIt message).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import SceneError

ShapeKind = Literal["box", "sphere", "cylinder", "capsule", "mesh"]


@dataclass(frozen=True)
class Pose:
    """A rigid transform: ``position`` [m] and unit quaternion ``quat_xyzw``."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float)
        q = np.asarray(self.quat_xyzw, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise SceneError(f"pose position must be 3 finite numbers, got {self.position!r}")
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise SceneError(f"pose quaternion must be 4 finite numbers (x, y, z, w), got {self.quat_xyzw!r}")
        big = float(np.max(np.abs(q)))
        if big > 1.0:  # scale first so the norm of huge components does not overflow
            q = q / big
        n = float(np.linalg.norm(q))
        if n < 1e-9:
            raise SceneError(f"pose quaternion has zero norm: {self.quat_xyzw!r}")
        object.__setattr__(self, "position", tuple(float(v) for v in p))
        object.__setattr__(self, "quat_xyzw", tuple(float(v) for v in q / n))

    @property
    def rotation(self) -> np.ndarray:
        """3x3 rotation matrix."""
        from .rotations import quat_xyzw_to_matrix

        return quat_xyzw_to_matrix(self.quat_xyzw)

    def matrix(self) -> np.ndarray:
        """4x4 homogeneous transform."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T

    @staticmethod
    def from_matrix(T: np.ndarray) -> Pose:
        """Pose from a 4x4 homogeneous transform."""
        from .rotations import matrix_to_quat_xyzw

        return Pose(tuple(np.asarray(T[:3, 3], dtype=float)), matrix_to_quat_xyzw(T[:3, :3]))


@dataclass(frozen=True)
class Shape:
    """Geometry of one collision object, in its own frame."""

    kind: ShapeKind
    size: tuple[float, float, float] | None = None  # box: full extents x, y, z [m]
    radius: float | None = None  # sphere, cylinder, capsule [m]
    length: float | None = None  # cylinder, capsule: along local z [m]
    mesh_path: str | None = None  # mesh: file path (absolute after loading)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # mesh only
    # mesh given inline instead of by file (MoveIt shape_msgs/Mesh): vertices [m], index triples
    mesh_vertices: tuple[tuple[float, float, float], ...] | None = None
    mesh_triangles: tuple[tuple[int, int, int], ...] | None = None

    def __post_init__(self) -> None:
        def pos(name: str, v: float | None) -> None:
            if v is None or not np.isfinite(v) or v <= 0:
                raise SceneError(f"{self.kind} {name} must be a positive finite number [m], got {v!r}")

        if self.kind == "box":
            s = self.size
            if s is None or len(s) != 3:
                raise SceneError(f"box size must be 3 full extents [x, y, z] in metres, got {s!r}")
            for v in s:
                pos("size", v)
        elif self.kind == "sphere":
            pos("radius", self.radius)
        elif self.kind in ("cylinder", "capsule"):
            pos("radius", self.radius)
            pos("length", self.length)
        elif self.kind == "mesh":
            inline = self.mesh_vertices is not None or self.mesh_triangles is not None
            if bool(self.mesh_path) == inline:
                raise SceneError(
                    "mesh shape needs either a file path or inline mesh_vertices + mesh_triangles"
                )
            if inline:
                V = np.asarray(self.mesh_vertices or (), dtype=float)
                F = np.asarray(self.mesh_triangles or ())
                if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0 or not np.all(np.isfinite(V)):
                    raise SceneError("mesh_vertices must be a non-empty list of finite [x, y, z]")
                if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
                    raise SceneError("mesh_triangles must be a non-empty list of [i, j, k] indices")
                if not np.issubdtype(F.dtype, np.integer) or F.min() < 0 or F.max() >= len(V):
                    raise SceneError(
                        f"mesh_triangles must be integer indices into the {len(V)} mesh_vertices"
                    )
            for v in self.scale:
                pos("scale", v)
        else:
            raise SceneError(
                f"unknown shape kind {self.kind!r}; expected box, sphere, cylinder, capsule or mesh"
            )


@dataclass(frozen=True)
class Obstacle:
    """A named world collision object: one shape at a world pose."""

    name: str
    shape: Shape
    pose: Pose = field(default_factory=Pose)


@dataclass(frozen=True)
class AttachedObject:
    """An object rigidly attached to a robot link (e.g. a grasped box).

    ``pose`` is the object's pose in the link frame. ``touch_links`` may touch it without it
    counting as a collision (the attachment link is always included).
    """

    name: str
    link: str
    shape: Shape
    pose: Pose = field(default_factory=Pose)
    touch_links: tuple[str, ...] = ()


@dataclass(frozen=True)
class JointGoal:
    """Goal as joint values of the planning group, keyed by joint name."""

    values: dict[str, float]


@dataclass(frozen=True)
class NamedGoal:
    """Goal as a named state (SRDF ``group_state`` or the robot config's ``named_states``)."""

    name: str


@dataclass(frozen=True)
class PoseGoal:
    """Goal as a pose of ``frame`` (default: the group's tip frame) in the world frame.

    ``point`` [m] is the point of ``frame`` (in the frame's own axes) that must reach
    ``pose.position`` (MoveIt's PositionConstraint ``target_point_offset``; default its origin);
    the orientation is the frame's."""

    pose: Pose
    frame: str | None = None
    position_tolerance: float = 1e-3  # [m]
    orientation_tolerance: float = 1e-2  # [rad]
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        p = tuple(float(x) for x in self.point)
        if len(p) != 3 or not all(math.isfinite(x) for x in p):
            raise SceneError(f"pose goal point: expected 3 finite numbers [m], got {self.point!r}")
        object.__setattr__(self, "point", p)

    def frame_target(self) -> np.ndarray:
        """The 4x4 pose ``frame`` has when the goal is met exactly: the goal pose, moved back by
        ``point`` along the goal's axes."""
        T = self.pose.matrix()
        T[:3, 3] -= T[:3, :3] @ np.asarray(self.point)
        return T


Goal = JointGoal | NamedGoal | PoseGoal


@dataclass(frozen=True)
class Scene:
    """The world around the robot: obstacles, attached objects, and allowed contacts.

    ``allowed_pairs`` are (name, name) pairs that may touch (links or object names), e.g.
    from a MoveIt allowed_collision_matrix; order does not matter.
    ``padding`` [m] inflates robot links for robot-vs-world checks.
    """

    obstacles: tuple[Obstacle, ...] = ()
    attached: tuple[AttachedObject, ...] = ()
    allowed_pairs: frozenset[frozenset[str]] = frozenset()
    padding: float = 0.0
    name: str = "scene"

    def __post_init__(self) -> None:
        names = [o.name for o in self.obstacles] + [a.name for a in self.attached]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SceneError(f"object names must be unique; repeated: {', '.join(dup)}")
        if not np.isfinite(self.padding) or self.padding < 0:
            raise SceneError(f"padding must be >= 0 [m], got {self.padding!r}")

    def is_allowed(self, a: str, b: str) -> bool:
        return frozenset((a, b)) in self.allowed_pairs
