"""Bad input of every kind: a clear, specific error (file, key path, value, what was expected).

CLI cases run ``python -m manipplan.cli`` in subprocesses (two at a time): exit code 2 for bad
input (one readable line, no traceback, no output file left behind), exit code 1 with the
evidence for infeasible starts/goals (planning outcomes, not input errors). The table of
messages in docs/errors.md is taken from these cases.
"""

from __future__ import annotations

import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from manipplan.errors import ManipplanError, PlanningError, RobotError, SceneError

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
MBM_SET = Path(os.environ.get("MANIPPLAN_MBM") or REPO.parent / "shared" / "mbm") / "panda" / "table_pick"


def _panda_urdf() -> str:
    from manipplan.robot import example_robot_data_share

    return str(example_robot_data_share() / "example-robot-data/robots/panda_description/urdf/panda.urdf")


PANDA_URDF = _panda_urdf()
READY = "[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]"
OK = "robot: panda\nstart: ready\ngoal: [0.3, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]\nplanner: {time_limit: 0.5}\n"
URDF_1DOF = """<robot name="one"><link name="base"/><link name="l1"><collision><geometry>{geom}</geometry></collision>
</link><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>"""
ROBOT_1DOF = "robot: {urdf: r.urdf}\nstart: [0.0]\ngoal: [0.5]\nplanner: {time_limit: 0.5}\n"


def _moveit_files(mutate_scene=None, mutate_request=None) -> dict[str, str]:
    import yaml

    sc = yaml.safe_load((MBM_SET / "scene0001.yaml").read_text())
    rq = yaml.safe_load((MBM_SET / "request0001.yaml").read_text())
    if mutate_scene:
        mutate_scene(sc)
    if mutate_request:
        mutate_request(rq)
    return {"ms.yaml": yaml.safe_dump(sc), "mr.yaml": yaml.safe_dump(rq)}


def _drop_goal_joints(rq: dict) -> None:
    rq["goal_constraints"][0]["joint_constraints"] = rq["goal_constraints"][0]["joint_constraints"][:5]


def _cone(sc: dict) -> None:
    sc["world"]["collision_objects"][0]["primitives"][0]["type"] = "pyramid"


@dataclass
class Case:
    """One CLI invocation: files written into a fresh folder ($D), arguments, expectations."""

    files: dict[str, str]
    args: list[str]
    code: int
    needles: list[str]  # all must appear in stderr (or stdout with --quiet for exit 1)
    outputs: bool = True  # add --json/--csv/--html to check that nothing is left behind
    needs_mbm: bool = False
    extra: dict[str, object] = field(default_factory=dict)


