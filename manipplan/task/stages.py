"""The stages of a task and the validated task (:class:`TaskSpec`): what a task file means once
its schema (:mod:`manipplan.task.schema`) has read it. Plain frozen values; public through
:mod:`manipplan.task.spec`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import SceneError
from ..scene.keypath import key_path_error
from ..scene.model import JointGoal, NamedGoal, Pose

if TYPE_CHECKING:
    from ..scene.spec import JointListGoal, SceneSpec

STAGE_TYPES: tuple[str, ...] = ("move", "lin", "attach", "detach", "gripper")
#: default largest distance [m] of the timed tool position from a lin stage's line (issue 17: 1 mm)
LINE_TOLERANCE = 1e-3
#: default tolerances of task pose goals (tighter than a scene's: a placed object must land within 1 mm)
POSITION_TOLERANCE = 1e-4  # [m]
ORIENTATION_TOLERANCE = 1e-3  # [rad]


# --------------------------------------------------------------------------------------------
# The public result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ToolTarget:
    """A pose of the robot frame ``frame`` (None: the task's tool) in the world, or, with
    ``relative_to``, in the frame of that object as it is at that point of the task
    (``T_object_frame``, e.g. a grasp pose ``T_object_grasp``)."""

    pose: Pose
    frame: str | None = None
    relative_to: str | None = None
    position_tolerance: float = POSITION_TOLERANCE
    orientation_tolerance: float = ORIENTATION_TOLERANCE


@dataclass(frozen=True)
class PlaceTarget:
    """A world pose for an attached ``object`` (None: the one object in hand), or a pose in the
    frame of the object ``relative_to`` as it is at that point: the link ``object`` is attached to
    is moved so that the object lands there."""

    pose: Pose
    object: str | None = None
    position_tolerance: float = POSITION_TOLERANCE
    orientation_tolerance: float = ORIENTATION_TOLERANCE
    relative_to: str | None = None  # the pose is in this object's frame (as it is then), e.g. a tray


@dataclass(frozen=True)
class MoveStage:
    """Plan a collision-free motion to a joint / named goal or a tool / place pose (IK goal set)."""

    name: str
    goal: JointGoal | NamedGoal | JointListGoal | ToolTarget | PlaceTarget
    planner: dict[str, Any] = field(default_factory=dict)  # PlannerSettings fields for this stage
    allow: tuple[tuple[str, str], ...] = ()  # pairs allowed to touch during this stage
    limits: dict[str, float] = field(default_factory=dict)  # velocity/acceleration_scaling for this stage
    kind: str = "move"


@dataclass(frozen=True)
class LinStage:
    """The tool on a straight line: ``by`` [m] (in the tool's axes, or the world's with
    ``axes == "world"``) from where it is, or to an absolute tool / place ``target``."""

    name: str
    by: tuple[float, float, float] | None = None
    axes: str = "tool"
    target: ToolTarget | PlaceTarget | None = None
    allow: tuple[tuple[str, str], ...] = ()
    limits: dict[str, float] = field(default_factory=dict)  # velocity/acceleration_scaling for this stage
    line_tolerance: float = LINE_TOLERANCE  # [m] the timed tool position's largest distance from the line
    kind: str = "lin"


@dataclass(frozen=True)
class Payload:
    """Mass properties of an attached object: ``mass`` [kg], ``center_of_mass`` [m] in the object's
    frame, ``inertia`` [kg m²] about the centre of mass in the object's axes as (ixx, iyy, izz, ixy,
    ixz, iyz) (zero: a point mass)."""

    mass: float
    center_of_mass: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class AttachStage:
    """``object`` (a world obstacle) becomes part of the robot, rigidly on ``link`` (None: the
    tool's link) where it is now; ``touch_links`` (and ``link``) may touch it."""

    name: str
    object: str
    link: str | None = None
    touch_links: tuple[str, ...] = ()
    payload: Payload | None = None  # mass properties for the carrying stages' dynamics (None: not modelled)
    kind: str = "attach"


@dataclass(frozen=True)
class DetachStage:
    """``object`` leaves the robot and stays in the world where it is now."""

    name: str
    object: str
    kind: str = "detach"


@dataclass(frozen=True)
class GripperStage:
    """Set held (not planned) joints, e.g. the fingers, over ``duration`` [s] with the arm at rest."""

    name: str
    joints: dict[str, float]
    duration: float = 0.5
    allow: tuple[tuple[str, str], ...] = ()
    kind: str = "gripper"


Stage = MoveStage | LinStage | AttachStage | DetachStage | GripperStage


@dataclass(frozen=True)
class TaskSpec:
    """A validated task file: the scene (robot, start, world, planner, limits; its ``goal`` is
    the start and unused) and the stages in order."""

    source: Path | None
    name: str
    description: str
    scene: SceneSpec
    stages: tuple[Stage, ...]
    tool: str | None = None

    def error(self, key: str, message: str, got: Any = None, *, expected: str | None = None) -> SceneError:
        """A :class:`SceneError` naming this task's file and ``key`` (e.g. ``"stages[2].link"``)."""
        from ..scene.keypath import MISSING

        return key_path_error(self.source, key, message, MISSING if got is None else got, expected=expected)
