"""Robots that are not in the registry, read with MoveIt's semantics (issue 13).

Small URDF/SRDF pairs written here: a dual-arm robot planning both arms as one group made of two
subgroups, an arm on a prismatic torso, an arm with a gripper of fixed and mimic joints, and a
robot whose root link is not ``world``. For each: it loads from its URDF path (SRDF found beside
it), plans a joint goal and a pose goal from MoveIt messages, the path is collision-free under
python-fcl and within limits, and the non-group joints stay where the start state put them
(forward kinematics of a held link matches an independent Pinocchio computation).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manipplan.collision import make_checker
from manipplan.planning import solve
from manipplan.resolve import problem_from_moveit
from manipplan.robot import Robot
from manipplan.scene.moveit import (
    motion_plan_request_from_dict,
    moveit_problem,
    planning_scene_from_dict,
)

# ------------------------------------------------------------------ URDF writing


def _link(name: str, size=(0.05, 0.05, 0.2), z=0.1) -> str:
    sx, sy, sz = size
    return (f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
            f'ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 {z}"/><geometry>'
            f'<box size="{sx} {sy} {sz}"/></geometry></collision></link>')


def _joint(name, kind, parent, child, xyz="0 0 0.2", axis="0 1 0", lo=-2.5, hi=2.5, mimic=None) -> str:
    lim = "" if kind in ("fixed", "continuous") else f'<limit lower="{lo}" upper="{hi}" effort="50" velocity="2"/>'
    if kind == "continuous":
        lim = '<limit effort="50" velocity="2"/>'
    mim = f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]}" offset="{mimic[2]}"/>' if mimic else ""
    ax = "" if kind == "fixed" else f'<axis xyz="{axis}"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/>{ax}{lim}{mim}</joint>')


def _arm(prefix: str, parent: str, xyz: str) -> list[str]:
    """A 4-joint arm: yaw, pitch, pitch, continuous wrist roll; tip link <prefix>tip."""
    return [
        _link(f"{prefix}l1"), _joint(f"{prefix}j1", "revolute", parent, f"{prefix}l1", xyz=xyz, axis="0 0 1"),
        _link(f"{prefix}l2"), _joint(f"{prefix}j2", "revolute", f"{prefix}l1", f"{prefix}l2", xyz="0 0 0.2"),
        _link(f"{prefix}l3"), _joint(f"{prefix}j3", "revolute", f"{prefix}l2", f"{prefix}l3", xyz="0 0 0.2"),
        _link(f"{prefix}l4", size=(0.04, 0.04, 0.06), z=0.03),
        _joint(f"{prefix}j4", "continuous", f"{prefix}l3", f"{prefix}l4", xyz="0 0 0.2", axis="0 0 1"),
        f'<link name="{prefix}tip"/>', _joint(f"{prefix}tip_joint", "fixed", f"{prefix}l4", f"{prefix}tip",
                                                xyz="0 0 0.08"),
    ]


def _write(tmp: Path, name: str, parts: list[str], srdf: str) -> Path:
    urdf = tmp / f"{name}.urdf"
    urdf.write_text(f'<?xml version="1.0"?><robot name="{name}">' + "".join(parts) + "</robot>")
    (tmp / f"{name}.srdf").write_text(f'<?xml version="1.0"?><robot name="{name}">{srdf}</robot>')
    return urdf


def dual_arm(tmp: Path) -> Path:
    parts = [_link("base_link", size=(0.3, 0.5, 0.1), z=0.05), _link("head", size=(0.1, 0.1, 0.1), z=0.05),
             _joint("head_pan", "revolute", "base_link", "head", xyz="0 0 0.3", axis="0 0 1", lo=-1.5, hi=1.5),
             *_arm("l_", "base_link", "0 0.3 0.1"), *_arm("r_", "base_link", "0 -0.3 0.1")]
    srdf = ('<group name="left_arm"><chain base_link="base_link" tip_link="l_tip"/></group>'
            '<group name="right_arm"><chain base_link="base_link" tip_link="r_tip"/></group>'
            '<group name="both_arms"><group name="left_arm"/><group name="right_arm"/></group>'
            '<group_state name="home" group="both_arms">'
            + "".join(f'<joint name="{s}j{i}" value="0.3"/>' for s in ("l_", "r_") for i in range(1, 5))
            + "</group_state>"
            '<disable_collisions link1="base_link" link2="head" reason="Adjacent"/>')
    return _write(tmp, "dual", parts, srdf)


def torso_arm(tmp: Path) -> Path:
    parts = [_link("base_link", size=(0.4, 0.4, 0.1), z=0.05), _link("torso", size=(0.15, 0.15, 0.3), z=0.15),
             _joint("torso_lift", "prismatic", "base_link", "torso", xyz="0 0 0.1", axis="0 0 1", lo=0.0, hi=0.35),
             _link("head", size=(0.1, 0.1, 0.1), z=0.05),
             _joint("head_tilt", "revolute", "torso", "head", xyz="0 0 0.35", lo=-1.0, hi=1.0),
             *_arm("", "torso", "0.2 0 0.25")]
    srdf = ('<virtual_joint name="odom" type="planar" parent_frame="odom" child_link="base_link"/>'
            '<group name="arm_torso"><chain base_link="base_link" tip_link="tip"/></group>')
    return _write(tmp, "torso", parts, srdf)


def gripper_arm(tmp: Path) -> Path:
    parts = [_link("base_link", size=(0.2, 0.2, 0.1), z=0.05), *_arm("", "base_link", "0 0 0.1"),
             _link("palm", size=(0.06, 0.12, 0.02), z=0.01),
             _joint("palm_joint", "fixed", "l4", "palm", xyz="0 0 0.06"),
             _link("finger_l", size=(0.01, 0.01, 0.04), z=0.02), _link("finger_r", size=(0.01, 0.01, 0.04), z=0.02),
             _joint("finger_l_joint", "prismatic", "palm", "finger_l", xyz="0 0.02 0.02", axis="0 1 0", lo=0, hi=0.04),
             _joint("finger_r_joint", "prismatic", "palm", "finger_r", xyz="0 -0.02 0.02", axis="0 -1 0", lo=0,
                    hi=0.04, mimic=("finger_l_joint", 1.0, 0.0))]
    srdf = ('<group name="arm"><chain base_link="base_link" tip_link="tip"/></group>'
            '<group name="hand"><joint name="finger_l_joint"/><joint name="finger_r_joint"/></group>'
            '<end_effector name="ee" parent_link="tip" group="hand" parent_group="arm"/>'
            '<disable_collisions link1="l4" link2="finger_l" reason="Adjacent"/>'
            '<disable_collisions link1="l4" link2="finger_r" reason="Adjacent"/>'
            '<disable_collisions link1="l4" link2="palm" reason="Adjacent"/>')
    return _write(tmp, "gripper", parts, srdf)


def pedestal_arm(tmp: Path) -> Path:
    """Root link 'pedestal' (not 'world'), the arm 0.5 m up and rotated; no virtual joint."""
    parts = [_link("pedestal", size=(0.2, 0.2, 0.5), z=0.25), _link("mount", size=(0.1, 0.1, 0.02), z=0.01),
             '<joint name="mount_joint" type="fixed"><parent link="pedestal"/><child link="mount"/>'
             '<origin xyz="0 0 0.5" rpy="0 0 0.5"/></joint>', *_arm("", "mount", "0 0 0.02")]
    srdf = '<group name="manipulator"><chain base_link="mount" tip_link="tip"/></group>'
    return _write(tmp, "pedestal", parts, srdf)


# ------------------------------------------------------------------ MoveIt messages


def _request(group: str, start: dict[str, float], goal: dict) -> dict:
    return {"group_name": group, "planner_id": "RRTConnectkConfigDefault", "allowed_planning_time": 3.0,
            "num_planning_attempts": 1, "max_velocity_scaling_factor": 0,
            "start_state": {"joint_state": {"name": list(start), "position": list(start.values())}},
            "goal_constraints": [goal]}


def _joint_goal(values: dict[str, float]) -> dict:
    return {"joint_constraints": [{"joint_name": k, "position": v, "tolerance_above": 1e-4,
                                   "tolerance_below": 1e-4, "weight": 1.0} for k, v in values.items()]}


def _pose_goal(link: str, T: np.ndarray, frame: str = "") -> dict:
    q = pin.Quaternion(T[:3, :3])
    return {"position_constraints": [{
        "header": {"frame_id": frame}, "link_name": link,
        "constraint_region": {"primitives": [{"type": "sphere", "dimensions": [0.002]}],
                              "primitive_poses": [{"position": list(T[:3, 3]), "orientation": [0, 0, 0, 1]}]}}],
        "orientation_constraints": [{
            "header": {"frame_id": frame}, "link_name": link, "orientation": [q.x, q.y, q.z, q.w],
            "absolute_x_axis_tolerance": 0.02, "absolute_y_axis_tolerance": 0.02, "absolute_z_axis_tolerance": 0.02}]}


def _scene(objects: list[dict], transforms: list[dict] = (), joint_state: dict | None = None) -> dict:
    msg: dict = {"world": {"collision_objects": objects}, "fixed_frame_transforms": list(transforms)}
    if joint_state:
        msg["robot_state"] = {"joint_state": {"name": list(joint_state), "position": list(joint_state.values())}}
    return msg


def _box(oid: str, frame: str, xyz, size=(0.1, 0.1, 0.1)) -> dict:
    return {"id": oid, "header": {"frame_id": frame}, "primitives": [{"type": "box", "dimensions": list(size)}],
            "primitive_poses": [{"position": list(xyz), "orientation": [0, 0, 0, 1]}]}


def _plan(robot: Robot, scene: dict, request: dict):  # noqa: ANN202
    mp = moveit_problem(planning_scene_from_dict(scene), motion_plan_request_from_dict(request))
    prob = problem_from_moveit(mp, robot, seed=3)
    assert prob.issue is None, prob.evidence
    res = solve(prob)
    assert res.solved, res.message
    return prob, res


def _independent_checks(prob, path: np.ndarray, held: dict[str, float], held_link: str) -> None:  # noqa: ANN001
    """fcl at <= 0.01 rad, limits, and a held link where the held joints put it (own Pinocchio FK)."""
    r = prob.robot
    fcl = make_checker(r, prob.scene, "fcl")
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = r.distance(a, b)
        n = max(2, int(math.ceil(np.max(np.abs(d)) / 0.01)) + 1)
        for s in np.linspace(0.0, 1.0, n):
            q = a + s * d
            assert fcl.is_valid(q), fcl.explain(q)
    assert all(r.within_limits(q, tol=1e-6) for q in path)
    m = r.model
    data = m.createData()
    fid = m.getFrameId(held_link)
    for q in path[:: max(1, len(path) // 5)]:
        qp = pin.neutral(m)
        for j, v in zip(r.joint_names, q, strict=True):
            jm = m.joints[m.getJointId(j)]
            if jm.nq == 2:
                qp[jm.idx_q:jm.idx_q + 2] = (math.cos(v), math.sin(v))
            else:
                qp[jm.idx_q] = v
        for j, v in held.items():
            qp[m.joints[m.getJointId(j)].idx_q] = v
        for f, (lead, mult, off) in r.mimic.items():
            qp[m.joints[m.getJointId(f)].idx_q] = mult * qp[m.joints[m.getJointId(lead)].idx_q] + off
        pin.framesForwardKinematics(m, data, qp)
        assert np.allclose(r.fk(q, held_link), data.oMf[fid].homogeneous, atol=1e-9)


# ------------------------------------------------------------------ the robots


def test_dual_arm_two_subgroup_group(tmp_path: Path) -> None:
    r = Robot.load(dual_arm(tmp_path))
    assert r.srdf is not None and set(r.groups) == {"left_arm", "right_arm", "both_arms"}
    start = {**{f"{s}j{i}": 0.2 for s in ("l_", "r_") for i in range(1, 5)}, "head_pan": 0.7,
             "l_tip_joint": 0.0}
    goal = {**{f"l_j{i}": -0.4 for i in range(1, 5)}, **{f"r_j{i}": 0.5 for i in range(1, 5)}}
    scene = _scene([_box("block", "world", (0.5, 0.0, 0.4))])
    prob, res = _plan(r, scene, _request("both_arms", start, _joint_goal(goal)))
    pr = prob.robot
    assert pr.dof == 8 and set(pr.joint_names) == set(goal) and pr.fixed_values["head_pan"] == 0.7
    assert pr.tip_frames[:2] == ["l_tip", "r_tip"]
    assert set(pr.manipulability_per_tip(prob.q_start)) == {"l_tip", "r_tip"}
    np.testing.assert_allclose(res.path[-1], [goal[j] for j in pr.joint_names], atol=1e-6)
    _independent_checks(prob, res.path, {"head_pan": 0.7}, "head")
    # pose goal for the right tip (MoveIt's link_name), the left arm free
    q_goal = np.array([goal[j] for j in pr.joint_names])
    T = pr.fk(q_goal, "r_tip")
    prob, res = _plan(r, scene, _request("both_arms", start, _pose_goal("r_tip", T)))
    T_end = prob.robot.fk(res.path[-1], "r_tip")
    assert np.linalg.norm(T_end[:3, 3] - T[:3, 3]) <= 0.002 + 1e-6
    _independent_checks(prob, res.path, {"head_pan": 0.7}, "head")


def test_arm_on_prismatic_torso_and_base_link_frames(tmp_path: Path) -> None:
    r = Robot.load(torso_arm(tmp_path))
    assert r.planning_frame == "odom" and r.root_link == "base_link"
    start = {"torso_lift": 0.1, "j1": 0.0, "j2": 0.3, "j3": 0.3, "j4": 0.0, "head_tilt": 0.6}
    goal = {"torso_lift": 0.3, "j1": 1.2, "j2": -0.5, "j3": 0.8, "j4": 3.0}
    # a frame hung from the root link (MoveIt's planning frame) and an object in it
    tf = [{"header": {"frame_id": "base_link"}, "child_frame_id": "shelf",
           "transform": {"translation": [0.75, 0.0, 0.2], "rotation": [0, 0, 0, 1]}}]
    scene = _scene([_box("shelf_board", "shelf", (0.0, 0.0, 0.3), size=(0.2, 0.4, 0.02))], tf)
    prob, res = _plan(r, scene, _request("arm_torso", start, _joint_goal(goal)))
    pr = prob.robot
    assert pr.joint_names[0] == "torso_lift" and pr.joints[0].kind == "prismatic"
    assert pr.joints[-1].kind == "continuous" and pr.fixed_values["head_tilt"] == 0.6
    (o,) = prob.scene.obstacles
    assert o.pose.position == pytest.approx((0.75, 0.0, 0.5))
    _independent_checks(prob, res.path, {"head_tilt": 0.6}, "head")
    q_goal = np.array([goal[j] for j in pr.joint_names])
    prob, res = _plan(r, scene, _request("arm_torso", start, _pose_goal("tip", pr.fk(q_goal), "base_link")))
    assert np.linalg.norm(prob.robot.fk(res.path[-1])[:3, 3] - pr.fk(q_goal)[:3, 3]) <= 0.002 + 1e-6
    _independent_checks(prob, res.path, {"head_tilt": 0.6}, "head")


def test_gripper_fixed_and_mimic_joints(tmp_path: Path) -> None:
    r = Robot.load(gripper_arm(tmp_path))
    assert r.mimic == {"finger_r_joint": ("finger_l_joint", 1.0, 0.0)}
    start = {"j1": 0.0, "j2": 0.4, "j3": 0.4, "j4": 0.0, "finger_l_joint": 0.03, "finger_r_joint": 0.03,
             "palm_joint": 0.5}  # a value for a fixed joint: ignored, with a note
    goal = {"j1": 1.5, "j2": -0.6, "j3": 1.0, "j4": -2.0}
    scene = _scene([_box("post", "", (0.35, 0.0, 0.3), size=(0.05, 0.05, 0.6))])
    prob, res = _plan(r, scene, _request("arm", start, _joint_goal(goal)))
    pr = prob.robot
    assert pr.tip_frame == "tip"  # the end effector's parent link of group arm
    assert pr.fixed_values == {"finger_l_joint": 0.03}
    assert any("palm_joint" in n and "fixed" in n for n in prob.notes)
    m = pr.model
    qp = pr.to_pin(prob.q_start)
    assert qp[m.joints[m.getJointId("finger_r_joint")].idx_q] == pytest.approx(0.03)
    _independent_checks(prob, res.path, {"finger_l_joint": 0.03}, "finger_r")
    q_goal = np.array([goal[j] for j in pr.joint_names])
    prob, res = _plan(r, scene, _request("arm", start, _pose_goal("tip", pr.fk(q_goal))))
    _independent_checks(prob, res.path, {"finger_l_joint": 0.03}, "finger_r")
    # a name in no part of the URDF is an error naming it
    from manipplan.errors import SceneError

    bad = {**start, "elbow_joint": 0.0}
    with pytest.raises(SceneError, match="'elbow_joint'"):
        _plan(r, scene, _request("arm", bad, _joint_goal(goal)))


def test_root_link_not_world_and_objects_on_links(tmp_path: Path) -> None:
    r = Robot.load(pedestal_arm(tmp_path))
    assert r.root_link == "pedestal" and r.planning_frame == "pedestal"
    start = {"j1": 0.0, "j2": 0.3, "j3": 0.3, "j4": 0.0}
    goal = {"j1": 2.0, "j2": -0.4, "j3": 0.9, "j4": 1.0}
    # the same box in the planning frame and in the (rotated) mount link's frame
    T_mount = r.fk(np.array(list(start.values())), "mount")
    p_in_mount = np.linalg.inv(T_mount) @ np.array([0.4, 0.3, 0.9, 1.0])
    scene = _scene([_box("a", "pedestal", (0.4, 0.3, 0.9)), _box("b", "mount", p_in_mount[:3])])
    prob, res = _plan(r, scene, _request("manipulator", start, _joint_goal(goal)))
    a, b = prob.scene.obstacles
    assert np.allclose(a.pose.position, b.pose.position, atol=1e-9)
    _independent_checks(prob, res.path, {}, "mount")
    q_goal = np.array([goal[j] for j in prob.robot.joint_names])
    prob, res = _plan(r, scene, _request("manipulator", start, _pose_goal("tip", r.fk(q_goal), "world")))
    _independent_checks(prob, res.path, {}, "mount")


def test_joint_goal_beyond_bounds_clamped_with_a_note(tmp_path: Path) -> None:
    r = Robot.load(pedestal_arm(tmp_path))
    start = {"j1": 0.0, "j2": 0.3, "j3": 0.3, "j4": 0.0}
    goal = {"j1": 2.5 + 3e-6, "j2": -0.4, "j3": 0.9, "j4": 1.0}
    mp = moveit_problem(planning_scene_from_dict(_scene([])),
                        motion_plan_request_from_dict(_request("manipulator", start, _joint_goal(goal))))
    prob = problem_from_moveit(mp, r)
    assert prob.issue is None and prob.q_goals[0][0] == 2.5
    assert any("'j1'" in n and "beyond its upper bound" in n for n in prob.notes)
    assert prob.settings.name == "RRTConnect" and prob.settings.time_limit == 3.0


def test_scene_file_start_names_any_joint(tmp_path: Path) -> None:
    """A scene.yaml start may name held, fixed and mimic joints too (MoveIt robot-state
    semantics); an unknown name is an error naming the key; the goal stays strict."""
    from manipplan.errors import SceneError
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    urdf = gripper_arm(tmp_path)
    sc = tmp_path / "s.yaml"
    start = "{j1: 0.0, j2: 0.4, j3: 0.4, j4: 0.0, finger_l_joint: 0.02, finger_r_joint: 0.02, palm_joint: 0.0}"
    sc.write_text(f"robot: {{urdf: {urdf}, group: arm}}\nstart: {start}\ngoal: [1.0, -0.5, 0.9, 1.0]\n"
                  "planner: {name: RRTConnect, time_limit: 2.0, seed: 0}\n")
    prob = problem_from_spec(load_scene(sc))
    assert prob.issue is None and prob.robot.fixed_values == {"finger_l_joint": 0.02}
    res = solve(prob)
    assert res.solved
    _independent_checks(prob, res.path, {"finger_l_joint": 0.02}, "finger_r")
    sc.write_text(sc.read_text().replace("palm_joint: 0.0", "wrist_joint: 0.0"))
    with pytest.raises(SceneError, match=r"start\.wrist_joint.*'wrist_joint'"):
        problem_from_spec(load_scene(sc))


def test_mimic_joint_following_a_planned_joint(tmp_path: Path) -> None:
    """A mimic joint whose leader is planned moves with it: FK, the Jacobian column and the
    collision checkers (the compiled broadphase declines such a robot; coal checks it)."""
    parts = [_link("base_link", size=(0.2, 0.2, 0.1), z=0.05), *_arm("", "base_link", "0 0 0.1"),
             _link("twin", size=(0.04, 0.04, 0.1), z=0.05),
             _joint("twin_joint", "revolute", "l1", "twin", xyz="0.1 0 0.1", lo=-3, hi=3, mimic=("j2", -1.0, 0.2))]
    urdf = _write(tmp_path, "twin", parts, '<group name="arm"><chain base_link="base_link" tip_link="tip"/></group>')
    r = Robot.load(urdf, group="arm")
    assert r.mimic_of_group == ["twin_joint"] and "twin_joint" not in r.joint_names
    m = r.model
    q = np.array([0.1, 0.5, -0.3, 0.2])
    assert r.to_pin(q)[m.joints[m.getJointId("twin_joint")].idx_q] == pytest.approx(-0.5 + 0.2)
    # Jacobian of the twin link by finite differences of FK through to_pin
    J = r.jacobian(q, "twin")
    eps = 1e-6
    dq = np.zeros(4)
    dq[1] = eps
    dp = (r.fk(q + dq, "twin")[:3, 3] - r.fk(q - dq, "twin")[:3, 3]) / (2 * eps)
    np.testing.assert_allclose(J[:3, 1], dp, atol=1e-6)
    c = make_checker(r, planning_scene_from_dict(_scene([])).scene)
    f = make_checker(r, planning_scene_from_dict(_scene([])).scene, "fcl")
    Q = r.random_q(np.random.default_rng(1), 200)
    assert [c.is_valid(x) for x in Q] == [f.is_valid(x) for x in Q]
    # IK of the twin link: its Jacobian has the mimic's column added to its leader's
    from manipplan.ik import IKOptions, _Solver, solve_ik

    T = r.fk(q, "twin")
    res = solve_ik(r, T, frame="twin", q_seed=q + np.array([0.2, -0.3, 0.0, 0.0]))
    assert res.success and np.allclose(r.fk(res.q, "twin")[:3, 3], T[:3, 3], atol=2e-4)
    s = _Solver(r, "twin", IKOptions())
    e, *_rest, iMd = s.errors(q, pin.SE3(T))
    assert np.allclose(e, 0.0, atol=1e-9)
    # CHOMP's control points need the compiled FK, which holds non-group joints fixed: refused
    # with the reason, never planned with a wrong Jacobian
    from manipplan.errors import PlanningError
    from manipplan.planning.control_points import control_points
    from manipplan.planning.problem import PlannerSettings, build_problem

    prob = build_problem(r, planning_scene_from_dict(_scene([])).scene, q, np.zeros(4),
                         PlannerSettings(name="CHOMP"))
    with pytest.raises(PlanningError, match="mimic joints twin_joint follow planned joints"):
        control_points(prob)


def test_report_gives_manipulability_per_tip(tmp_path: Path) -> None:
    from manipplan.pipeline import PipelineOptions, run
    from manipplan.report import build_report

    r = Robot.load(dual_arm(tmp_path))
    start = {f"{s}j{i}": 0.2 for s in ("l_", "r_") for i in range(1, 5)}
    goal = {**{f"l_j{i}": -0.4 for i in range(1, 5)}, **{f"r_j{i}": 0.5 for i in range(1, 5)}}
    mp = moveit_problem(planning_scene_from_dict(_scene([])),
                        motion_plan_request_from_dict(_request("both_arms", start, _joint_goal(goal))))
    out = run(problem_from_moveit(mp, r, seed=1), PipelineOptions(clearance_samples=2))
    assert out.ok, out.message
    per_tip = build_report(out)["singularity"]["per_tip"]
    assert set(per_tip) == {"l_tip", "r_tip"}
    q0 = out.trajectory.sample(0.0)[0]
    w0 = out.problem.robot.manipulability_per_tip(q0)
    for tip, v in per_tip.items():
        assert 0.0 <= v["min_manipulability"] <= w0[tip] + 1e-12


def test_mbm_ur5_with_its_own_urdf(mbm_dir: Path) -> None:
    """The UR5 + Robotiq MBM problems with --robot ur5.urdf: the start state's fixed gripper
    joints are accepted, the SRDF beside the URDF gives group 'manipulator' (6 DOF), the request's
    planner_id is used, and a trajectory comes back."""
    from manipplan.loader import load
    from manipplan.pipeline import run

    d = mbm_dir / "ur5"
    if not (d / "robot" / "ur5.urdf").is_file():
        pytest.skip("no ../shared/mbm/ur5")
    loaded = load(moveit_scene=d / "table_pick" / "scene0001.yaml", moveit_request=d / "table_pick" / "request0001.yaml",
                  robot=str(d / "robot" / "ur5.urdf"), settings={"time_limit": 2.0})
    prob = loaded.problem
    assert prob.robot.name == "ur5_robotiq85" and prob.robot.dof == 6 and prob.issue is None
    assert prob.robot.joint_names[0] == "shoulder_pan_joint" and prob.robot.tip_frame == "ee_link"
    assert "planner RRTConnect from the request's planner_id 'RRTConnectkConfigDefault'" in prob.notes
    assert prob.settings.name == "RRTConnect" and prob.settings.time_limit == 2.0
    out = run(prob, loaded.options)
    assert out.ok, out.message