CASES: dict[str, Case] = {
    # ---- scene.yaml
    "empty_file": Case({"s.yaml": "# nothing\n"}, ["plan", "$D/s.yaml"], 2, ["s.yaml", "the scene file is empty"]),
    "not_yaml": Case({"s.yaml": "robot: [panda\nstart: ready\n"}, ["plan", "$D/s.yaml"], 2,
                     ["s.yaml: line 2, column 6: not valid YAML", "did not find expected ',' or ']'"]),
    "yaml_wrong_type": Case({"s.yaml": "- robot: panda\n- start: ready\n"}, ["plan", "$D/s.yaml"], 2,
                            ["expected a mapping of scene keys", "got list"]),
    "unknown_key": Case({"s.yaml": OK + "planer: {name: PRM}\n"}, ["plan", "$D/s.yaml"], 2,
                        ["planer: unknown key 'planer'; did you mean 'planner'?", "allowed here:"]),
    "wrong_length_size": Case({"s.yaml": OK + "obstacles:\n  - {name: b, type: box, size: [0.1, 0.2]}\n"},
                              ["plan", "$D/s.yaml"], 2,
                              ["obstacles[0].size: expected 3 full extents [x, y, z]", "(got [0.1, 0.2])"]),
    "wrong_length_start": Case({"s.yaml": "robot: panda\nstart: [0.0, 0.1]\ngoal: ready\n"}, ["plan", "$D/s.yaml"], 2,
                               ["start: expected 7 values in group order (panda_joint1", "(got [0.0, 0.1])"]),
    "nan": Case({"s.yaml": "robot: panda\nstart: [.nan, 0, 0, -2, 0, 1.5, 0.7]\ngoal: ready\n"},
                ["plan", "$D/s.yaml"], 2, ["start[0]: expected a finite number, not NaN or infinity (got .nan)"]),
    "inf": Case({"s.yaml": OK + "obstacles:\n  - {name: b, type: sphere, radius: .inf}\n"}, ["plan", "$D/s.yaml"],
                2, ["obstacles[0].radius: expected a finite number", "(got .inf)"]),
    "huge_integer": Case({"s.yaml": OK + "padding: 1" + "0" * 400 + "\n"}, ["plan", "$D/s.yaml"], 2,
                         ["padding: expected a finite number; this integer is too large",
                          "(got an integer of about 400 digits)"]),
    "huge_seed": Case({"s.yaml": OK.replace("{time_limit: 0.5}", "{seed: 99999999999}")}, ["plan", "$D/s.yaml"], 2,
                      ["planner.seed: expected a seed in 0 .. 4294967295"]),
    "zero_time_limit_file": Case({"s.yaml": OK.replace("time_limit: 0.5", "time_limit: 0")}, ["plan", "$D/s.yaml"],
                                 2, ["planner.time_limit: expected a number > 0 (got 0)"]),
    "negative_time_limit_flag": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--time-limit", "-1"], 2,
                                     ["--time-limit must be > 0"]),
    "unknown_named_state": Case({"s.yaml": "robot: panda\nstart: ready\ngoal: raedy\n"}, ["plan", "$D/s.yaml"], 2,
                                ["goal: robot 'panda' has no named state 'raedy'; did you mean 'ready'?"]),
    "unknown_joint": Case({"s.yaml": "robot: panda\nstart: {panda_joint9: 0.0}\ngoal: ready\n"},
                          ["plan", "$D/s.yaml"], 2, ["start.panda_joint9: unknown joint 'panda_joint9'"]),
    "joint_value_wrong_type": Case({"s.yaml": "robot: panda\nstart: ready\ngoal: {panda_joint1: [0.1]}\n"},
                                   ["plan", "$D/s.yaml"], 2, ["goal.panda_joint1: expected a number (got [0.1])"]),
    "mesh_missing": Case({"s.yaml": OK + "obstacles:\n  - {name: bowl, type: mesh, path: meshes/bowl.stl}\n"},
                         ["plan", "$D/s.yaml"], 2,
                         ["obstacles[0].path: mesh of 'bowl': file not found", "meshes/bowl.stl"]),
    "mesh_not_a_mesh": Case({"s.yaml": OK + "obstacles:\n  - {name: bowl, type: mesh, path: notes.txt}\n",
                             "notes.txt": "not a mesh\n"}, ["plan", "$D/s.yaml"], 2,
                            ["obstacles[0].path: obstacle 'bowl': cannot load mesh", "notes.txt"]),
    "mesh_nan_vertex": Case({"s.yaml": OK + "obstacles:\n  - {name: bowl, type: mesh, path: bowl.obj}\n",
                             "bowl.obj": "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 nan\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n"},
                            ["plan", "$D/s.yaml"], 2,
                            ["obstacles[0].path: obstacle 'bowl'", "bowl.obj has vertices that are not finite numbers"]),
    "mesh_path_nul_byte": Case({"s.yaml": OK + 'obstacles:\n  - {name: m, type: mesh, path: "a\\0b.stl"}\n'},
                               ["plan", "$D/s.yaml"], 2, ["obstacles[0].path", "not a usable file path"]),
    # ---- planning outcomes: exit 1 with the evidence
    "start_out_of_limits": Case({"s.yaml": "robot: panda\nstart: [5.0, 0, 0, -2.0, 0, 1.5, 0.7]\ngoal: ready\n"},
                                ["plan", "$D/s.yaml", "--quiet"], 1,
                                ["invalid_start", "panda_joint1=5.0000 outside [-2.8973, 2.8973]"], outputs=False),
    "goal_out_of_limits": Case({"s.yaml": "robot: panda\nstart: ready\ngoal: [0, 0, 0, 0.5, 0, 1.5, 0.7]\n"},
                               ["plan", "$D/s.yaml", "--quiet"], 1,
                               ["invalid_goal", "panda_joint4=0.5000 outside [-3.0718, -0.0698]"], outputs=False),
    "unreachable_pose_goal": Case(
        {"s.yaml": "robot: panda\nstart: ready\ngoal: {position: [2.5, 0, 0.5], rpy: [3.14159, 0, 0]}\n"
                   "planner: {time_limit: 0.3}\n"}, ["plan", "$D/s.yaml", "--quiet"], 1,
        ["no_ik_solution", "no IK solution for the pose goal of panda_hand: best position error", "mm (tolerance"],
        outputs=False),
    # ---- robots: URDF, SRDF, robot configs, meshes
    "urdf_not_xml": Case({"s.yaml": ROBOT_1DOF, "r.urdf": "this is not XML"}, ["plan", "$D/s.yaml"], 2,
                         ["robot: URDF", "r.urdf is not valid XML: syntax error: line 1, column 0"]),
    "urdf_no_links": Case({"s.yaml": ROBOT_1DOF, "r.urdf": '<robot name="x"></robot>'}, ["plan", "$D/s.yaml"], 2,
                          ["r.urdf has no <link> elements"]),
    "urdf_no_movable_joints": Case(
        {"s.yaml": ROBOT_1DOF, "r.urdf": '<robot name="x"><link name="a"/><link name="b"/><joint name="j" '
                                         'type="fixed"><parent link="a"/><child link="b"/></joint></robot>'},
        ["plan", "$D/s.yaml"], 2, ["has no movable joints (only fixed ones)"]),
    "urdf_mesh_missing": Case({"s.yaml": ROBOT_1DOF, "r.urdf": URDF_1DOF.format(geom='<mesh filename="gone.stl"/>')},
                              ["plan", "$D/s.yaml"], 2,
                              ["link 'l1' collision[0] mesh 'gone.stl': file not found (looked in:"]),
    "urdf_mesh_not_a_mesh": Case(
        {"s.yaml": ROBOT_1DOF, "r.urdf": URDF_1DOF.format(geom='<mesh filename="notes.txt"/>'), "notes.txt": "x"},
        ["plan", "$D/s.yaml"], 2, ["cannot load the collision geometry", "notes.txt", "is every collision mesh"]),
    "robot_config_urdf_missing": Case({"s.yaml": "robot: $D/c.yaml\nstart: [0]\ngoal: [0]\n",
                                       "c.yaml": "name: c\nurdf: gone.urdf\n"}, ["plan", "$D/s.yaml"], 2,
                                      ["URDF of robot 'c' (robot config", "c.yaml): file not found:", "gone.urdf"]),
    "robot_config_bad_value": Case({"s.yaml": "robot: $D/c.yaml\nstart: [0]\ngoal: [0]\n",
                                    "c.yaml": f"name: c\nurdf: {PANDA_URDF}\ndefault_acceleration_limit: .nan\n"},
                                   ["plan", "$D/s.yaml"], 2,
                                   ["c.yaml: default_acceleration_limit: expected a positive number, got nan"]),
    "srdf_unknown_link": Case(
        {"s.yaml": f"robot: {{urdf: {PANDA_URDF}, srdf: x.srdf, group: arm}}\nstart: {READY}\ngoal: {READY}\n",
         "x.srdf": '<robot name="p"><group name="arm"><chain base_link="panda_link0" tip_link="panda_ghost"/>'
                   "</group></robot>"}, ["plan", "$D/s.yaml"], 2,
        ["x.srdf: group 'arm' chain names link 'panda_ghost', which the URDF", "lacks"]),
    "srdf_group_without_joints": Case(
        {"s.yaml": f"robot: {{urdf: {PANDA_URDF}, srdf: x.srdf, group: arm}}\nstart: {READY}\ngoal: {READY}\n",
         "x.srdf": '<robot name="p"><group name="arm"></group></robot>'}, ["plan", "$D/s.yaml"], 2,
        ["the planning group (SRDF group 'arm') has no movable joints; movable joints of the URDF: panda_joint1"]),
    "srdf_state_without_value": Case(
        {"s.yaml": f"robot: {{urdf: {PANDA_URDF}, srdf: x.srdf, group: arm}}\nstart: {READY}\ngoal: {READY}\n",
         "x.srdf": '<robot name="p"><group name="arm"><joint name="panda_joint1"/></group><group_state name="s" '
                   'group="arm"><joint name="panda_joint1" value=""/></group_state></robot>'},
        ["plan", "$D/s.yaml"], 2, ["group_state 's' joint 'panda_joint1' has a non-numeric value ''"]),
    # ---- MoveIt files
    "moveit_group_joints_mismatch": Case(
        _moveit_files(mutate_request=_drop_goal_joints) if MBM_SET.is_dir() else {},
        ["plan", "--moveit-scene", "$D/ms.yaml", "--moveit-request", "$D/mr.yaml"], 2,
        ["mr.yaml: goal_constraints[0].joint_constraints: joints do not match group 'panda_arm'",
         "missing: panda_joint6, panda_joint7"], needs_mbm=True),
    "moveit_unknown_shape_type": Case(
        _moveit_files(mutate_scene=_cone) if MBM_SET.is_dir() else {},
        ["plan", "--moveit-scene", "$D/ms.yaml", "--moveit-request", "$D/mr.yaml"], 2,
        ["ms.yaml: world.collision_objects[0].primitives[0].type: expected a primitive type box|sphere|cylinder",
         "(got 'pyramid')"], needs_mbm=True),
    "moveit_wrong_robot": Case(
        _moveit_files() if MBM_SET.is_dir() else {},
        ["plan", "--moveit-scene", "$D/ms.yaml", "--moveit-request", "$D/mr.yaml", "--robot", "ur5"], 2,
        ["unknown joints", "in no part of robot 'ur5'", "Is the robot (--robot) right?"], needs_mbm=True),
    # ---- CLI flags
    "json_into_missing_folder": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--json", "$D/no/such/dir/o.json"], 2,
                                     ["--json", "no/such/dir/o.json: the folder", "does not exist"]),
    "json_unwritable": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--json", "/proc/manipplan-o.json"], 2,
                            ["--json /proc/manipplan-o.json: cannot create a file in /proc"]),
    "json_overwrites_input": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--json", "$D/s.yaml"], 2,
                                  ["is the scene file; writing it would overwrite the input"], outputs=False),
    "rate_zero": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--rate", "0"], 2, ["--rate must be > 0"]),
    "param_without_equals": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--param", "range"], 2,
                                 ["--param expects NAME=VALUE (e.g. range=0.5), got 'range'"]),
    "param_given_twice": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--param", "range=1", "--param", "range=2"], 2,
                              ["--param range given twice"]),
    "unknown_planner_param_flag": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--param", "rnage=0.5"], 2,
                                       ["planner RRTConnect has no parameter 'rnage'; did you mean 'range'?"]),
    "unknown_planner_param_file": Case({"s.yaml": OK.replace("{time_limit: 0.5}", "{params: {rnage: 0.5}}")},
                                       ["plan", "$D/s.yaml"], 2,
                                       ["s.yaml: planner.params: planner RRTConnect has no parameter 'rnage'"]),
    "bad_planner_param_value": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--param", "range=far"], 2,
                                    ["planner RRTConnect parameter 'range': expected a number", "got 'far'"]),
    "unknown_planner": Case({"s.yaml": OK}, ["plan", "$D/s.yaml", "--planner", "RRTConect"], 2,
                            ["unknown planner 'RRTConect'. Did you mean 'RRTConnect'?"]),
    # ---- benchmark suites
    "suite_bad_type": Case({"suite.yaml": f"problems: [{{path: {REPO / 'scenes' / 'panda_table.yaml'}, set: [a]}}]\n"},
                           ["bench", "--suite", "$D/suite.yaml", "--db", "$D/r.db"], 2,
                           ["suite.yaml: problems[0]: set: expected a non-empty string, got list"], outputs=False),
    "suite_unknown_key": Case({"suite.yaml": "problem: []\n"}, ["bench", "--suite", "$D/suite.yaml"], 2,
                              ["suite.yaml: problem: unknown key 'problem'; did you mean 'problems'?"],
                              outputs=False),
}


