"""MoveIt PlanningScene / MotionPlanRequest import: the MBM problems and synthetic messages."""

from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path

import numpy as np
import pytest

from manipplan.errors import SceneError
from manipplan.scene import (
    JointGoal,
    PoseGoal,
    load_moveit,
    load_moveit_request,
    load_moveit_scene,
    motion_plan_request_from_dict,
    normalize_planner_id,
    planning_scene_from_dict,
)

MBM = Path(os.environ.get("MANIPPLAN_MBM") or Path(__file__).resolve().parents[2] / "shared" / "mbm")
MBM_SETS = ("table_pick", "box", "bookshelf_small", "table_under_pick")
needs_mbm = pytest.mark.skipif(
    not (MBM / "panda").is_dir(),
    reason=f"MotionBenchMaker problems not found at {MBM / 'panda'} (shared data beside the repo)",
)

S = math.sqrt(0.5)


def write(tmp_path: Path, text: str, name: str) -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def scene_error(data: object) -> str:
    with pytest.raises(SceneError) as info:
        planning_scene_from_dict(data, source="scene.yaml")
    msg = str(info.value)
    assert msg.startswith("scene.yaml: "), msg
    return msg


def request_error(data: object) -> str:
    with pytest.raises(SceneError) as info:
        motion_plan_request_from_dict(data, source="request.yaml")
    msg = str(info.value)
    assert msg.startswith("request.yaml: "), msg
    return msg


def box_object(oid: str, **extra: object) -> dict:
    return {
        "id": oid,
        "primitives": [{"type": "box", "dimensions": [0.1, 0.2, 0.3]}],
        "primitive_poses": [{"position": [0, 0, 0], "orientation": [0, 0, 0, 1]}],
        **extra,
    }


def world(*objects: dict, **extra: object) -> dict:
    return {"world": {"collision_objects": list(objects)}, **extra}


# ------------------------------------------------------------------------------ MBM problems


@needs_mbm
@pytest.mark.parametrize("problem_set", MBM_SETS)
def test_all_mbm_problems_load(problem_set: str) -> None:
    d = MBM / "panda" / problem_set
    scenes = sorted(d.glob("scene*.yaml"))
    assert len(scenes) == 100
    for sp in scenes:
        rp = d / sp.name.replace("scene", "request")
        p = load_moveit(sp, rp)
        assert p.group == "panda_arm"
        assert isinstance(p.goal, JointGoal)
        assert set(p.goal.values) == {f"panda_joint{i}" for i in range(1, 8)}
        assert len(p.start) == 9 and p.start["panda_finger_joint1"] > 0  # fingers included
        assert p.scene.obstacles and p.time_limit > 0 and p.planner_id
        assert p.scene_source == sp and p.request_source == rp
        for o in p.scene.obstacles:
            assert o.shape.kind in ("box", "cylinder", "sphere")


@needs_mbm
def test_mbm_table_pick_0001_by_hand() -> None:
    d = MBM / "panda" / "table_pick"
    p = load_moveit(d / "scene0001.yaml", d / "request0001.yaml")
    obs = {o.name: o for o in p.scene.obstacles}
    assert len(obs) == 12
    assert sum(o.shape.kind == "cylinder" for o in obs.values()) == 2
    can = obs["Can1"]  # dimensions: [0.12, 0.03] = [height, radius]
    assert can.shape.kind == "cylinder" and can.shape.length == 0.12 and can.shape.radius == 0.03
    assert can.pose.position == (0.308907161037877, 0.8398608492910964, 0.2984669621486253)
    np.testing.assert_allclose(can.pose.quat_xyzw, (0, 0, 0.4966790222940755, 0.8679342998251661))
    assert obs["Object1"].shape.length == 0.35 and obs["Object1"].shape.radius == 0.05
    assert obs["Cube"].shape.size == (0.25, 0.25, 0.25)
    assert obs["Object2"].shape.size == (0.2, 0.02, 0.4)
    assert obs["table_top"].shape.size == (1.2, 2.0, 0.04)
    np.testing.assert_allclose(
        obs["table_top"].pose.position, (0.4409202333062346, 1.026368632242444, 0.1984669621486253)
    )
    # ACM: row panda_hand = [false, true, false, false, false, true, true, false, true, true, true]
    sc = p.scene
    assert sc.is_allowed("panda_hand", "panda_leftfinger")
    assert sc.is_allowed("panda_link6", "panda_hand")
    assert not sc.is_allowed("panda_link5", "panda_hand")
    assert not sc.is_allowed("panda_hand", "panda_link0")
    assert not sc.is_allowed("panda_link0", "panda_link7")
    assert sc.is_allowed("panda_link0", "panda_link1")
    assert not sc.is_allowed("panda_hand", "panda_hand")
    # request
    assert p.planner_id == "BKPIECEGood" and p.time_limit == 60.0
    assert p.goal.values["panda_joint1"] == -1.451140183264752
    assert p.goal.values["panda_joint7"] == 0.8869533207576928
    assert p.start == {
        "panda_joint1": 0,
        "panda_joint2": -0.785,
        "panda_joint3": 0,
        "panda_joint4": -2.356,
        "panda_joint5": 0,
        "panda_joint6": 1.571,
        "panda_joint7": 0.785,
        "panda_finger_joint1": 0.065,
        "panda_finger_joint2": 0.065,
    }
    assert p.velocity_scaling == 1.0 and p.acceleration_scaling == 1.0  # 0 in the file = default


