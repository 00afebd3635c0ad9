"""`manipplan bench` with task files: success per task and per stage, whole-task times."""

from __future__ import annotations

import json
from pathlib import Path

from manipplan.bench.tasks import is_task_file, split_task_args
from manipplan.cli import main

ROOT = Path(__file__).resolve().parents[1]
SECOND_IK = Path(__file__).resolve().parent / "data" / "task_second_ik.yaml"


def test_task_files_told_apart_from_scenes():
    assert is_task_file(SECOND_IK) and not is_task_file(ROOT / "scenes" / "panda_table.yaml")
    tasks, rest = split_task_args([str(SECOND_IK), str(ROOT / "scenes" / "panda_table.yaml"),
                                   str(ROOT / "scenes" / "tasks")])
    assert tasks[0] == SECOND_IK and len(tasks) == 1 + len(list((ROOT / "scenes" / "tasks").glob("*.yaml")))
    assert rest == [str(ROOT / "scenes" / "panda_table.yaml")]


def test_bench_runs_task_files(tmp_path, capsys):
    code = main(["bench", str(SECOND_IK), "--runs", "2", "--seed", "3", "--db", str(tmp_path / "r.db"),
                 "--report", str(tmp_path / "rep")])
    assert code == 0
    out = capsys.readouterr().out
    assert "task_second_ik" in out and "2/2" in out
    rows = json.loads((tmp_path / "rep" / "tasks.json").read_text())
    (row,) = rows
    assert row["solved"] == 2 and row["success_pct"] == 100.0 and row["planner"] == "RRTConnect"
    assert [s["name"] for s in row["stages"]] == ["pregrasp", "approach"]
    assert all(s["attempted"] == 2 and s["solved"] == 2 for s in row["stages"])
    assert row["median_total_s"] > row["median_planning_s"] > 0 and row["median_duration_s"] > 0