@dataclass
class Ran:
    code: int
    stdout: str
    stderr: str
    folder: Path
    files_before: set[str]


def _run_case(name: str, case: Case, root: Path) -> Ran:
    d = root / name
    d.mkdir()
    for fn, text in case.files.items():
        (d / fn).write_text(text.replace("$D", str(d)))
    args = [a.replace("$D", str(d)) for a in case.args]
    if case.outputs:
        args += ["--json", str(d / "out.json"), "--csv", str(d / "out.csv"), "--html", str(d / "out.html")] \
            if "--json" not in args else ["--csv", str(d / "out.csv")]
    before = {p.name for p in d.iterdir()}
    p = subprocess.run([PY, "-m", "manipplan.cli", *args], capture_output=True, text=True, cwd=d, timeout=120)
    return Ran(p.returncode, p.stdout, p.stderr, d, before)


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Ran]:
    root = tmp_path_factory.mktemp("hardening")
    todo = {n: c for n, c in CASES.items() if not (c.needs_mbm and not MBM_SET.is_dir())}
    with ThreadPoolExecutor(max_workers=2) as pool:  # two shared cores
        futures = {n: pool.submit(_run_case, n, c, root) for n, c in todo.items()}
        return {n: f.result() for n, f in futures.items()}


@pytest.mark.parametrize("name", list(CASES))
def test_cli_bad_input(name: str, cli_runs: dict[str, Ran]) -> None:
    case = CASES[name]
    if name not in cli_runs:
        pytest.skip("MotionBenchMaker problems (../shared/mbm) not present")
    r = cli_runs[name]
    text = r.stderr + r.stdout
    assert r.code == case.code, (r.code, r.stdout, r.stderr)
    assert "Traceback" not in text
    for needle in case.needles:
        assert needle in text, (needle, text)
    if case.code == 2:
        if not case.args[0] == "bench":
            # one readable error line, and no report: nothing was planned
            assert r.stderr.startswith("manipplan: error: ") and len(r.stderr.strip().splitlines()) == 1, r.stderr
            assert r.stdout == "", r.stdout
        # no output file and no temporary file left behind
        assert {p.name for p in r.folder.iterdir()} == r.files_before


