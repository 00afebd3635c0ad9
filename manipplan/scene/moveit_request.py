"""``moveit_msgs/MotionPlanRequest`` (parsed YAML) → :class:`~manipplan.scene.moveit.MoveItRequest`:
the start state, the goal (``goal_constraints[0]``: joint constraints, or one position constraint
with at most one orientation constraint), the planning budget and the scaling factors. Public
through :mod:`manipplan.scene.moveit`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .model import AttachedObject, JointGoal, Pose, PoseGoal
from .moveit_msgs import (
    _At,
    _attached_objects,
    _joint_state,
    _list,
    _map,
    _num,
    _pose,
    _primitive,
    _str,
    _unwrap,
    _vec,
)
from .moveit_types import DEFAULT_PLANNING_TIME, WORLD_FRAMES, MoveItRequest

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


def motion_plan_request_from_dict(data: Any, source: str | Path | None = None) -> MoveItRequest:
    """Read a ``moveit_msgs/MotionPlanRequest`` (parsed YAML) into a :class:`MoveItRequest`."""
    src = Path(source) if source is not None else None
    msg, at = _unwrap(data, REQUEST_KEYS, "moveit_msgs/MotionPlanRequest", src)
    group = _str(at / "group_name", msg.get("group_name"), "a planning group name", required=True)
    start, attached, start_anchors = _start_state(at, msg)
    goal, tolerances, goal_frames, n_goal_sets = _goal(at, msg)
    t = msg.get("allowed_planning_time")
    time_limit = _time_limit(at, t)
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
        velocity_scaling=_scaling(at, msg, "max_velocity_scaling_factor"),
        acceleration_scaling=_scaling(at, msg, "max_acceleration_scaling_factor"),
        goal_tolerances=tolerances,
        n_goal_sets=n_goal_sets,
        start_attached=tuple(attached),
        source=src,
        goal_frames=goal_frames,
        start_anchors=start_anchors,
        attempts_given=attempts is not None,
        time_limit_given=bool(t),
    )


def _start_state(
    at: _At, msg: dict
) -> tuple[dict[str, float], list[AttachedObject], dict[str, tuple[str, str]]]:
    """The request's start state: joint values, attached objects, and the attached objects
    anchored to a frame other than their link."""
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
    return start, attached, start_anchors


def _goal(
    at: _At, msg: dict
) -> tuple[JointGoal | PoseGoal, dict[str, tuple[float, float]], tuple[str, str], int]:
    """The goal of ``goal_constraints[0]`` with its joint tolerances and (pose goals) the frames
    of its constraints, and how many goal sets the request gives."""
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
    if jcs:
        if c.get("position_constraints") or c.get("orientation_constraints"):
            raise (gat / 0).error("mixing joint and pose constraints in one goal is not supported")
        goal, tolerances = _joint_goal(gat / 0 / "joint_constraints", jcs)
        return goal, tolerances, ("", ""), len(goals)
    pose_goal, goal_frames = _pose_goal(gat / 0, c)
    return pose_goal, {}, goal_frames, len(goals)


def _joint_goal(at: _At, jcs: list) -> tuple[JointGoal, dict[str, tuple[float, float]]]:
    """Joint constraints → a joint goal and the (above, below) tolerances they give."""
    values: dict[str, float] = {}
    tolerances: dict[str, tuple[float, float]] = {}
    for i, jc in enumerate(jcs):
        jat = at / i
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
    return JointGoal(values), tolerances


def _time_limit(at: _At, t: Any) -> float:
    """``allowed_planning_time`` [s]; absent or 0: MoveIt's default."""
    time_limit = (
        DEFAULT_PLANNING_TIME if t is None else _num(at / "allowed_planning_time", t, "a time [s]")
    )
    if time_limit < 0:
        raise (at / "allowed_planning_time").error("expected a time >= 0 [s]", t)
    return time_limit or DEFAULT_PLANNING_TIME


def _scaling(at: _At, msg: dict, key: str) -> float:
    """A ``max_*_scaling_factor`` in [0, 1]; absent or 0: 1."""
    v = msg.get(key)
    x = 0.0 if v is None else _num(at / key, v, "a scaling factor in [0, 1]")
    if not 0 <= x <= 1:
        raise (at / key).error(
            "expected a scaling factor in [0, 1] (0 means the default, 1)", v
        )
    return x or 1.0


def _pose_goal(at: _At, c: dict) -> tuple[PoseGoal, tuple[str, str]]:
    """One position constraint (its region's centre and radius) with at most one orientation
    constraint on the same link → a pose goal, and the header frames of both constraints
    (the world: ``""``)."""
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
    link, frame, offset, center, pos_tol = _position_constraint(at / "position_constraints" / 0, pcs[0])
    ofr = frame
    quat: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
    ori_tol = math.pi  # no orientation constraint: any orientation
    if ocs:
        ofr, quat, ori_tol = _orientation_constraint(at / "orientation_constraints" / 0, ocs[0], link)
    goal = PoseGoal(
        pose=Pose(center.position, quat),  # type: ignore[arg-type]
        frame=link or None,
        position_tolerance=max(pos_tol, 1e-9),
        orientation_tolerance=max(ori_tol, 1e-9),
        point=tuple(offset),  # type: ignore[arg-type]  # target_point_offset: in the link's frame
    )
    return goal, (frame if frame not in WORLD_FRAMES else "", ofr if ofr not in WORLD_FRAMES else "")


def _position_constraint(pat: _At, v: Any) -> tuple[str, str, tuple[float, ...], Pose, float]:
    """A PositionConstraint: (link, header frame, target point offset, region centre, position
    tolerance [m]: the region's inner radius)."""
    pc = _map(pat, v, "a PositionConstraint")
    link = _str(pat / "link_name", pc.get("link_name"), "a link name")
    frame = _str(
        pat / "header" / "frame_id",
        _map(pat / "header", pc.get("header"), "a header").get("frame_id"),
        "a frame id",
    )
    frame = frame.strip()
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
    return link, frame, offset, center, pos_tol


def _orientation_constraint(oat: _At, v: Any, link: str) -> tuple[str, tuple[float, ...], float]:
    """An OrientationConstraint on ``link``: (header frame, quaternion xyzw, tolerance [rad]: the
    smallest of its three axis tolerances)."""
    oc = _map(oat, v, "an OrientationConstraint")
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
    return ofr, quat, min(tols)
