"""Benchmarking: batches of planning runs in worker processes (local pool or Ray), recorded in a
Planner Arena SQLite database and OMPL benchmark logs, summarized as tables, plots and HTML.

``import manipplan.bench`` is light: no OMPL, Pinocchio or numpy until a batch runs.

    from manipplan.bench import BenchOptions, expand_problems, parse_planners, run_batch, summarize

    problems = expand_problems(["../shared/mbm/panda/box"], limit=5)
    opts = BenchOptions(planners=parse_planners("RRTConnect,PRM"), runs=3, time_limit=0.5, db="box.db")
    result = run_batch(problems, opts)
    for row in summarize("box.db"):
        print(row.problem_set, row.planner, row.success_pct)
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> submodule; imported on first use (PEP 562) so that `manipplan bench --help` and the
# CLI's parser do not pay for sqlite, the runner and the suite schema at start-up
_WHERE = {
    "RUN_PROPERTIES": "arena", "STATUS_ENUM": "arena", "ArenaDB": "arena", "write_logs": "arena",
    "BenchError": "errors",
    "BenchOptions": "options", "PlannerConfig": "options", "parse_planners": "options",
    "ProblemRef": "problem_sets", "expand_path": "problem_sets", "expand_problems": "problem_sets",
    "BatchResult": "runner", "plan_tasks": "runner", "run_batch": "runner",
    "Suite": "suite", "load_suite": "suite", "parse_suite": "suite",
    "SummaryRow": "summary", "summarize": "summary",
    "RunTask": "worker", "execute_run": "worker",
}


def __getattr__(name: str) -> Any:  # noqa: ANN401
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


__all__ = [
    "RUN_PROPERTIES",
    "STATUS_ENUM",
    "ArenaDB",
    "BatchResult",
    "BenchError",
    "BenchOptions",
    "PlannerConfig",
    "ProblemRef",
    "RunTask",
    "Suite",
    "SummaryRow",
    "execute_run",
    "expand_path",
    "expand_problems",
    "load_suite",
    "parse_planners",
    "parse_suite",
    "plan_tasks",
    "run_batch",
    "summarize",
    "write_logs",
]
