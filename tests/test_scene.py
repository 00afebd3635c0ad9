"""scene.yaml schema: good scenes parse, every bad input is a SceneError with file + key path."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from manipplan.errors import SceneError
from manipplan.scene import (
    JointGoal,
    JointListGoal,
    NamedGoal,
    Pose,
    PoseGoal,
    SceneSpec,
    compose_poses,
    load_scene,
    parse_scene,
    rpy_to_quat_xyzw,
)

REPO = Path(__file__).resolve().parents[1]
SCENES = sorted((REPO / "scenes").glob("*.yaml"))

HEADER = """\
robot: panda
start: ready
goal: {panda_joint1: 0.5}
"""


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def error_of(tmp_path: Path, text: str, name: str = "scene.yaml") -> str:
    p = write(tmp_path, text, name)
    with pytest.raises(SceneError) as info:
        load_scene(p)
    msg = str(info.value)
    assert str(p) in msg, msg  # every message names the file
    return msg


# ------------------------------------------------------------------------------ good scenes


def test_example_scenes_exist() -> None:
    names = {p.stem for p in SCENES}
    expected = {
        "panda_table",
        "panda_shelf",
        "panda_bookshelf",
        "panda_cage",
        "panda_narrow_passage",
        "ur5_table",
        "xarm7_shelf",
    }
    assert expected <= names


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_example_scenes_parse(path: Path) -> None:
    spec = load_scene(path)
    assert isinstance(spec, SceneSpec)
    assert spec.source == path
    from manipplan.registry import available_robots

    assert spec.robot.name in available_robots()
    assert spec.scene.obstacles
    assert spec.planner.time_limit > 0
    assert isinstance(spec.goal, (JointGoal, JointListGoal, NamedGoal, PoseGoal))


def test_panda_table_demo() -> None:
    spec = load_scene(REPO / "scenes" / "panda_table.yaml")
    assert spec.robot.name == "panda"
    assert spec.start == "ready"
    assert isinstance(spec.goal, JointGoal)
    assert set(spec.goal.values) == {f"panda_joint{i}" for i in range(1, 8)}
    assert 2 <= len(spec.scene.obstacles) <= 4
    assert all(o.shape.kind == "box" for o in spec.scene.obstacles)


def test_example_joint_values_within_limits() -> None:
    """Every example's joint start/goal names the robot's group joints and is within its limits."""
    import numpy as np

    from manipplan.resolve import robot_for_spec

    for path in SCENES:
        spec = load_scene(path)
        robot = robot_for_spec(spec)
        for key, v in (("start", spec.start), ("goal", spec.goal)):
            if isinstance(v, (str, NamedGoal, PoseGoal)):
                continue
            values = v.values if isinstance(v, (JointGoal, JointListGoal)) else v
            if not isinstance(values, dict):
                values = dict(zip(robot.joint_names, values, strict=True))
            assert set(values) == set(robot.joint_names), (path.name, key)
            q = np.array([values[n] for n in robot.joint_names])
            assert robot.within_limits(q), (path.name, key, robot.limit_violations(q))


def test_forms_and_defaults(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        """\
        robot: {name: panda, group: arm, tip: panda_hand, fixed_joints: {panda_finger_joint1: 0.03}}
        start: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]
        goal: [0.1, -0.5, 0, -2.0, 0, 1.6, 0.7]
        obstacles:
          - {name: s, type: sphere, radius: 0.1, pose: {position: [0.5, 0, 0.5]}}
          - {name: c, type: cylinder, radius: 0.05, length: 1e-1}
          - {name: k, type: capsule, radius: 0.05, length: 0.2}
        attached:
          - {name: cup, type: cylinder, radius: 0.04, length: 0.1, link: panda_hand, touch_links: [panda_leftfinger]}
        allowed_collisions: [[s, panda_link0]]
        padding: 0.01
        """,
    )
    spec = load_scene(p)
    assert spec.name == "scene"  # the file stem
    assert spec.robot.group == "arm" and spec.robot.fixed_joints == {"panda_finger_joint1": 0.03}
    assert spec.start == (0, -0.785, 0, -2.356, 0, 1.571, 0.785)
    assert isinstance(spec.goal, JointListGoal) and len(spec.goal.values) == 7
    assert spec.scene.obstacles[1].shape.length == pytest.approx(0.1)  # PyYAML reads 1e-1 as a str
    assert spec.scene.obstacles[1].pose == Pose()
    (cup,) = spec.scene.attached
    assert cup.link == "panda_hand" and cup.touch_links == ("panda_hand", "panda_leftfinger")
    assert spec.scene.is_allowed("panda_link0", "s")
    assert spec.scene.padding == 0.01
    assert spec.planner.name == "RRTConnect" and spec.planner.time_limit == 1.0
    assert spec.planner.seed == 0 and spec.planner.simplify is True
    assert spec.planner.simplify_time_limit == 0.5 and spec.planner.params == {}
    assert spec.limits.velocity_scaling == 1.0 and spec.limits.torque is False


def test_named_and_pose_goals(tmp_path: Path) -> None:
    spec = parse_scene({"robot": "panda", "start": {"panda_joint1": 0.0}, "goal": "ready"})
    assert spec.goal == NamedGoal("ready") and spec.start == {"panda_joint1": 0.0}
    spec = parse_scene(
        {
            "robot": "panda",
            "start": "ready",
            "goal": {
                "frame": "panda_hand",
                "position": [0.4, 0.1, 0.3],
                "rpy": [math.pi, 0, 0],
                "position_tolerance": 0.005,
            },
        }
    )
    g = spec.goal
    assert isinstance(g, PoseGoal) and g.frame == "panda_hand"
    assert g.position_tolerance == 0.005 and g.orientation_tolerance == 1e-2
    np.testing.assert_allclose(g.pose.quat_xyzw, (1, 0, 0, 0), atol=1e-12)


def test_planner_and_limits(tmp_path: Path) -> None:
    spec = parse_scene(
        {
            "robot": "panda",
            "start": "ready",
            "goal": "ready",
            "planner": {
                "name": "PRM",
                "time_limit": 3,
                "seed": 7,
                "simplify": False,
                "simplify_time_limit": 0,
                "params": {"range": 0.2, "intermediate_states": True, "mode": "x"},
            },
            "limits": {"velocity_scaling": 0.5, "acceleration_scaling": 1, "torque": True},
        }
    )
    assert spec.planner.name == "PRM" and spec.planner.time_limit == 3.0 and spec.planner.seed == 7
    assert spec.planner.params == {"range": 0.2, "intermediate_states": True, "mode": "x"}
    assert spec.limits.acceleration_scaling == 1.0 and spec.limits.torque


def test_mesh_obstacle_loads(tmp_path: Path) -> None:
    import trimesh

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(tmp_path / "meshes" / "block.stl")
    p = write(
        tmp_path,
        HEADER + "obstacles:\n  - {name: block, type: mesh, path: meshes/block.stl, scale: 2}\n",
    )
    (o,) = load_scene(p).scene.obstacles
    assert o.shape.mesh_path == str((tmp_path / "meshes" / "block.stl").resolve())
    assert o.shape.scale == (2.0, 2.0, 2.0)


def test_robot_urdf_resolved_relative_to_scene(tmp_path: Path) -> None:
    (tmp_path / "my.urdf").write_text("<robot name='x'/>")
    p = write(tmp_path, "robot: {urdf: my.urdf}\nstart: [0]\ngoal: [1]\n")
    spec = load_scene(p)
    assert spec.robot.name is None and spec.robot.urdf == (tmp_path / "my.urdf").resolve()


# ------------------------------------------------------------------------------ conventions


def test_rpy_is_fixed_axis_xyz() -> None:
    def rx(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    # known rotations
    np.testing.assert_allclose(
        rpy_to_quat_xyzw(0, 0, math.pi / 2), (0, 0, math.sqrt(0.5), math.sqrt(0.5)), atol=1e-12
    )
    np.testing.assert_allclose(
        rpy_to_quat_xyzw(math.pi / 2, 0, 0), (math.sqrt(0.5), 0, 0, math.sqrt(0.5)), atol=1e-12
    )
    # roll 90° then yaw 90° (fixed axes): x stays → y; the local z (→ -y after roll) → +x after yaw
    R = Pose((0, 0, 0), rpy_to_quat_xyzw(math.pi / 2, 0, math.pi / 2)).rotation
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(R @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    for r, p, y in [(0.3, -0.7, 2.1), (-1.2, 0.4, -0.1), (3.0, 1.5, -2.9)]:
        R = Pose((0, 0, 0), rpy_to_quat_xyzw(r, p, y)).rotation
        np.testing.assert_allclose(R, rz(y) @ ry(p) @ rx(r), atol=1e-12)


def test_rpy_in_scene_file(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        HEADER
        + "obstacles:\n  - {name: b, type: box, size: [1, 1, 1], pose: {position: [1, 2, 3], rpy: [0, 0, 1.5707963267948966]}}\n",
    )
    (o,) = load_scene(p).scene.obstacles
    np.testing.assert_allclose(o.pose.quat_xyzw, (0, 0, math.sqrt(0.5), math.sqrt(0.5)), atol=1e-12)
    assert o.pose.position == (1.0, 2.0, 3.0)


def test_quaternion_is_xyzw_and_normalised(tmp_path: Path) -> None:
    spec = parse_scene(
        {
            "robot": "panda",
            "start": "ready",
            "goal": "ready",
            "obstacles": [
                {"name": "b", "type": "box", "size": [1, 1, 1], "pose": {"quat_xyzw": [0, 0, 2, 0]}}
            ],
        }
    )
    assert spec.scene.obstacles[0].pose.quat_xyzw == (0.0, 0.0, 1.0, 0.0)  # 180° about z


def test_compose_poses() -> None:
    a = Pose((1, 0, 0), rpy_to_quat_xyzw(0, 0, math.pi / 2))
    b = Pose((0.5, 0, 0), rpy_to_quat_xyzw(0, 0, math.pi / 2))
    c = compose_poses(a, b)
    np.testing.assert_allclose(c.position, (1, 0.5, 0), atol=1e-12)
    np.testing.assert_allclose(c.matrix(), a.matrix() @ b.matrix(), atol=1e-12)


def test_joint_list_goal_resolve_and_later_errors(tmp_path: Path) -> None:
    spec = load_scene(write(tmp_path, "robot: panda\nstart: ready\ngoal: [1, 2]\n"))
    assert isinstance(spec.goal, JointListGoal)
    assert spec.goal.resolve(["a", "b"]) == JointGoal({"a": 1.0, "b": 2.0})
    with pytest.raises(SceneError) as info:
        spec.goal.resolve(["a", "b", "c"], source=spec.source, key="goal")
    assert str(spec.source) in str(info.value) and "goal: expected 3 joint values" in str(
        info.value
    )
    err = spec.error(
        "start.panda_joint4", "outside the joint limits", 0.5, expected="[-3.0718, -0.0698]"
    )
    assert isinstance(err, SceneError)
    assert str(err) == (
        f"{spec.source}: start.panda_joint4: outside the joint limits (got 0.5); expected [-3.0718, -0.0698]"
    )


def test_import_is_light() -> None:
    code = "import sys, manipplan.scene; print(sorted(m for m in ('pinocchio', 'trimesh', 'coal', 'ompl') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ------------------------------------------------------------------------------ bad input


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nope.yaml")


def test_empty_file(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "# only a comment\n")
    assert "empty" in msg


def test_not_yaml(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "robot: panda\nstart: [0, 1\ngoal: x\n")
    assert "not valid YAML" in msg and "line 3" in msg


def test_plain_text_is_not_a_mapping(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "just some words\n")
    assert "expected a mapping" in msg and "str" in msg


def test_top_level_list(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "- robot: panda\n- start: ready\n")
    assert "expected a mapping" in msg and "list" in msg


def test_duplicate_yaml_key(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "padding: 0.1\npadding: 0.2\n")
    assert "duplicate key 'padding'" in msg and "line 5" in msg


def test_unknown_top_level_key(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "obstacels: []\n")
    assert "obstacels: unknown key 'obstacels'" in msg and "did you mean 'obstacles'" in msg


def test_unknown_nested_key(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path,
        HEADER
        + "obstacles:\n  - {name: a, type: sphere, radius: 1}\n  - {name: b, type: box, sise: [1, 1, 1]}\n",
    )
    assert "obstacles[1].sise: unknown key" in msg and "did you mean 'size'" in msg


def test_key_of_another_shape_type(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path, HEADER + "obstacles:\n  - {name: a, type: box, size: [1, 1, 1], radius: 1}\n"
    )
    assert "obstacles[0].radius" in msg and "not box" in msg and "allowed here" in msg


def test_unknown_shape_type(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path, HEADER + "obstacles:\n  - {name: a, type: cylindre, radius: 1, length: 1}\n"
    )
    assert "obstacles[0].type" in msg and "'cylinder'" in msg and "'cylindre'" in msg


def test_missing_shape_type(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "obstacles:\n  - {name: a, radius: 1}\n")
    assert "obstacles[0].type: missing key 'type'" in msg


def test_missing_required_key(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "obstacles:\n  - {name: a, type: cylinder, radius: 1}\n")
    assert "obstacles[0].length: required key is missing" in msg


def test_missing_robot(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "start: ready\ngoal: ready\n")
    assert "robot: required key is missing" in msg


@pytest.mark.parametrize(
    "obstacle, key, text",
    [
        ("{name: a, type: box, size: [1, 2]}", "obstacles[0].size", "3 full extents"),
        ("{name: a, type: box, size: 1}", "obstacles[0].size", "3 full extents"),
        (
            "{name: a, type: box, size: [1, 1, 1], pose: {position: [1, 2, 3, 4]}}",
            "obstacles[0].pose.position",
            "[x, y, z]",
        ),
        (
            "{name: a, type: box, size: [1, 1, 1], pose: {quat_xyzw: [0, 0, 1]}}",
            "obstacles[0].pose.quat_xyzw",
            "[x, y, z, w]",
        ),
        (
            "{name: a, type: box, size: [1, 1, 1], pose: {rpy: [0, 0]}}",
            "obstacles[0].pose.rpy",
            "roll, pitch, yaw",
        ),
    ],
)
def test_wrong_vector_lengths(tmp_path: Path, obstacle: str, key: str, text: str) -> None:
    msg = error_of(tmp_path, HEADER + f"obstacles:\n  - {obstacle}\n")
    assert f"{key}: expected" in msg and text in msg and "(got" in msg


@pytest.mark.parametrize(
    "snippet, key",
    [
        ("obstacles:\n  - {name: a, type: sphere, radius: .nan}\n", "obstacles[0].radius"),
        ("obstacles:\n  - {name: a, type: box, size: [1, .inf, 1]}\n", "obstacles[0].size"),
        (
            "obstacles:\n  - {name: a, type: sphere, radius: 1, pose: {position: [0, -.inf, 0]}}\n",
            "obstacles[0].pose.position",
        ),
        ("padding: .nan\n", "padding"),
    ],
)
def test_nan_and_inf(tmp_path: Path, snippet: str, key: str) -> None:
    msg = error_of(tmp_path, HEADER + snippet)
    assert f"{key}: expected" in msg and "finite" in msg
    assert ".nan" in msg or ".inf" in msg


def test_nan_in_joint_values(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "robot: panda\nstart: {panda_joint1: .nan}\ngoal: ready\n")
    assert "start.panda_joint1" in msg and "NaN" in msg


@pytest.mark.parametrize(
    "obstacle, key",
    [
        ("{name: a, type: box, size: [1, -1, 1]}", "obstacles[0].size"),
        ("{name: a, type: box, size: [1, 0, 1]}", "obstacles[0].size"),
        ("{name: a, type: sphere, radius: 0}", "obstacles[0].radius"),
        ("{name: a, type: cylinder, radius: 0.1, length: -2}", "obstacles[0].length"),
        ("{name: a, type: mesh, path: x.stl, scale: [1, 0, 1]}", "obstacles[0].scale"),
    ],
)
def test_non_positive_sizes(tmp_path: Path, obstacle: str, key: str) -> None:
    msg = error_of(tmp_path, HEADER + f"obstacles:\n  - {obstacle}\n")
    assert key in msg and "> 0" in msg


def test_negative_padding(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "padding: -0.01\n")
    assert "padding: expected a number >= 0 (got -0.01)" in msg


def test_missing_mesh_file(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path, HEADER + "obstacles:\n  - {name: bowl, type: mesh, path: meshes/bowl.stl}\n"
    )
    assert "obstacles[0].path" in msg and "'bowl'" in msg
    assert str(tmp_path / "meshes" / "bowl.stl") in msg and "not found" in msg


def test_mesh_file_that_is_not_a_mesh(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("this is not a mesh\n")
    msg = error_of(tmp_path, HEADER + "obstacles:\n  - {name: bowl, type: mesh, path: notes.txt}\n")
    assert "obstacles[0].path" in msg and "'bowl'" in msg and "notes.txt" in msg


def test_zero_norm_quaternion(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path,
        HEADER
        + "obstacles:\n  - {name: a, type: sphere, radius: 1, pose: {quat_xyzw: [0, 0, 0, 0]}}\n",
    )
    assert "obstacles[0].pose.quat_xyzw" in msg and "zero norm" in msg


def test_quaternion_and_rpy_together(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path,
        HEADER
        + "obstacles:\n  - {name: a, type: sphere, radius: 1, pose: {quat_xyzw: [0, 0, 0, 1], rpy: [0, 0, 0]}}\n",
    )
    assert "obstacles[0].pose" in msg and "not both" in msg


@pytest.mark.parametrize("value", ["0", "-1", ".nan"])
def test_time_limit_must_be_positive(tmp_path: Path, value: str) -> None:
    msg = error_of(tmp_path, HEADER + f"planner: {{time_limit: {value}}}\n")
    assert "planner.time_limit: expected" in msg


@pytest.mark.parametrize("key", ["velocity_scaling", "acceleration_scaling"])
@pytest.mark.parametrize("value", ["0", "1.5", "-0.5"])
def test_scaling_outside_unit_interval(tmp_path: Path, key: str, value: str) -> None:
    msg = error_of(tmp_path, HEADER + f"limits: {{{key}: {value}}}\n")
    assert f"limits.{key}: expected a scaling factor in (0, 1] (got {value})" in msg


def test_bad_planner_types(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "planner: {seed: 1.5, simplify: maybe}\n")
    assert "2 problems" in msg
    assert "planner.seed: expected an integer (got 1.5)" in msg
    assert "planner.simplify: expected true or false (got 'maybe')" in msg


def test_bad_start_forms(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "robot: panda\nstart: 3\ngoal: ready\n")
    assert "start: expected joint values" in msg and "(got 3)" in msg
    msg = error_of(tmp_path, "robot: panda\nstart: {panda_joint1: high}\ngoal: ready\n")
    assert "start.panda_joint1: expected a number (got 'high')" in msg
    msg = error_of(tmp_path, "robot: panda\nstart: []\ngoal: ready\n")
    assert "start: expected at least one joint value" in msg


def test_pose_goal_errors(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "robot: panda\nstart: ready\ngoal: {position: [0.4, 0, 0.3]}\n")
    assert "goal: a pose goal needs an orientation" in msg
    msg = error_of(
        tmp_path, "robot: panda\nstart: ready\ngoal: {positon: [0.4, 0, 0.3], rpy: [0, 0, 0]}\n"
    )
    assert "goal.positon: unknown key" in msg and "did you mean 'position'" in msg
    msg = error_of(
        tmp_path,
        "robot: panda\nstart: ready\ngoal: {position: [0.4, 0, 0.3], rpy: [0, 0, 0], position_tolerance: 0}\n",
    )
    assert "goal.position_tolerance: expected a number > 0" in msg


def test_robot_errors(tmp_path: Path) -> None:
    msg = error_of(tmp_path, "robot: {nmae: panda}\nstart: ready\ngoal: ready\n")
    assert "robot.nmae: unknown key" in msg and "did you mean 'name'" in msg
    msg = error_of(tmp_path, "robot: {group: arm}\nstart: ready\ngoal: ready\n")
    assert "robot: a robot needs a registry 'name' or a 'urdf' file" in msg
    msg = error_of(tmp_path, "robot: {urdf: missing.urdf}\nstart: [0]\ngoal: [0]\n")
    assert "robot.urdf: URDF file not found" in msg and "missing.urdf" in msg


def test_duplicate_object_names(tmp_path: Path) -> None:
    msg = error_of(
        tmp_path,
        HEADER
        + "obstacles:\n  - {name: a, type: sphere, radius: 1}\n"
        + "attached:\n  - {name: a, type: sphere, radius: 1, link: panda_hand}\n",
    )
    assert "attached[0].name: duplicate object name (also at obstacles[0]) (got 'a')" in msg


def test_attached_needs_link(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "attached:\n  - {name: a, type: sphere, radius: 1}\n")
    assert "attached[0].link: required key is missing" in msg


def test_bad_allowed_collisions(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "allowed_collisions: [[a, b, c]]\n")
    assert "allowed_collisions[0]: expected a pair [name, name]" in msg
    msg = error_of(tmp_path, HEADER + "allowed_collisions: [[a, a]]\n")
    assert "allowed_collisions[0]: expected two different names" in msg


def test_obstacles_not_a_list(tmp_path: Path) -> None:
    msg = error_of(tmp_path, HEADER + "obstacles: {name: a}\n")
    assert "obstacles: input should be a valid list" in msg


def test_parse_scene_without_source() -> None:
    with pytest.raises(SceneError) as info:
        parse_scene({"robot": "panda", "start": "ready", "goal": "ready", "padding": -1})
    assert str(info.value).startswith("<scene>: padding:")


def test_docs_worked_example_parses() -> None:
    import yaml

    doc = (REPO / "docs" / "scene-format.md").read_text()
    blocks = [b.split("```", 1)[0] for b in doc.split("```yaml\n")[1:]]
    example = next(b for b in blocks if b.startswith("name: panda_table"))
    spec = parse_scene(yaml.safe_load(example))
    assert [o.name for o in spec.scene.obstacles] == ["table_top", "divider", "crate"]
    assert spec.scene.attached[0].touch_links == (
        "panda_hand",
        "panda_leftfinger",
        "panda_rightfinger",
    )
    assert spec.scene.is_allowed("panda_link0", "table_top")


def test_robot_joints_subset(tmp_path: Path) -> None:
    """`robot.joints` plans a subset of joints; the others are held at the config's home values."""
    import numpy as np

    from manipplan.resolve import problem_from_spec, robot_for_spec

    p = write(tmp_path, """\
        robot: {name: panda, joints: [panda_joint1, panda_joint2]}
        start: ready
        goal: {panda_joint1: 1.0, panda_joint2: 0.3}
        """)
    spec = load_scene(p)
    assert spec.robot.joints == ("panda_joint1", "panda_joint2")
    robot = robot_for_spec(spec)
    assert robot.joint_names == ["panda_joint1", "panda_joint2"]
    assert robot.fixed_values["panda_joint4"] == pytest.approx(-2.356)  # from the 'ready' home state
    prob = problem_from_spec(spec)
    np.testing.assert_allclose(prob.q_start, [0.0, -0.785])
    bad = write(tmp_path, """\
        robot: {name: panda, joints: [panda_joint1], group: arm}
        start: ready
        goal: ready
        """)
    with pytest.raises(SceneError, match="either 'group' or 'joints'"):
        load_scene(bad)