@needs_mbm
def test_mbm_acm_pair_count() -> None:
    import yaml

    d = MBM / "panda" / "box"
    raw = yaml.safe_load((d / "scene0007.yaml").read_text())["allowed_collision_matrix"]
    names, rows = raw["entry_names"], raw["entry_values"]
    expected = {
        frozenset((names[i], names[j]))
        for i in range(len(names))
        for j in range(i + 1, len(names))
        if rows[j][i]
    }
    assert load_moveit_scene(d / "scene0007.yaml").scene.allowed_pairs == expected


# ------------------------------------------------------------------------------ synthetic messages


def test_cylinder_dimensions_are_height_then_radius() -> None:
    obj = {
        "id": "can",
        "primitives": [{"type": 3, "dimensions": [0.5, 0.1]}],
        "primitive_poses": [
            {"position": {"x": 1, "y": 2, "z": 3}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
        ],
    }
    (o,) = planning_scene_from_dict(world(obj)).scene.obstacles
    assert o.shape.kind == "cylinder" and o.shape.length == 0.5 and o.shape.radius == 0.1
    assert o.pose.position == (1.0, 2.0, 3.0)


def test_primitive_types_by_name_and_number() -> None:
    objs = [
        {"id": "b", "primitives": [{"type": 1, "dimensions": [1, 2, 3]}], "primitive_poses": [{}]},
        {
            "id": "s",
            "primitives": [{"type": "SPHERE", "dimensions": [0.2]}],
            "primitive_poses": [{}],
        },
        {
            "id": "c",
            "primitives": [{"type": "Cylinder", "dimensions": [1, 0.5]}],
            "primitive_poses": [{}],
        },
    ]
    obs = planning_scene_from_dict(world(*objs)).scene.obstacles
    assert [o.shape.kind for o in obs] == ["box", "sphere", "cylinder"]
    assert obs[0].shape.size == (1, 2, 3) and obs[1].shape.radius == 0.2


def test_cone_is_refused() -> None:
    for t in ("cone", 4):
        obj = {
            "id": "c",
            "primitives": [{"type": t, "dimensions": [1, 0.5]}],
            "primitive_poses": [{}],
        }
        msg = scene_error(world(obj))
        assert (
            "world.collision_objects[0].primitives[0].type" in msg
            and "cone" in msg
            and "not supported" in msg
        )


def test_object_pose_composes_with_primitive_poses() -> None:
    obj = {
        "id": "shelf",
        "pose": {"position": [1, 0, 0], "orientation": [0, 0, S, S]},  # 90° about z
        "primitives": [
            {"type": "box", "dimensions": [0.1, 0.1, 0.1]},
            {"type": "sphere", "dimensions": [0.05]},
        ],
        "primitive_poses": [
            {"position": [0.5, 0, 0], "orientation": [0, 0, S, S]},
            {"position": [0, 0, 0.2]},
        ],
    }
    ms = planning_scene_from_dict(world(obj))
    a, b = ms.scene.obstacles
    assert (a.name, b.name) == ("shelf/0", "shelf/1")
    assert ms.parts == {"shelf": ("shelf/0", "shelf/1")}
    np.testing.assert_allclose(a.pose.position, (1, 0.5, 0), atol=1e-12)
    np.testing.assert_allclose(a.pose.quat_xyzw, (0, 0, 1, 0), atol=1e-12)  # 180° about z
    np.testing.assert_allclose(b.pose.position, (1, 0, 0.2), atol=1e-12)
    np.testing.assert_allclose(b.pose.quat_xyzw, (0, 0, S, S), atol=1e-12)


def test_fixed_frame_transforms_and_unknown_frames() -> None:
    msg = {
        "fixed_frame_transforms": [
            {
                "header": {"frame_id": "world"},
                "child_frame_id": "table_frame",
                "transform": {"translation": [0.5, 0, 0.7], "rotation": [0, 0, 0, 1]},
            }
        ],
        **world(box_object("b", header={"frame_id": "table_frame"})),
    }
    (o,) = planning_scene_from_dict(msg).scene.obstacles
    assert o.pose.position == (0.5, 0.0, 0.7)
    # a frame the message does not define is a robot frame, resolved with the robot later
    ms = planning_scene_from_dict(world(box_object("b", header={"frame_id": "panda_link0"})))
    assert ms.anchors == {"b": ("panda_link0", "world.collision_objects[0].header.frame_id")}
    (o,) = planning_scene_from_dict(
        world(box_object("b", header={"frame_id": "panda_link0"})), world_frames=["panda_link0"]
    ).scene.obstacles
    assert o.pose == o.pose.__class__()


def test_inline_mesh() -> None:
    obj = {
        "id": "tri",
        "meshes": [
            {
                "vertices": [
                    {"x": 0, "y": 0, "z": 0},
                    {"x": 1, "y": 0, "z": 0},
                    [0, 1, 0],
                    [0, 0, 1],
                ],
                "triangles": [
                    {"vertex_indices": [0, 1, 2]},
                    {"vertex_indices": [0, 1, 3]},
                    [0, 2, 3],
                    [1, 2, 3],
                ],
            }
        ],
        "mesh_poses": [{"position": [0, 0, 1]}],
    }
    (o,) = planning_scene_from_dict(world(obj)).scene.obstacles
    assert o.shape.kind == "mesh" and o.shape.mesh_path is None
    assert o.shape.mesh_vertices == ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1))
    assert o.shape.mesh_triangles == ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
    assert o.pose.position == (0.0, 0.0, 1.0)
    obj["meshes"][0]["triangles"][1] = {"vertex_indices": [0, 1, 9]}
    msg = scene_error(world(obj))
    assert "world.collision_objects[0].meshes[0].triangles[1]" in msg and "0..3" in msg


