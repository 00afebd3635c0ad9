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

The readers live beside this module, one message each: :mod:`~manipplan.scene.moveit_scene`
(``PlanningScene``), :mod:`~manipplan.scene.moveit_request` (``MotionPlanRequest``), on the
message field helpers of :mod:`~manipplan.scene.moveit_msgs`; their values are in
:mod:`~manipplan.scene.moveit_types`. This module merges a scene and a request and maps
``planner_id`` to a planner; every name stays importable from here.
"""

from __future__ import annotations

import logging

from ..errors import SceneError
from .model import AttachedObject, JointGoal, Obstacle, Pose, PoseGoal, Scene  # noqa: F401  (importable here, as before)
from .moveit_request import REQUEST_KEYS, motion_plan_request_from_dict  # noqa: F401  (re-exported)
from .moveit_scene import SCENE_KEYS, planning_scene_from_dict  # noqa: F401  (re-exported)
from .moveit_types import DEFAULT_PLANNING_TIME, MoveItProblem, MoveItRequest, MoveItScene  # noqa: F401
from .moveit_types import WORLD_FRAMES as _WORLD_FRAMES  # noqa: F401  (its old name here)
from .spec import compose_poses, format_key_path  # noqa: F401  (importable here, as before)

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
