"""Bad task files: clear errors naming the file and key (did-you-mean), or a failing stage
with its reason; the CLI's exit codes are those of `plan` (0 ok, 1 no valid trajectory, 2 bad
input), without a traceback."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml

from manipplan.cli import main
from manipplan.errors import SceneError
from manipplan.planning.problem import Status
from manipplan.task import load_task, plan_task

ROOT = Path(__file__).resolve().parents[1]
UR5 = ROOT / "scenes" / "tasks" / "ur5_pick_place.yaml"
SECOND_IK = Path(__file__).resolve().parent / "data" / "task_second_ik.yaml"


def _write(tmp_path: Path, data: dict, name: str = "task.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@pytest.fixture
def ur5() -> dict:
    return yaml.safe_load(UR5.read_text())


def _stage(data: dict, name: str) -> dict:
    return next(s for s in data["stages"] if s.get("name") == name)


def test_unknown_object_did_you_mean(tmp_path, ur5):
    _stage(ur5, "pick")["object"] = "bx"
    p = _write(tmp_path, ur5)
    with pytest.raises(SceneError) as e:
        load_task(p)
    msg = str(e.value)
    assert str(p) in msg and "stages[2].object" in msg and "unknown object 'bx'" in msg and "did you mean 'box'" in msg


def test_detach_before_attach(tmp_path, ur5):
    ur5["stages"].insert(0, {"type": "detach", "object": "box"})
    p = _write(tmp_path, ur5)
    with pytest.raises(SceneError, match=r"stages\[0\]\.object: detach before attach: 'box' is not attached"):
        load_task(p)


def test_attach_twice_and_place_without_object(tmp_path, ur5):
    d = copy.deepcopy(ur5)
    d["stages"].insert(3, {"type": "attach", "object": "box", "link": "tool0"})
    with pytest.raises(SceneError, match=r"stages\[3\]\.object: 'box' is already attached"):
        load_task(_write(tmp_path, d))
    d = copy.deepcopy(ur5)
    d["stages"].insert(0, {"type": "move", "place": {"object": "box", "position": [0.4, 0, 0.2], "rpy": [0, 0, 0]}})
    with pytest.raises(SceneError, match=r"stages\[0\]\.place\.object: place needs 'box' in hand"):
        load_task(_write(tmp_path, d))


def test_place_relative_to_unknown_object(tmp_path, ur5):
    _stage(ur5, "lower")["place"]["relative_to"] = "tabel"
    with pytest.raises(SceneError, match=r"stages\[5\]\.place\.relative_to: unknown object 'tabel'; did you mean 'table'"):
        load_task(_write(tmp_path, ur5))


def test_unknown_stage_type_and_keys(tmp_path, ur5):
    d = copy.deepcopy(ur5)
    d["stages"][0]["type"] = "moev"
    with pytest.raises(SceneError, match=r"stages\[0\]\.type: unknown stage type; did you mean 'move'\?"):
        load_task(_write(tmp_path, d))
    d = copy.deepcopy(ur5)
    d["stages"][1]["bye"] = [0, 0, 0.1]
    with pytest.raises(SceneError, match=r"stages\[1\]\.bye: unknown key 'bye'; did you mean 'by'\?"):
        load_task(_write(tmp_path, d))
    d = copy.deepcopy(ur5)
    d["stages"][1]["axes"] = "wrld"
    with pytest.raises(SceneError, match=r"stages\[1\]\.axes: expected 'tool' or 'world'; did you mean 'world'\?"):
        load_task(_write(tmp_path, d))
    d = copy.deepcopy(ur5)
    d["goal"] = "ready"
    with pytest.raises(SceneError, match=r"goal: a task has no goal"):
        load_task(_write(tmp_path, d))
    d = copy.deepcopy(ur5)
    d["stages"][1] = {"type": "lin", "by": [0, 0, 0.1], "pose": {"position": [0, 0, 0], "rpy": [0, 0, 0]}}
    with pytest.raises(SceneError, match=r"stages\[1\]: a lin stage needs a motion: give exactly one of by, pose, place"):
        load_task(_write(tmp_path, d))


def test_robot_names_checked_when_planning(tmp_path, ur5):
    d = copy.deepcopy(ur5)
    d["stages"].insert(0, {"type": "gripper", "joints": {"finger_joint": 0.01}})
    with pytest.raises(SceneError, match=r"stages\[0\]\.joints\.finger_joint: not a held joint of robot 'ur5'"):
        plan_task(load_task(_write(tmp_path, d)))
    d = copy.deepcopy(ur5)
    _stage(d, "home")["goal"] = {"shoulder_pan_joint": 0.0}
    with pytest.raises(SceneError, match=r"stages\[8\]\.goal: missing joints shoulder_lift_joint"):
        plan_task(load_task(_write(tmp_path, d)))
    d = copy.deepcopy(ur5)
    _stage(d, "pick")["link"] = "tool1"
    with pytest.raises(SceneError, match=r"stages\[2\]\.link: robot 'ur5' has no link 'tool1'; did you mean 'tool0'\?"):
        plan_task(load_task(_write(tmp_path, d)))


def test_lin_into_an_obstacle_fails_that_stage_with_its_reason(tmp_path, ur5):
    _stage(ur5, "lift")["by"] = [0, 0.35, 0]  # sideways through the wall instead of up
    _stage(ur5, "lift")["allow"] = [["box", "table"]]
    res = plan_task(load_task(_write(tmp_path, ur5)))
    assert not res.ok and res.failed_stage == 3
    s = res.stages[3]
    assert s.status is Status.INVALID_PATH
    assert "LIN: the line collides" in s.message and "wall" in s.message
    assert "stage 3 'lift' (lin) failed" in res.message
    assert len(res.stages) == 4  # nothing after the failed stage is planned
    # no pregrasp IK solution lets the lift through: the pregrasp says so and goes on with the first
    ik = res.stages[0].ik
    assert ik["used"] == 1 and "look-ahead" in ik["note"] and "'lift'" in ik["note"]


def test_attach_into_contact_names_the_pair(tmp_path, ur5):
    del _stage(ur5, "lift")["allow"]  # the box stands on the table: the lift starts in contact
    res = plan_task(load_task(_write(tmp_path, ur5)))
    assert res.failed_stage == 2 and res.stages[2].status is Status.INVALID_START
    assert "table" in res.stages[2].message and "allow" in res.stages[2].message


def test_cli_exit_codes(tmp_path, ur5, capsys):
    out = tmp_path / "t.json"
    assert main(["task", str(SECOND_IK), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "IK solution 2 of 2" in text and "approach" in text
    doc = json.loads(out.read_text())
    assert doc["status"] == "solved" and doc["stages"][0]["ik"]["used"] == 2
    bad = copy.deepcopy(ur5)
    _stage(bad, "lift")["by"] = [0, 0.35, 0]
    assert main(["task", str(_write(tmp_path, bad, "lin.yaml"))]) == 1
    err = capsys.readouterr().err
    assert "stage 3 'lift' (lin) failed: invalid_path" in err and "Traceback" not in err
    bad = copy.deepcopy(ur5)
    _stage(bad, "pick")["object"] = "bx"
    assert main(["task", str(_write(tmp_path, bad, "obj.yaml"))]) == 2
    err = capsys.readouterr().err
    assert "unknown object 'bx'" in err and "Traceback" not in err
    assert main(["task", str(tmp_path / "missing.yaml")]) == 2
    assert "task file not found" in capsys.readouterr().err
    assert main(["task", str(SECOND_IK), "--json", str(SECOND_IK)]) == 2  # would overwrite the input


def test_cli_start_up_does_not_load_the_task_planner():
    import subprocess
    import sys

    code = ("import sys, manipplan.cli as c; c._parser(); "
            "bad = [m for m in ('manipplan.task.plan', 'manipplan.task.spec', 'pydantic') if m in sys.modules]; "
            "print(', '.join(bad)); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
