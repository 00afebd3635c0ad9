"""CLI: every command and exit code, error messages without tracebacks, the JSON schema."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DEMO = str(REPO / "scenes" / "panda_table.yaml")


def run(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "manipplan.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    p = run("plan", DEMO, "--json", str(d / "o.json"), "--csv", str(d / "o.csv"), "--rate", "50")
    return p, d


def test_plan_demo_prints_report_and_exits_0(planned):
    p, _ = planned
    assert p.returncode == 0, p.stderr
    for field in ("status", "solved", "planner", "C-space", "collision", "simplification", "timing",
                  "trapezoidal", "saving", "singularity", "clearance", "manipulability"):
        assert field in p.stdout, field
    assert "Traceback" not in p.stderr


def test_json_output_matches_schema_and_trajectory(planned):
    import jsonschema

    _, d = planned
    doc = json.loads((d / "o.json").read_text())
    schema = json.loads((REPO / "docs" / "plan-result.schema.json").read_text())
    jsonschema.validate(doc, schema)
    assert doc["status"] == "solved" and doc["solved"] is True
    tr = doc["trajectory"]
    q, qd = np.array(tr["q"]), np.array(tr["qd"])
    assert q.shape[1] == len(doc["joint_names"]) == 7
    assert tr["rate_hz"] == 50 and abs(tr["t"][1] - tr["t"][0] - 0.02) < 1e-9
    vmax = np.array(doc["limits"]["velocity"])
    assert np.all(np.abs(qd) <= vmax * (1 + 1e-3))
    np.testing.assert_allclose(q[0], doc["path"][0], atol=1e-9)
    np.testing.assert_allclose(q[-1], doc["path"][-1], atol=1e-6)
    assert doc["report"]["time_parameterization"]["duration_s"] <= doc["report"]["time_parameterization"]["trapezoidal_duration_s"]


def test_csv_output(planned):
    _, d = planned
    lines = (d / "o.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[0] == "t" and header[1] == "q_panda_joint1" and header[8] == "qd_panda_joint1"
    assert len(header) == 1 + 3 * 7
    assert len(lines) > 10


def test_help_version_and_listing_commands():
    assert run("--help").returncode == 0
    for cmd in ("plan", "check", "robots", "planners"):
        h = run(cmd, "--help")
        assert h.returncode == 0 and "usage" in h.stdout
    v = run("--version")
    assert v.returncode == 0 and "manipplan" in v.stdout
    r = run("robots")
    assert r.returncode == 0 and "panda" in r.stdout and "kinova" in r.stdout
    pl = run("planners")
    assert pl.returncode == 0 and "RRTConnect" in pl.stdout and "BITstar" in pl.stdout


def test_no_command_is_usage_error():
    assert run().returncode == 2


def test_check_command_valid_and_colliding(tmp_path):
    ok = run("check", DEMO)
    assert ok.returncode == 0 and "start and goal valid" in ok.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "robot: panda\nstart: ready\ngoal: ready\nobstacles:\n"
        "  - {name: Shelf2, type: box, size: [0.2, 0.2, 0.2], pose: {position: [0.307, 0.0, 0.59]}}\n")
    p = run("check", str(bad))
    assert p.returncode == 1
    assert "invalid_start" in p.stdout and "Shelf2" in p.stdout and "panda_hand" in p.stdout


def test_plan_exit_1_with_status_on_invalid_start(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "robot: panda\nstart: ready\ngoal: ready\nobstacles:\n"
        "  - {name: Shelf2, type: box, size: [0.2, 0.2, 0.2], pose: {position: [0.307, 0.0, 0.59]}}\n")
    js = tmp_path / "o.json"
    p = run("plan", str(bad), "--json", str(js), "--csv", str(tmp_path / "o.csv"))
    assert p.returncode == 1
    assert "invalid_start" in p.stderr and "Shelf2" in p.stderr and "Traceback" not in p.stderr
    doc = json.loads(js.read_text())
    assert doc["status"] == "invalid_start" and doc["solved"] is False and doc["trajectory"] is None
    assert not (tmp_path / "o.csv").exists()  # no trajectory, no CSV


def test_plan_unreachable_pose_goal_exit_1(tmp_path):
    f = tmp_path / "far.yaml"
    f.write_text("robot: panda\nstart: ready\ngoal: {position: [2.5, 0.0, 0.5], quat_xyzw: [1, 0, 0, 0]}\n"
                 "planner: {time_limit: 0.3}\n")
    p = run("plan", str(f), "--quiet")
    assert p.returncode == 1 and "no_ik_solution" in p.stdout


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("", "empty"),
        ("robot: panda\nstart: ready\ngoal: ready\nobstacles:\n  - {name: b, type: box, size: [1, 1]}\n", "obstacles[0].size"),
        ("robot: pandaa\nstart: ready\ngoal: ready\n", "pandaa"),
        ("robot: panda\nstart: readyy\ngoal: ready\n", "readyy"),
        ("robot: panda\nstart: {panda_joint9: 0}\ngoal: ready\n", "panda_joint9"),
        ("robot: panda\nstart: ready\ngoal: ready\nobstacls: []\n", "obstacles"),
        ("robot: [panda\n", "line"),
    ],
)
def test_bad_input_exit_2_one_clear_line(tmp_path, content, needle):
    f = tmp_path / "s.yaml"
    f.write_text(content)
    p = run("plan", str(f))
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    assert needle in p.stderr and str(f) in p.stderr
    assert len(p.stderr.strip().splitlines()) <= 2


def test_usage_errors_exit_2(tmp_path):
    assert run("plan").returncode == 2
    assert run("plan", DEMO, "--time-limit", "0").returncode == 2
    assert run("plan", DEMO, "--time-limit", "abc").returncode == 2
    assert run("plan", str(tmp_path / "missing.yaml")).returncode == 2
    p = run("plan", DEMO, "--planner", "RRTConect")
    assert p.returncode == 2 and "Did you mean 'RRTConnect'" in p.stderr


def test_debug_shows_traceback(tmp_path):
    p = run("--debug", "plan", str(tmp_path / "missing.yaml"))
    assert p.returncode != 0 and "Traceback" in p.stderr


def test_moveit_pair_form(mbm_dir, tmp_path):
    d = mbm_dir / "panda" / "table_pick"
    js = tmp_path / "o.json"
    p = run("plan", "--moveit-scene", str(d / "scene0001.yaml"), "--moveit-request", str(d / "request0001.yaml"),
            "--robot", "panda", "--time-limit", "2", "--quiet", "--json", str(js))
    assert p.returncode == 0, p.stdout + p.stderr
    assert json.loads(js.read_text())["solved"] is True


def test_independent_check_keeps_the_certified_path_label(tmp_path):
    """--independent-check re-checks the certified path with python-fcl: the checks list says
    both (the certified proof and the independent dense check), not a dense coal check."""
    js = tmp_path / "o.json"
    p = run("plan", "scenes/panda_table.yaml", "--independent-check", "--json", str(js), "--quiet")
    assert p.returncode == 0, p.stderr
    checks = json.loads(js.read_text())["report"]["collision_checking"]["validation"]["checks"]
    assert any(c.startswith("path: certified free") for c in checks), checks
    assert any(c.startswith("path: independent fcl check") for c in checks), checks
    assert not any(c.startswith("path: coal at") for c in checks), checks
