"""Reports that never overstate: each fix asserted on the text or JSON field it produces."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipplan.api import plan
from manipplan.report import build_report, to_json_document
from manipplan.report.terminal import _timing_row

REPO = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "manipplan.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=180)


@pytest.fixture(scope="module")
def blocked(tmp_path_factory):
    d = tmp_path_factory.mktemp("blocked")
    r = run("plan", "scenes/planar_2r_blocked.yaml", "--json", str(d / "o.json"))
    return r, json.loads((d / "o.json").read_text())


def test_proven_infeasibility_is_no_path(blocked) -> None:
    r, doc = blocked
    assert r.returncode == 1
    assert doc["status"] == "no_path" and doc["report"]["result"]["status"] == "no_path"
    assert doc["trajectory"] is None and not doc["solved"]
    assert "no_path: GridAstar: no path in the C-space grid" in r.stderr


def test_failed_run_report_shows_only_what_happened(blocked) -> None:
    r, _ = blocked
    out = r.stdout
    assert "simplification" not in out and "— → —" not in out  # nothing was simplified
    assert "certified" not in out and "re-checked" not in out  # no path was checked
    assert "checks passed" not in out
    assert "timing" not in out and "clearance" not in out
    assert "found: no; planning" in out and "waypoints" not in out


def test_piped_output_is_not_cut_at_80_columns(blocked) -> None:
    r, doc = blocked
    lines = r.stdout.splitlines()
    # the whole status message on one line (piped stdout is not a terminal)
    assert any(doc["message"] in line for line in lines), r.stdout
    assert not any(line.strip().startswith("│ ") and line.strip("│ ").startswith("this resolution") for line in lines)


def test_debug_flag_anywhere() -> None:
    missing = "scenes/does_not_exist.yaml"
    plain = run("plan", missing)
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    for args in (("--debug", "plan", missing), ("plan", missing, "--debug"), ("plan", "--debug", missing)):
        r = run(*args)
        assert "Traceback" in r.stderr and "SceneError" in r.stderr, args


def test_quiet_silences_ompl_logging() -> None:
    r = run("plan", "scenes/panda_table.yaml", "--planner", "BITstar", "--time-limit", "1", "--quiet")
    assert "Warning" not in r.stderr + r.stdout and "BITstar.cpp" not in r.stderr
    assert r.stdout.strip().splitlines()[0].split(":")[0] in ("solved", "timeout", "approximate")
    loud = run("plan", "scenes/panda_table.yaml", "--planner", "BITstar", "--time-limit", "1")
    assert "BITstar" in loud.stderr + loud.stdout  # the same run without --quiet does print them


def test_dof_and_joints_are_those_planned() -> None:
    out = plan(REPO / "scenes" / "panda_cspace_pillar.yaml")  # GridAstar, params.joints: 2 of 7
    assert out.ok, out.message
    rep = build_report(out)
    P = rep["problem"]
    assert P["dof"] == 2 and rep["cspace"]["dimension"] == 2
    assert P["joint_names"] == ["panda_joint1", "panda_joint2"]
    assert set(P["held_joints"]) == {f"panda_joint{i}" for i in range(3, 8)}
    assert len(P["group_joint_names"]) == 7
    q = out.trajectory.sample_uniform(100.0)[1]
    assert np.ptp(q[:, 2:], axis=0).max() < 1e-9  # the held joints really do not move


def test_one_clearance_figure_everywhere() -> None:
    out = plan(REPO / "scenes" / "panda_narrow_passage.yaml")
    assert out.ok, out.message
    rep = build_report(out)
    closest = min(k["min_distance_m"] for k in rep["cspace"]["key_obstacles"])
    assert closest == pytest.approx(rep["clearance"]["min_m"], abs=1e-12)
    assert rep["cspace"]["key_obstacles"][0]["name"] in rep["clearance"]["between"]


def test_pose_goal_reports_achieved_error_and_ik_solution(tmp_path: Path) -> None:
    from manipplan.robot import Robot

    src = yaml.safe_load((REPO / "scenes" / "panda_table.yaml").read_text())
    r = Robot.load("panda")
    q_goal = r.q_from_dict(src["goal"])
    T = r.fk_se3(q_goal)
    from scipy.spatial.transform import Rotation

    quat = Rotation.from_matrix(np.asarray(T.rotation)).as_quat().tolist()
    src["goal"] = {"position": np.asarray(T.translation).tolist(), "quat_xyzw": quat,
                   "position_tolerance": 0.002, "orientation_tolerance": 0.02}
    p = tmp_path / "pose.yaml"
    p.write_text(yaml.safe_dump(src))
    out = plan(p)
    assert out.ok, out.message
    g = build_report(out)["problem"]["goal"]
    assert g["type"] == "pose"
    assert 0 <= g["ik_solution_index"] < len(out.problem.q_goals)
    assert np.allclose(out.problem.q_goals[g["ik_solution_index"]], g["ik_solution"], atol=1e-6)
    # the reported errors are the end of the trajectory against the target, within tolerance
    assert 0.0 <= g["position_error_m"] <= 0.002 and 0.0 <= g["orientation_error_rad"] <= 0.02
    q_end = out.trajectory.sample(out.trajectory.duration)[0]
    T_end = r.fk_se3(q_end)
    assert g["position_error_m"] == pytest.approx(np.linalg.norm(np.asarray(T_end.translation) - T.translation),
                                                  abs=1e-9)
    from rich.console import Console

    from manipplan.report.terminal import render_terminal

    con = Console(record=True, width=400)
    render_terminal(build_report(out), console=con)
    text = con.export_text()
    assert f"reached with IK solution {g['ik_solution_index']} of the goal set" in text
    assert "position error" in text and "orientation error" in text


def test_singularity_row_names_the_configuration() -> None:
    from rich.console import Console

    from manipplan.report.build import _singular_configuration
    from manipplan.report.terminal import render_terminal
    from manipplan.robot import Robot

    ur5 = Robot.load("ur5")
    q = np.array([0.3, -1.2, 1.4, -0.5, 0.02, 0.7])  # wrist_2 (joint 5) at 0: wrist singularity
    conf = _singular_configuration(ur5, q)
    assert [c["joint"] for c in conf] == [ur5.joint_names[4]] and conf[0]["near"] == "0"
    q[2] = np.pi - 0.05  # and the elbow folded at pi
    assert {c["joint"]: c["near"] for c in _singular_configuration(ur5, q)} == {
        ur5.joint_names[2]: "π", ur5.joint_names[4]: "0"}
    out = plan(REPO / "scenes" / "ur5_table.yaml")
    rep = build_report(out)
    rep["singularity"].update(below_threshold=True, kind="wrist", configuration=conf)
    con = Console(record=True, width=400)
    render_terminal(rep, console=con)
    assert f"near wrist singularity ({ur5.joint_names[4]} ≈ 0 (0.020 rad))" in con.export_text()


def test_percentages_say_what_they_are_of() -> None:
    out = plan(REPO / "scenes" / "panda_table.yaml")  # velocity_scaling 0.8, acceleration 0.5
    T = build_report(out)["time_parameterization"]
    row = _timing_row(T, lambda x, u="", nd=3: "—" if x is None else f"{x:.{nd}f}{u}")
    assert f"velocity {T['peak_velocity_pct']:.0f} % of the scaled velocity limit" in row
    assert f"acceleration {T['peak_acceleration_pct']:.0f} % of the scaled acceleration limit" in row
    assert "of the URDF effort limit" in row
    assert T["percent_of"]["torque"] == "the URDF effort limit"
    doc = to_json_document(out, build_report(out))
    assert doc["limits"]["jerk"] is None and T["jerk_limited"] is False