def test_documented_table_matches_the_cases() -> None:
    """docs/errors.md lists every CLI case of this file by name."""
    doc = (REPO / "docs" / "errors.md").read_text()
    missing = [n for n in CASES if f"`{n}`" not in doc]
    assert not missing, missing


# ------------------------------------------------------------------------------ Python API


@pytest.fixture(scope="module")
def panda():
    from manipplan.robot import Robot

    return Robot.load("panda")


@pytest.mark.parametrize(
    ("kwargs", "exc", "needle"),
    [
        ({"goal": "nowhere"}, RobotError, "no named state 'nowhere'"),
        ({"start": [math.nan] * 7}, RobotError, "start: joint values must be finite numbers; got panda_joint1=nan"),
        ({"goal": [0.0, 0.1]}, RobotError, "goal: expected 7 values"),
        ({"goal": {"panda_joint1": "x"}}, RobotError, "goal: joint 'panda_joint1': expected a number, got 'x'"),
        ({"goal": object()}, RobotError, "goal: expected a named state, {joint: value} or 7 numbers"),
        ({"goal": True}, RobotError, "goal: expected joint values"),
        ({"world": "table"}, PlanningError, "plan(): world must be a manipplan.scene.Scene, got str"),
        ({"planner": 3}, PlanningError, "plan(): planner must be a planner name"),
        ({"params": "range=1"}, PlanningError, "plan(): params must be a mapping"),
        ({"params": {"range": math.inf}}, PlanningError, "planner parameter 'range': expected a finite number"),
        ({"time_limit": 0}, PlanningError, "planner setting time_limit must be a positive number, got 0"),
        ({"seed": -1}, PlanningError, "planner setting seed must be an integer in 0 .. 4294967295"),
        ({"independent_check": "no"}, PlanningError, "plan(): independent_check must be True or False"),
        ({"velocity_scaling": 1.5}, PlanningError, "velocity_scaling must be in (0, 1]"),
        ({"planner": "LIN", "params": {"max_joint_step": "abc"}}, PlanningError,
         "planner LIN parameter 'max_joint_step': expected a number > 0"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_api_wrong_arguments(panda, kwargs, exc, needle) -> None:
    import manipplan

    args = {"robot": panda, "start": "ready", "goal": [0.3, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
            "time_limit": 0.5, **kwargs}
    with pytest.raises(exc) as info:
        manipplan.plan(**args)
    assert needle in str(info.value)


def test_api_scene_argument_types(tmp_path: Path) -> None:
    import manipplan

    with pytest.raises(PlanningError, match=r"plan\(\): scene must be a scene.yaml path or a SceneSpec, got int"):
        manipplan.plan(5)
    with pytest.raises(PlanningError, match="robot must be"):
        manipplan.plan(robot=1.5, start="ready", goal="ready")
    with pytest.raises(SceneError, match="scene file not found"):
        manipplan.plan(tmp_path / "missing.yaml")
    with pytest.raises(RobotError, match="Robot.load: expected a registry name"):
        from manipplan.robot import Robot

        Robot.load(None)  # type: ignore[arg-type]
    with pytest.raises(RobotError, match="robot override fixed_joints"):
        Robot.load("panda", fixed_joints=[1, 2])


def test_robot_config_values_are_typed(tmp_path: Path) -> None:
    from manipplan.registry import load_robot_spec

    cfg = tmp_path / "c.yaml"
    for text, needle in [
        ("", "is empty"),
        ("urdf: x.urdf\nhome: {a: 1}\n", "home: expected a non-empty string, got dict"),
        ("urdf: x.urdf\n5: 1\n", "5: unknown key"),
        ("urdf: x.urdf\nvelocity_limits: {j1: -1}\n", "velocity_limits.j1: expected a positive number, got -1"),
        ("urdf: x.urdf\nnamed_states: {ready: {j1: .inf}}\n", "named_states.ready.j1: expected a finite number"),
        ("urdf: x.urdf\nchain: {base: a, tip: [b]}\n", "chain.tip: expected a non-empty string"),
        ("urdf: x.urdf\npackage_dirs: x\n", "package_dirs: expected a list of folder paths"),
        ("urdf: [x]\n", "urdf: required: a URDF path or package:// URI (got ['x'])"),
    ]:
        cfg.write_text(text)
        with pytest.raises(RobotError) as info:
            load_robot_spec(cfg)
        assert needle in str(info.value) and str(cfg) in str(info.value)
    with pytest.raises(RobotError, match="is a directory"):
        load_robot_spec(tmp_path)


def test_yaml_edge_cases_are_scene_errors(tmp_path: Path) -> None:
    from manipplan.scene import load_scene, parse_scene

    f = tmp_path / "s.yaml"
    for text, needle in [
        ("? [a, b]\n: 1\n", "found a list as a mapping key"),
        ("robot: panda\nstart: ready\ngoal: ready\npadding: " + "9" * 5000 + "\n", "more than 4300 digits"),
        ("!!python/object/apply:os.system ['true']\n", "could not determine a constructor"),
    ]:
        f.write_text(text)
        with pytest.raises(SceneError, match=re.escape(needle)):
            load_scene(f)
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.type: unknown shape type"):
        parse_scene({"robot": "panda", "start": "ready", "goal": "ready",
                     "obstacles": [{"name": "a", "type": ["box"], "size": [1, 1, 1]}]})
    with pytest.raises(SceneError, match="name: expected text of valid Unicode characters"):
        parse_scene({"robot": "panda", "start": "ready", "goal": "ready", "name": "\udc80"})
    # a quaternion with huge components is normalised, not turned into zeros
    spec = parse_scene({"robot": "panda", "start": "ready", "goal": "ready", "obstacles": [
        {"name": "s", "type": "sphere", "radius": 0.1, "pose": {"quat_xyzw": [1e300, 0, 0, 1e300]}}]})
    np.testing.assert_allclose(spec.scene.obstacles[0].pose.quat_xyzw, [2 ** -0.5, 0, 0, 2 ** -0.5])


def test_moveit_request_negative_tolerance() -> None:
    from manipplan.scene import motion_plan_request_from_dict

    rq = {"group_name": "panda_arm", "goal_constraints": [{"joint_constraints": [
        {"joint_name": "panda_joint1", "position": 0.0, "tolerance_above": -0.1, "tolerance_below": 0.1}]}]}
    with pytest.raises(SceneError, match=r"joint_constraints\[0\]\.tolerance_above: expected a tolerance >= 0"):
        motion_plan_request_from_dict(rq, source="r.yaml")
    rq["goal_constraints"][0]["joint_constraints"][0]["position"] = 10 ** 400
    with pytest.raises(SceneError, match="this integer is too large"):
        motion_plan_request_from_dict(rq, source="r.yaml")


def test_one_dof_robot_plans(tmp_path: Path) -> None:
    """A 1-DOF URDF (its 6x1 Jacobian comes back from eigenpy as a vector) plans end to end."""
    import manipplan

    (tmp_path / "r.urdf").write_text(URDF_1DOF.format(geom='<box size="0.1 0.1 0.1"/>'))
    (tmp_path / "s.yaml").write_text(ROBOT_1DOF)
    out = manipplan.plan(tmp_path / "s.yaml")
    assert out.ok, out.message
    assert out.problem.robot.jacobian(np.array([0.2])).shape == (6, 1)


def test_every_error_is_a_manipplan_error() -> None:
    from manipplan.bench import BenchError
    from manipplan.singularity import SingularityError

    for cls in (RobotError, SceneError, PlanningError, BenchError, SingularityError):
        assert issubclass(cls, ManipplanError)


# ------------------------------------------------------------------------------ benchmark interruption


def test_interrupted_bench_keeps_every_finished_run(tmp_path: Path) -> None:
    """SIGTERM (like Ctrl-C) mid-batch: exit 130, every run the batch reported as recorded is in the
    database and the OMPL logs are written; --resume then runs only what is missing.
    (tests/test_bench.py covers SIGKILL + resume; this covers the graceful path.)"""
    db = tmp_path / "r.db"
    scene = REPO / "scenes" / "panda_table.yaml"
    args = [PY, "-m", "manipplan.bench", str(scene), "--planners", "RRTConnect", "--runs", "8", "--time-limit",
            "0.2", "--simplify-time-limit", "0.1", "--db", str(db), "--no-report", "--workers", "1"]
    # tests/bench_driver.py: the same command, printing a line per committed run (read 2, no polling)
    driver = [PY, str(Path(__file__).with_name("bench_driver.py")), *args[3:]]
    proc = subprocess.Popen(driver, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        n = 0
        for line in proc.stdout:  # blocks until the next line (EOF: the batch ended)
            n += line.startswith("recorded ")
            if n == 2:
                break
        assert n == 2 and proc.poll() is None, "the batch ended before it could be interrupted"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    m = re.search(r"interrupted: (\d+) runs recorded this time", err)
    assert m, err
    rows = sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert rows == int(m.group(1)) >= 2  # nothing the batch counted as finished was lost
    logs = list((tmp_path / "r_logs").glob("*.log"))
    assert logs and f"{rows} runs" in logs[0].read_text()
    done = subprocess.run([*args, "--resume", "-q"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 8


def test_scene_and_settings_bounds_agree(tmp_path: Path) -> None:
    from manipplan.planning import problem
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import parse_scene
    from manipplan.scene import spec as scene_spec

    assert (scene_spec.SEED_MAX, scene_spec.TIME_LIMIT_MAX) == (problem.SEED_MAX, problem.TIME_LIMIT_MAX)
    # simplify_time_limit: 0 is documented as allowed in scene files; the settings accept it too
    spec = parse_scene({"robot": "panda", "start": "ready", "goal": "ready",
                        "planner": {"simplify_time_limit": 0}}, source=tmp_path / "s.yaml")
    assert problem_from_spec(spec).settings.simplify_time_limit == 0