def test_operations() -> None:
    objs = [
        box_object("a"),
        box_object("gone"),
        {"id": "gone", "operation": "REMOVE"},
        {**box_object("a"), "operation": 2},  # APPEND
        {**box_object("c"), "operation": "remove"},
        box_object("d", operation="ADD"),
        box_object("e"),
        {"id": "e", "operation": "b'\\x01'"},  # ROS 2 echo of the byte REMOVE
    ]
    ms = planning_scene_from_dict(world(*objs))
    assert [o.name for o in ms.scene.obstacles] == ["a/0", "a/1", "d"]


def test_acm_formats_and_part_expansion() -> None:
    acm = {
        "entry_names": ["link_a", "link_b", "obj"],
        "entry_values": [
            {"enabled": [False, True, False]},
            {"enabled": [True, False, True]},
            {"enabled": [False, True, False]},
        ],
    }
    two = {
        "id": "obj",
        "primitives": [
            {"type": "sphere", "dimensions": [0.1]},
            {"type": "sphere", "dimensions": [0.1]},
        ],
        "primitive_poses": [{}, {}],
    }
    sc = planning_scene_from_dict(world(two, allowed_collision_matrix=acm)).scene
    assert sc.allowed_pairs == {
        frozenset(("link_a", "link_b")),
        frozenset(("link_b", "obj/0")),
        frozenset(("link_b", "obj/1")),
    }
    bad = {"entry_names": ["a", "b"], "entry_values": [[False, True], [True]]}
    msg = scene_error({"allowed_collision_matrix": bad})
    assert "allowed_collision_matrix.entry_values[1]: expected 2 booleans" in msg
    msg = scene_error(
        {"allowed_collision_matrix": {"entry_names": ["a", "b"], "entry_values": [[False, True]]}}
    )
    assert "allowed_collision_matrix.entry_values: expected one row per entry name" in msg


