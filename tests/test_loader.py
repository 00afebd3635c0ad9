"""The one loader: every source gives the same problem and pipeline options the callers saw before."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from manipplan.errors import PlanningError, SceneError
from manipplan.loader import load, robot_of
from manipplan.planning import Backend, PlanningProblem
from manipplan.scene import load_scene

REPO = Path(__file__).resolve().parents[1]
TABLE = REPO / "scenes" / "panda_table.yaml"


def _moveit_pair(tmp: Path, robot, q_start: np.ndarray, q_goal: np.ndarray) -> tuple[Path, Path]:  # noqa: ANN001
    scene = {"name": "one_box", "world": {"collision_objects": [{
        "id": "box", "header": {"frame_id": "world"},
        "primitives": [{"type": "box", "dimensions": [0.2, 0.2, 0.2]}],
        "primitive_poses": [{"position": {"x": 0.6, "y": 0.5, "z": 0.1},
                             "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}]}]}}
    names = list(robot.joint_names) + list(robot.fixed_joint_names)
    values = [float(v) for v in q_start] + [float(robot.fixed_values[n]) for n in robot.fixed_joint_names]
    request = {
        "group_name": "panda_arm",
        "start_state": {"joint_state": {"name": names, "position": values}},
        "goal_constraints": [{"joint_constraints": [
            {"joint_name": n, "position": float(v), "tolerance_above": 0.001, "tolerance_below": 0.001}
            for n, v in zip(robot.joint_names, q_goal, strict=True)]}],
        "allowed_planning_time": 2.0,
        "max_velocity_scaling_factor": 0.4,
        "max_acceleration_scaling_factor": 0.3,
    }
    sp, rp = tmp / "scene.yaml", tmp / "request.yaml"
    sp.write_text(yaml.safe_dump(scene))
    rp.write_text(yaml.safe_dump(request))
    return sp, rp


def test_scene_file_settings_limits_and_overrides() -> None:
    spec = load_scene(TABLE)
    a = load(TABLE)
    assert isinstance(a.problem, PlanningProblem) and a.spec == spec and a.source == str(spec.source)
    # the file's planner block, then the caller's overrides (None ignored)
    # (the unset motion-check step resolved for the robot: MoveIt's default)
    from dataclasses import replace

    from manipplan.planning.problem import default_resolution

    assert spec.planner.resolution is None and a.problem.resolution == default_resolution(a.problem.robot)
    assert replace(a.problem.settings, resolution=None) == spec.planner
    assert a.options.velocity_scaling == spec.limits.velocity_scaling
    assert a.options.acceleration_scaling == spec.limits.acceleration_scaling
    assert a.options.torque_limits == spec.limits.torque
    b = load(spec, settings={"time_limit": 0.25, "seed": 7, "name": None, "validation_backend": "fcl"},
             pipeline={"velocity_scaling": 0.1, "singularity_policy": "reject", "acceleration_scaling": None})
    assert b.problem.settings.time_limit == 0.25 and b.problem.settings.seed == 7
    assert b.problem.settings.name == spec.planner.name
    assert b.problem.settings.validation_backend is Backend.FCL
    assert b.options.velocity_scaling == 0.1 and b.options.acceleration_scaling == spec.limits.acceleration_scaling
    assert b.options.singularity_policy.value == "reject"
    # same start and goal set from the path and from the parsed spec
    np.testing.assert_array_equal(a.problem.q_start, b.problem.q_start)
    assert len(a.problem.q_goals) == len(b.problem.q_goals)


def test_scene_params_checked_with_where() -> None:
    with pytest.raises(PlanningError, match=r"params \(--param\): planner RRTConnect has no parameter 'rnage'"):
        load(TABLE, settings={"params": {"rnage": 0.3}})
    # a pre-loaded robot of the same scene is reused, not reloaded
    spec = load_scene(TABLE)
    robot = robot_of(spec)
    assert load(spec, robot=robot).problem.robot is robot


def test_moveit_pair_and_objects(tmp_path: Path, panda) -> None:  # noqa: ANN001
    q_goal = panda.home.copy()
    q_goal[0] += 0.4
    sp, rp = _moveit_pair(tmp_path, panda, panda.home, q_goal)
    m = load(moveit_scene=sp, moveit_request=rp, robot=panda, settings={"seed": 3})
    assert m.problem.issue is None, m.problem.evidence
    assert m.options.velocity_scaling == pytest.approx(0.4) and m.options.acceleration_scaling == pytest.approx(0.3)
    assert m.problem.settings.seed == 3 and [o.name for o in m.problem.scene.obstacles] == ["box"]
    np.testing.assert_allclose(m.problem.q_goals[0], q_goal)
    # the same motion from objects: same start, goal, default options
    o = load(robot=panda, start=panda.home, goal=q_goal, settings={"seed": 3})
    np.testing.assert_allclose(o.problem.q_start, m.problem.q_start)
    np.testing.assert_allclose(o.problem.q_goals[0], m.problem.q_goals[0])
    assert o.options.velocity_scaling == 1.0 and o.source == "" and o.spec is None


def test_bad_sources_are_clear_errors(tmp_path: Path, panda) -> None:  # noqa: ANN001
    with pytest.raises(PlanningError, match="give both moveit_scene and moveit_request"):
        load(moveit_scene=tmp_path / "scene.yaml")
    with pytest.raises(PlanningError, match="robot \\+ start \\+ goal"):
        load(robot=panda)
    with pytest.raises(PlanningError, match="unknown pipeline option 'velocity'"):
        load(robot=panda, start=panda.home, goal=panda.home, pipeline={"velocity": 0.5})
    with pytest.raises(SceneError):
        load(tmp_path / "missing.yaml")
