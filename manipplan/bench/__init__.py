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

from .arena import RUN_PROPERTIES, STATUS_ENUM, ArenaDB, write_logs
from .errors import BenchError
from .options import BenchOptions, PlannerConfig, parse_planners
from .problems import ProblemRef, expand_path, expand_problems
from .runner import BatchResult, plan_tasks, run_batch
from .suite import Suite, load_suite, parse_suite
from .summary import SummaryRow, summarize
from .worker import RunTask, execute_run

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