def test_acm_default_entries() -> None:
    acm = {
        "entry_names": ["l1", "l2"],
        "entry_values": [[False, False], [False, False]],
        "default_entry_names": ["table"],
        "default_entry_values": [True],
    }
    sc = planning_scene_from_dict(world(box_object("table"), allowed_collision_matrix=acm)).scene
    assert sc.allowed_pairs == {frozenset(("table", "l1")), frozenset(("table", "l2"))}


def test_robot_state_and_attached_objects() -> None:
    msg = {
        "robot_state": {
            "joint_state": {"name": ["j1", "j2"], "position": [0.1, 0.2]},
            "attached_collision_objects": [
                {
                    "link_name": "hand",
                    "touch_links": ["finger_l", "finger_r"],
                    "object": {**box_object("cup"), "header": {"frame_id": "hand"}},
                }
            ],
        },
        "robot_model_name": "bot",
        **world(box_object("table")),
    }
    ms = planning_scene_from_dict(msg)
    assert ms.joint_state == {"j1": 0.1, "j2": 0.2} and ms.robot_model_name == "bot"
    (cup,) = ms.scene.attached
    assert (
        cup.name == "cup"
        and cup.link == "hand"
        and cup.touch_links == ("hand", "finger_l", "finger_r")
    )
    assert cup.shape.size == (0.1, 0.2, 0.3)
    msg["robot_state"]["attached_collision_objects"][0]["object"]["header"] = {"frame_id": "world"}
    # given in another frame: recorded, re-expressed in the link's frame with the robot state later
    assert planning_scene_from_dict(msg).anchors == {
        "cup": ("world", "robot_state.attached_collision_objects[0].object.header.frame_id")}


def test_wrapped_and_multi_document_messages(tmp_path: Path) -> None:
    sp = write(
        tmp_path,
        """\
        planning_scene:
          name: wrapped
          world:
            collision_objects:
              - id: b
                primitives: [{type: box, dimensions: [1, 1, 1]}]
                primitive_poses: [{position: {x: 1, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 1}}]
        """,
        "scene.yaml",
    )
    rp = write(
        tmp_path,
        """\
        group_name: arm
        start_state:
          joint_state: {name: [j1], position: [0.5]}
        goal_constraints:
          - joint_constraints:
              - {joint_name: j1, position: 1.0, tolerance_above: 0.01, tolerance_below: 0.02}
        planner_id: "arm[RRTConnectkConfigDefault]"
        ---
        group_name: second document is ignored
        """,
        "request.yaml",
    )
    p = load_moveit(sp, rp)
    assert p.scene.name == "wrapped" and p.scene.obstacles[0].pose.position == (1.0, 0.0, 0.0)
    assert p.group == "arm" and p.start == {"j1": 0.5} and p.goal == JointGoal({"j1": 1.0})
    assert p.goal_tolerances == {"j1": (0.01, 0.02)}
    assert p.time_limit == 5.0  # MoveIt's default when missing
    assert p.planner_name == "RRTConnect"


def test_request_start_overrides_scene_state() -> None:
    from manipplan.scene import moveit_problem

    ms = planning_scene_from_dict(
        {"robot_state": {"joint_state": {"name": ["a", "b"], "position": [1, 2]}}}
    )
    rq = motion_plan_request_from_dict(
        {
            "group_name": "g",
            "start_state": {"joint_state": {"name": ["b"], "position": [5]}},
            "goal_constraints": [{"joint_constraints": [{"joint_name": "a", "position": 0}]}],
        }
    )
    assert moveit_problem(ms, rq).start == {"a": 1.0, "b": 5.0}


def test_pose_goal_from_constraints() -> None:
    rq = motion_plan_request_from_dict(
        {
            "group_name": "panda_arm",
            "goal_constraints": [
                {
                    "position_constraints": [
                        {
                            "header": {"frame_id": "world"},
                            "link_name": "panda_hand",
                            "constraint_region": {
                                "primitives": [{"type": "sphere", "dimensions": [0.01]}],
                                "primitive_poses": [{"position": [0.4, 0.1, 0.5]}],
                            },
                        }
                    ],
                    "orientation_constraints": [
                        {
                            "header": {"frame_id": "world"},
                            "link_name": "panda_hand",
                            "orientation": {"x": 1, "y": 0, "z": 0, "w": 0},
                            "absolute_x_axis_tolerance": 0.1,
                            "absolute_y_axis_tolerance": 0.05,
                            "absolute_z_axis_tolerance": 0.2,
                        }
                    ],
                }
            ],
        }
    )
    g = rq.goal
    assert isinstance(g, PoseGoal) and g.frame == "panda_hand"
    assert g.pose.position == (0.4, 0.1, 0.5) and g.pose.quat_xyzw == (1.0, 0.0, 0.0, 0.0)
    assert g.position_tolerance == 0.01 and g.orientation_tolerance == 0.05


