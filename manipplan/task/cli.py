"""``manipplan task TASK.yaml``: plan a task, print the stage list, write JSON / HTML.

Exit codes as for ``plan``: 0 every stage has a valid trajectory, 1 a stage failed (the status
and the stage say why), 2 bad input or usage.
"""

from __future__ import annotations

import argparse


def add_task_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("task", help="plan a task (pick and place, ...): stages planned in order; print them",
                       description="Plan every stage of a task file (docs/tasks.md) and print the stage list.",
                       epilog="Exit codes: 0 every stage solved, 1 a stage failed, 2 bad input.")
    p.add_argument("task", help="task file (YAML)")
    p.add_argument("--planner", help="planner of the move stages (see `manipplan planners`)")
    p.add_argument("--time-limit", type=float, metavar="S", help="planning time limit per move stage [s]")
    p.add_argument("--seed", type=int, metavar="N", help="random seed (stage k plans with seed + k)")
    p.add_argument("--json", metavar="PATH", help="write the result as JSON (stages, timeline, object poses)")
    p.add_argument("--html", metavar="PATH", help="write a self-contained HTML viewer playing the whole task")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="JSON timeline sample rate (default 100)")
    p.add_argument("--independent-check", action="store_true",
                   help="also re-check every stage with python-fcl at 0.01 rad (slower)")
    p.add_argument("--quiet", action="store_true", help="print only the status line")
    p.set_defaults(func=cmd_task)


def cmd_task(args: argparse.Namespace) -> int:
    from ..cli import EXIT_NO_TRAJECTORY, EXIT_OK, MAX_RATE_HZ, _check_outputs, _err, _write
    from ..errors import ManipplanError
    from ..settings import SEED_MAX, TIME_LIMIT_MAX

    if args.time_limit is not None and not 0 < args.time_limit <= TIME_LIMIT_MAX:
        raise ManipplanError(f"--time-limit must be > 0 and <= {TIME_LIMIT_MAX:g} s, got {args.time_limit}")
    if not 0 < args.rate <= MAX_RATE_HZ:
        raise ManipplanError(f"--rate must be > 0 and <= {MAX_RATE_HZ:g} Hz, got {args.rate}")
    if args.seed is not None and not 0 <= args.seed <= SEED_MAX:
        raise ManipplanError(f"--seed must be an integer in 0 .. {SEED_MAX} (2^32 - 1), got {args.seed}")
    args.scene = args.task  # the output checks refuse overwriting the input
    for k in ("csv", "ros_trajectory"):
        setattr(args, k, None)
    _check_outputs(args)
    if args.quiet:
        from ..planning.ompl_bridge import set_log_level

        set_log_level("none")
    from ..api import plan_task
    from ..report.terminal import render_task
    from .report import task_report, write_task_json

    res = plan_task(args.task, planner=args.planner, time_limit=args.time_limit, seed=args.seed,
                    independent_check=bool(args.independent_check))
    rep = task_report(res)
    if args.quiet:
        print(res.status.value + (f": {res.message}" if res.message else ""))
    else:
        render_task(rep)
    if args.json:
        _write("json", args.json, write_task_json, res, rep, args.json, rate_hz=args.rate)
    if args.html:
        if not res.ok:
            _err(f"--html: the task did not solve ({res.status.value}); no file written")
        else:
            from ..viz.html import write_task_html

            _write("html", args.html, write_task_html, res, rep, args.html)
    if not res.ok and not args.quiet:
        _err(f"no valid trajectory: {res.message or res.status.value}")
    return EXIT_OK if res.ok else EXIT_NO_TRAJECTORY
