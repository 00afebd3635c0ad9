"""The values the MoveIt readers produce: a parsed ``PlanningScene`` (:class:`MoveItScene`), a
parsed ``MotionPlanRequest`` (:class:`MoveItRequest`) and the two merged (:class:`MoveItProblem`).
Public through :mod:`manipplan.scene.moveit`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .model import AttachedObject, JointGoal, Pose, PoseGoal, Scene

WORLD_FRAMES = ("", "world", "/world")  # frame ids that name the world
DEFAULT_PLANNING_TIME = 5.0  # [s], MoveIt's default when allowed_planning_time is 0 or missing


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
        from .moveit import normalize_planner_id

        return normalize_planner_id(self.planner_id)