def test_request_errors() -> None:
    base = {"goal_constraints": [{"joint_constraints": [{"joint_name": "a", "position": 0}]}]}
    assert "group_name: expected a planning group name" in request_error({**base, "group_name": ""})
    msg = request_error({"group_name": "g", "goal_constraints": []})
    assert "goal_constraints: the request has no goal" in msg
    msg = request_error(
        {
            "group_name": "g",
            "goal_constraints": [
                {"joint_constraints": [{"joint_name": "a", "position": float("nan")}]}
            ],
        }
    )
    assert "goal_constraints[0].joint_constraints[0].position" in msg and "NaN" in msg
    msg = request_error(
        {
            **base,
            "group_name": "g",
            "start_state": {"joint_state": {"name": ["a", "b"], "position": [1]}},
        }
    )
    assert "start_state.joint_state.position: expected one position per joint name" in msg
    msg = request_error({**base, "group_name": "g", "allowed_planning_time": -1})
    assert "allowed_planning_time" in msg
    msg = request_error({**base, "group_name": "g", "max_velocity_scaling_factor": 2})
    assert "max_velocity_scaling_factor: expected a scaling factor" in msg


def test_scene_errors() -> None:
    obj = {
        "id": "b",
        "primitives": [{"type": "box", "dimensions": [1, 1]}],
        "primitive_poses": [{}],
    }
    msg = scene_error(world(obj))
    assert (
        "world.collision_objects[0].primitives[0].dimensions: expected box dimensions [x, y, z]"
        in msg
    )
    assert "(got [1, 1])" in msg
    obj = {
        "id": "b",
        "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
        "primitive_poses": [],
    }
    assert "world.collision_objects[0].primitive_poses: expected one pose per entry" in scene_error(
        world(obj)
    )
    obj = {
        "id": "b",
        "primitives": [{"type": "sphere", "dimensions": [-1]}],
        "primitive_poses": [{}],
    }
    assert "must be > 0" in scene_error(world(obj))
    assert "world.collision_objects[0].id" in scene_error(world({"primitives": []}))
    assert "duplicate" not in scene_error([1, 2])  # a list: not a message
    assert "does not look like a moveit_msgs/PlanningScene" in scene_error({"foo": 1})
    assert "empty" in scene_error(None)


def test_zero_quaternion_is_identity_like_moveit() -> None:
    obj = box_object("b")
    obj["primitive_poses"] = [{"position": [0, 0, 0], "orientation": [0, 0, 0, 0]}]
    (o,) = planning_scene_from_dict(world(obj)).scene.obstacles
    assert o.pose.quat_xyzw == (0.0, 0.0, 0.0, 1.0)


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="PlanningScene file not found"):
        load_moveit_scene(tmp_path / "nope.yaml")
    p = write(tmp_path, "group_name: [unclosed\n", "request.yaml")
    with pytest.raises(SceneError, match=r"request.yaml: line \d+, column \d+: not valid YAML"):
        load_moveit_request(p)


def test_normalize_planner_id() -> None:
    assert normalize_planner_id("panda_arm[RRTConnectkConfigDefault]") == "RRTConnect"
    assert normalize_planner_id("geometric::PRM") == "PRM"
    assert normalize_planner_id("BKPIECEGood") == "BKPIECEGood"
    assert normalize_planner_id("") == ""


@pytest.mark.parametrize("pid, name", [
    ("BKPIECEGood", "BKPIECE1"), ("RRTConnectkConfigDefault", "RRTConnect"), ("geometric::PRM", "PRM"),
    ("panda_arm[RRTstarkConfigDefault]", "RRTstar"), ("KPIECEkConfigDefault", "KPIECE1"),
    ("PRMstarkConfigDefault", "PRMstar"), ("LBKPIECEkConfigDefault", "LBKPIECE1"), ("", "RRTConnect"),
    ("SBLkConfigDefault", "RRTConnect"),  # no SBL here: the default, with a note saying so
])
def test_planner_id_maps_to_the_planner_it_names(pid: str, name: str) -> None:
    from manipplan.scene.moveit import planner_for_id

    got, note = planner_for_id(pid)
    assert got == name
    assert ("names no planner" in note) == (pid == "SBLkConfigDefault")
