"""``moveit_msgs/PlanningScene`` (parsed YAML) → :class:`~manipplan.scene.moveit.MoveItScene`:
the fixed frames, the world's collision objects, the robot state (joints, attached objects, the
base transform) and the allowed-collision matrix. Public through :mod:`manipplan.scene.moveit`."""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..errors import SceneError
from .model import AttachedObject, Obstacle, Pose, Scene
from .moveit_msgs import (
    _acm,
    _At,
    _attached_objects,
    _collision_objects,
    _joint_state,
    _list,
    _map,
    _name_parts,
    _pose,
    _str,
    _unwrap,
)
from .moveit_types import WORLD_FRAMES, MoveItScene
from .spec import compose_poses, format_key_path

log = logging.getLogger("manipplan.scene.moveit")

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
    frames = _fixed_frames(at, msg, world_frames)
    obstacles, parts, anchors = _world_objects(at, msg, frames)
    joints, attached, base_pose = _robot_state(at, msg, parts, anchors)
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


def _fixed_frames(at: _At, msg: dict, world_frames: Iterable[str]) -> dict[str, tuple[str, Pose]]:
    """Frame id → (root frame, T_root_frame): the world's names, ``world_frames`` and the
    message's ``fixed_frame_transforms`` (a root that is not the world is a robot frame, resolved
    later with the robot state)."""
    frames: dict[str, tuple[str, Pose]] = {f: ("", Pose()) for f in (*WORLD_FRAMES, *world_frames)}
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
        if child in WORLD_FRAMES and not root:
            continue  # the world relative to the world (MotionBenchMaker writes "" -> world, identity)
        # (a transform from a robot frame to "world" says where the world is: objects given in
        # "world" then hang from that robot frame)
        frames[child] = (root, compose_poses(T_root_parent, T))
    return frames


def _world_objects(
    at: _At, msg: dict, frames: dict[str, tuple[str, Pose]]
) -> tuple[list[Obstacle], dict[str, tuple[str, ...]], dict[str, tuple[str, str]]]:
    """The world's collision objects as obstacles (one per shape, ``<id>/<k>``), the obstacle
    names of each object id, and the obstacles anchored to a robot frame."""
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
    return obstacles, parts, anchors


def _robot_state(
    at: _At, msg: dict, parts: dict[str, tuple[str, ...]], anchors: dict[str, tuple[str, str]]
) -> tuple[dict[str, float], list[AttachedObject], Pose]:
    """The scene's robot state: joint values, attached objects (added to ``parts`` and
    ``anchors``) and the base transform (the first multi-DOF joint transform, else identity)."""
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
    return joints, attached, base_pose
