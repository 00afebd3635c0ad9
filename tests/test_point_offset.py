"""MoveIt PositionConstraint target_point_offset: the constrained point is offset in the link's
frame; the orientation constraint is on the link's axes (PoseGoal.point, ik point=)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipplan.errors import SceneError
from manipplan.ik import solve_ik
from manipplan.scene.model import Pose, PoseGoal
from manipplan.scene.moveit import (
    motion_plan_request_from_dict,
    moveit_problem,
    planning_scene_from_dict,
)

OFFSET = (0.0, 0.02, 0.1)  # [m] in panda_hand's frame: ~the fingertip centre, a little off-axis


def _request(start: dict[str, float], position, quat=None, offset=OFFSET, radius=0.002) -> dict:
    pc = {"header": {"frame_id": "world"}, "link_name": "panda_hand",
          "target_point_offset": {"x": offset[0], "y": offset[1], "z": offset[2]},
          "constraint_region": {"primitives": [{"type": "sphere", "dimensions": [radius]}],
                                "primitive_poses": [{"position": list(position), "orientation": [0, 0, 0, 1]}]}}
    goal: dict = {"position_constraints": [pc]}
    if quat is not None:
        goal["orientation_constraints"] = [{
            "header": {"frame_id": "world"}, "link_name": "panda_hand", "orientation": list(quat),
            "absolute_x_axis_tolerance": 0.01, "absolute_y_axis_tolerance": 0.01, "absolute_z_axis_tolerance": 0.01}]
    return {"group_name": "panda_arm", "allowed_planning_time": 2.0, "num_planning_attempts": 1,
            "start_state": {"joint_state": {"name": list(start), "position": list(start.values())}},
            "goal_constraints": [goal]}


def _point(robot, q, point=OFFSET) -> tuple[np.ndarray, np.ndarray]:
    """World position of ``point`` of panda_hand at q, and the hand's rotation (own Pinocchio FK)."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.to_pin(q))
    M = data.oMf[model.getFrameId("panda_hand")]
    return M.translation + M.rotation @ np.asarray(point), M.rotation


def test_request_reads_the_offset():
    g = motion_plan_request_from_dict(_request({}, (0.4, 0.1, 0.4))).goal
    assert isinstance(g, PoseGoal) and g.point == OFFSET and g.frame == "panda_hand"
    g0 = motion_plan_request_from_dict(_request({}, (0.4, 0.1, 0.4), offset=(0, 0, 0))).goal
    assert g0.point == (0.0, 0.0, 0.0)
    with pytest.raises(SceneError, match="point"):
        PoseGoal(Pose((0, 0, 0)), point=(0.0, float("nan"), 0.0))


def test_ik_puts_the_offset_point_on_the_target(panda):
    q_ref = panda.home.copy()
    q_ref[0] += 0.3
    q_ref[3] += 0.2
    p_ref, R_ref = _point(panda, q_ref)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_ref, p_ref
    res = solve_ik(panda, T, frame="panda_hand", point=OFFSET, q_seed=panda.home)
    assert res.success
    p, R = _point(panda, res.q)
    assert np.linalg.norm(p - p_ref) < 2e-4
    assert np.linalg.norm(pin.log3(R_ref.T @ R)) < 2e-3
    # the hand's origin is not at the target: the offset was used
    origin, _ = _point(panda, res.q, (0.0, 0.0, 0.0))
    assert np.linalg.norm(origin - p_ref) == pytest.approx(np.linalg.norm(OFFSET), abs=1e-3)
    # without it, the origin goes there instead
    res0 = solve_ik(panda, T, frame="panda_hand", q_seed=panda.home)
    assert res0.success and np.linalg.norm(_point(panda, res0.q, (0, 0, 0))[0] - p_ref) < 2e-4


@pytest.mark.parametrize("oriented", [True, False])
def test_planned_trajectory_ends_with_the_point_in_the_region(panda, oriented):
    from manipplan.pipeline import run
    from manipplan.report.build import build_report
    from manipplan.resolve import problem_from_moveit

    q_ref = panda.home.copy()
    q_ref[0] -= 0.4
    q_ref[5] += 0.3
    p_ref, R_ref = _point(panda, q_ref)
    quat = pin.Quaternion(R_ref)
    start = dict(zip(panda.joint_names, panda.home, strict=True))
    req = _request(start, p_ref, [quat.x, quat.y, quat.z, quat.w] if oriented else None)
    mp = moveit_problem(planning_scene_from_dict({"world": {"collision_objects": []}}),
                        motion_plan_request_from_dict(req))
    prob = problem_from_moveit(mp, panda, seed=2)
    assert prob.issue is None, prob.evidence
    out = run(prob)
    assert out.ok, out.message
    q_end = out.trajectory.sample(out.trajectory.duration)[0]
    p, R = _point(panda, q_end)
    assert np.linalg.norm(p - p_ref) <= 0.002 + 1e-6  # inside the sphere region
    if oriented:
        assert np.linalg.norm(pin.log3(R_ref.T @ R)) <= 0.01 + 1e-6
    goal = build_report(out)["problem"]["goal"]
    assert goal["point"] == list(OFFSET) and goal["position_error_m"] <= 0.002 + 1e-6
