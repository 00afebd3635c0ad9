"""MoveIt frames resolved against the robot: the planning frame, ``world``, robot links.

:func:`manipplan.scene.moveit.planning_scene_from_dict` keeps every pose relative to a *root*
frame: ``""`` (the world) or a frame only the robot knows (a link, named by a
``header.frame_id`` or by a ``fixed_frame_transforms`` parent). Here, with the robot at its start
state, each root becomes a transform in Pinocchio's world frame, which is the URDF root link:

* the world (``""``, ``world``, the SRDF virtual joint's parent frame): the inverse of the
  virtual joint's transform (``robot_state.multi_dof_joint_state``; identity when fixed);
* a robot link (the root link, the planning frame, any other link): its pose at the start state.

Attached objects given in a frame other than their link's are re-expressed in the link's frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..errors import SceneError
from .model import AttachedObject, Obstacle, Pose, PoseGoal, Scene

WORLD_NAMES = frozenset({"", "world", "/world"})


def root_transform(
    robot, T_pin_world: np.ndarray, link_pose: Callable[[str], np.ndarray]  # noqa: ANN001
) -> Callable[[str, str], np.ndarray]:
    """``T(frame, where)``: the 4x4 pose of a root frame in Pinocchio's world frame, or a
    SceneError naming the key path ``where`` and the frames that may be used."""
    world = set(WORLD_NAMES)
    if robot.planning_frame != robot.root_link:
        world.add(robot.planning_frame)

    def T(frame: str, where: str) -> np.ndarray:
        name = frame.lstrip("/") if frame.lstrip("/") and not robot.model.existFrame(frame) else frame
        if name in world:
            return T_pin_world
        if robot.model.existFrame(name):
            return link_pose(name)
        import difflib

        close = difflib.get_close_matches(name, robot.link_names, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise SceneError(
            f"{where}: unknown frame {frame!r}.{hint} Expected the planning frame ({robot.planning_frame!r}), "
            f"'world', '', a link of robot {robot.name!r}, an object id or a child frame of an earlier "
            "fixed_frame_transforms entry"
        )

    return T


def resolve_frames(
    scene: Scene,
    anchors: dict[str, tuple[str, str]],
    T_of: Callable[[str, str], np.ndarray],
    T_pin_world: np.ndarray,
    link_pose: Callable[[str], np.ndarray],
) -> Scene:
    """The scene with every pose in Pinocchio's world frame (attached objects in their link's)."""
    identity = np.allclose(T_pin_world, np.eye(4))
    obstacles = []
    for o in scene.obstacles:
        if o.name in anchors:
            frame, where = anchors[o.name]
            T = T_of(frame, where) @ o.pose.matrix()
        elif not identity:
            T = T_pin_world @ o.pose.matrix()
        else:
            obstacles.append(o)
            continue
        obstacles.append(Obstacle(o.name, o.shape, Pose.from_matrix(T)))
    attached = []
    for a in scene.attached:
        if a.name in anchors:
            frame, where = anchors[a.name]
            T_link = link_pose(a.link)
            T = np.linalg.inv(T_link) @ T_of(frame, where) @ a.pose.matrix()
            attached.append(AttachedObject(a.name, a.link, a.shape, Pose.from_matrix(T), a.touch_links))
        else:
            attached.append(a)
    return replace(scene, obstacles=tuple(obstacles), attached=tuple(attached))


def resolve_pose_goal(
    goal: PoseGoal, frames: tuple[str, str], T_of: Callable[[str, str], np.ndarray], where: str
) -> PoseGoal:
    """A MoveIt pose goal (position in ``frames[0]``, orientation in ``frames[1]``) in
    Pinocchio's world frame."""
    pos_frame, ori_frame = frames
    Tp = T_of(pos_frame, f"{where}.position_constraints[0].header.frame_id")
    To = T_of(ori_frame, f"{where}.orientation_constraints[0].header.frame_id")
    p = Tp[:3, :3] @ np.asarray(goal.pose.position) + Tp[:3, 3]
    T = np.eye(4)
    T[:3, :3] = To[:3, :3] @ goal.pose.rotation
    T[:3, 3] = p
    pose = Pose.from_matrix(T)
    return replace(goal, pose=pose)
