"""Task files in ``manipplan bench``: every task planned ``runs`` times (run i with seed + i)
with :func:`manipplan.plan_task`; success per task and per stage, the whole-task time
(planning, and the whole answer) and the task's duration. Task files are told apart from scene
files by their ``stages:`` key; a folder counts as tasks when all its YAML files are tasks.
The runs are in this process, one after the other (a task is a sequence of short plans).
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path
from typing import Any


def is_task_file(path: str | Path) -> bool:
    """A YAML file whose top level has ``stages`` (a task, not a scene)."""
    p = Path(path)
    if not p.is_file() or p.suffix.lower() not in (".yaml", ".yml"):
        return False
    try:
        from ..scene.load import read_yaml

        data = read_yaml(p, what="task file")
    except Exception:  # noqa: BLE001 - not ours to judge here: the scene loader reports it
        return False
    return isinstance(data, dict) and "stages" in data


def split_task_args(args: list[str]) -> tuple[list[Path], list[str]]:
    """(task files, the other PROBLEMS arguments): task files given directly, and folders whose
    YAML files are all task files."""
    tasks: list[Path] = []
    rest: list[str] = []
    for a in args:
        p = Path(a)
        if p.is_file() and is_task_file(p):
            tasks.append(p)
        elif p.is_dir():
            ymls = sorted(p.glob("*.yaml")) + sorted(p.glob("*.yml"))
            if ymls and all(is_task_file(y) for y in ymls):
                tasks.extend(ymls)
            else:
                rest.append(a)
        else:
            rest.append(a)
    return tasks, rest


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def run_task_bench(tasks: list[Path], *, runs: int, seed: int, planners: list[str | None],
                   time_limit: float | None = None, independent_check: bool = False,
                   say: Any = print) -> list[dict[str, Any]]:  # noqa: ANN401
    """One row per task and planner (None: the task file's planner), with per-stage rows."""
    from ..task import load_task, plan_task

    rows = []
    for path in tasks:
        spec = load_task(path)
        for planner in planners:
            per_stage: list[dict[str, Any]] = [{"index": i, "name": st.name, "type": st.kind, "attempted": 0,
                                                "solved": 0, "times_s": [], "failures": {}}
                                               for i, st in enumerate(spec.stages)]
            solved = 0
            total_t: list[float] = []
            plan_t: list[float] = []
            dur: list[float] = []
            fails: dict[str, int] = {}
            for i in range(runs):
                t0 = time.perf_counter()
                res = plan_task(spec, planner=planner, seed=seed + i, time_limit=time_limit,
                                independent_check=independent_check)
                wall = time.perf_counter() - t0
                for s in res.stages:
                    r = per_stage[s.index]
                    r["attempted"] += 1
                    r["solved"] += int(s.ok)
                    r["times_s"].append(float(s.timings.get("total", 0.0)))
                    if not s.ok:
                        r["failures"][s.status.value] = r["failures"].get(s.status.value, 0) + 1
                if res.ok:
                    solved += 1
                    total_t.append(wall)
                    plan_t.append(float(res.timings.get("planning", 0.0)))
                    dur.append(float(res.duration))
                else:
                    key = f"stage {res.failed_stage} {res.status.value}"
                    fails[key] = fails.get(key, 0) + 1
            row = {"task": spec.name, "source": str(path), "planner": planner or spec.scene.planner.name,
                   "runs": runs, "solved": solved, "success_pct": 100.0 * solved / max(1, runs),
                   "median_total_s": _median(total_t), "median_planning_s": _median(plan_t),
                   "median_duration_s": _median(dur), "failures": fails,
                   "stages": [{**r, "median_time_s": _median(r.pop("times_s"))} for r in per_stage]}
            rows.append(row)
            say(f"task {spec.name} ({row['planner']}): {solved}/{runs} solved")
    return rows


def render_task_table(rows: list[dict[str, Any]]) -> Any:  # noqa: ANN401 (a rich Table)
    from rich.table import Table

    t = Table(title="tasks (whole task: solved runs; time of a solved run)", title_justify="left")
    for c in ("task", "planner", "solved", "whole answer [s]", "planning [s]", "task duration [s]", "stages solved"):
        t.add_column(c)
    for r in rows:
        def f(x: float | None) -> str:
            return "—" if x is None else f"{x:.3f}"

        stages = ", ".join(f"{s['name']} {s['solved']}/{s['attempted']}" for s in r["stages"]
                           if s["attempted"] and s["solved"] < r["runs"]) or f"all {len(r['stages'])} every run"
        t.add_row(r["task"], r["planner"], f"{r['solved']}/{r['runs']}", f(r["median_total_s"]),
                  f(r["median_planning_s"]), f(r["median_duration_s"]), stages)
    return t


def write_task_results(rows: list[dict[str, Any]], path: Path) -> Path:
    from ..fileio import atomic_write

    return atomic_write(path, json.dumps(rows, indent=1))
