"""Planning scenes: the value types, the ``scene.yaml`` schema, and MoveIt message import.

``import manipplan.scene`` stays light (numpy, pydantic, pyyaml; no pinocchio or trimesh).
"""

from __future__ import annotations

from .load import (
    load_moveit,
    load_moveit_request,
    load_moveit_scene,
    load_scene,
    parse_scene,
    read_yaml,
)
from .model import (
    AttachedObject,
    Goal,
    JointGoal,
    NamedGoal,
    Obstacle,
    Pose,
    PoseGoal,
    Scene,
    Shape,
)
from .moveit import (
    MoveItProblem,
    MoveItRequest,
    MoveItScene,
    motion_plan_request_from_dict,
    moveit_problem,
    normalize_planner_id,
    planning_scene_from_dict,
)
from .spec import (
    JointListGoal,
    LimitSettings,
    PlannerSettings,
    RobotRef,
    SceneSpec,
    SpecGoal,
    compose_poses,
    joint_values_from_list,
    key_path_error,
    rpy_to_quat_xyzw,
)

__all__ = [
    "AttachedObject",
    "Goal",
    "JointGoal",
    "JointListGoal",
    "LimitSettings",
    "MoveItProblem",
    "MoveItRequest",
    "MoveItScene",
    "NamedGoal",
    "Obstacle",
    "PlannerSettings",
    "Pose",
    "PoseGoal",
    "RobotRef",
    "Scene",
    "SceneSpec",
    "Shape",
    "SpecGoal",
    "compose_poses",
    "joint_values_from_list",
    "key_path_error",
    "load_moveit",
    "load_moveit_request",
    "load_moveit_scene",
    "load_scene",
    "motion_plan_request_from_dict",
    "moveit_problem",
    "normalize_planner_id",
    "parse_scene",
    "planning_scene_from_dict",
    "read_yaml",
    "rpy_to_quat_xyzw",
]
