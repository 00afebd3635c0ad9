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
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import SceneError
from .model import AttachedObject, JointGoal, Obstacle, Pose, PoseGoal, Scene
from .moveit_msgs import (
    _acm,
    _At,
    _attached_objects,
    _collision_objects,
    _joint_state,
    _list,
    _map,
    _name_parts,
    _num,
    _pose,
    _primitive,
    _str,
    _unwrap,
    _vec,
)
from .spec import compose_poses, format_key_path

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
        point=tuple(offset),  # type: ignore[arg-type]  # target_point_offset: in the link's frame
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
