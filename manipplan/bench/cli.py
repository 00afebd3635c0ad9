"""``manipplan bench``: argparse wiring. The lead's ``manipplan/cli.py`` calls
:func:`add_bench_parser`; ``python -m manipplan.bench`` runs :func:`main` directly."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import ManipplanError
from .errors import BenchError

DESCRIPTION = """Benchmark planners on problem sets. Every run is planned, simplified, re-validated,
retimed (TOPP-RA) and analysed by manipplan's pipeline in a worker process; results go to a Planner
Arena SQLite database (each run committed as it finishes) and OMPL benchmark logs (one per problem),
followed by a summary table, plots and an HTML report.

PROBLEMS: scene.yaml (manipplan scene), scene.yaml:request.yaml (MoveIt pair), a folder of
sceneNNNN/requestNNNN pairs (one set, e.g. mbm/panda/box), a folder of such sets (mbm/panda),
or a folder of scene files."""

EPILOG = """examples:
  manipplan bench scenes/panda_table.yaml scenes/panda_shelf.yaml --planners RRTConnect,PRM --runs 5
  manipplan bench ../shared/mbm/panda --limit 10 --planners RRTConnect,KPIECE1 --time-limit 1 --db mbm.db
  manipplan bench --suite suite.yaml --resume
  RAY_ADDRESS=ray://head:10001 manipplan bench --suite suite.yaml --backend ray"""


def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    """The ``bench`` options (defaults None: unset flags leave suite values alone)."""
    p.add_argument("problems", nargs="*", metavar="PROBLEMS", help="scene files, scene:request pairs, folders")
    p.add_argument("--suite", type=Path, help="YAML suite file naming problems, planners and settings")
    p.add_argument("--planners", help="comma-separated planner names (default RRTConnect)")
    p.add_argument("--runs", type=int, help="runs per problem and planner (default 10)")
    p.add_argument("--time-limit", type=float, help="planning time limit per run [s] (default 1)")
    p.add_argument("--seed", type=int, help="base seed: run i uses seed + i (default 0)")
    p.add_argument("--db", type=Path, help="SQLite results database (default results.db)")
    p.add_argument("--log-dir", type=Path, help="OMPL benchmark logs (default <db>_logs)")
    p.add_argument("--report", type=Path, help="plots and summary.html (default <db>_report)")
    p.add_argument("--no-report", action="store_true", help="no plots or HTML summary")
    p.add_argument("--workers", type=int, help="worker processes (default: one per CPU core)")
    p.add_argument("--backend", choices=("local", "ray"), help="local process pool (default) or Ray")
    p.add_argument("--ray-address", help="Ray cluster address (default $RAY_ADDRESS, else a local Ray)")
    p.add_argument("--resume", action="store_true", help="continue a batch: skip runs already in --db")
    p.add_argument("--robot", help="robot of MoveIt problems (default panda)")
    p.add_argument("--moveit-pairs", action="store_true", help="PROBLEMS are scene/request files two at a time")
    p.add_argument("--limit", type=int, help="first N problems of each set (default all)")
    p.add_argument("--independent-check", action="store_true", default=None,
                   help="re-check timed trajectories with python-fcl (slower)")
    p.add_argument("--validation-backend", choices=("coal", "fcl"), help="path re-validation backend (default coal)")
    p.add_argument("--collision-backend", choices=("coal", "fcl"), help="planning collision backend (default coal)")
    p.add_argument("--simplify-time-limit", type=float, help="path simplification budget [s] (default 0.5)")
    p.add_argument("--timeout-margin", type=float,
                   help="a run is killed after time limit + simplify limit + this [s] (default 30)")
    p.add_argument("--summary-only", action="store_true", help="summarize --db without running anything")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar or summary table")


def add_bench_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``bench`` sub-command to an argparse ``subparsers`` object; sets ``func``."""
    p = subparsers.add_parser("bench", help="benchmark planners on problem sets (Planner Arena DB, OMPL logs)",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_arguments(p)
    p.set_defaults(func=run_bench_command)
    return p


def _options(args: argparse.Namespace) -> tuple[Any, list[Any], Path | None]:
    """(BenchOptions, problems, report dir) from the suite file and the flags (flags win)."""
    from .options import BenchOptions, parse_planners
    from .problem_sets import expand_problems
    from .suite import load_suite

    suite = load_suite(args.suite) if args.suite else None
    kw: dict[str, Any] = dict(suite.options) if suite else {}
    if suite and suite.planners:
        kw["planners"] = suite.planners
    if suite and suite.db:
        kw["db"] = suite.db
    if suite and suite.log_dir:
        kw["log_dir"] = suite.log_dir
    flag_map = {"runs": "runs", "time_limit": "time_limit", "seed": "seed", "db": "db", "log_dir": "log_dir",
                "workers": "workers", "backend": "backend", "ray_address": "ray_address",
                "independent_check": "independent_check", "validation_backend": "validation_backend",
                "collision_backend": "collision_backend", "simplify_time_limit": "simplify_time_limit",
                "timeout_margin": "timeout_margin"}
    for a, k in flag_map.items():
        v = getattr(args, a, None)
        if v is not None:
            kw[k] = v
    if args.planners:
        kw["planners"] = parse_planners(args.planners)
    kw["resume"] = bool(args.resume)
    kw["quiet"] = bool(args.quiet)
    opts = BenchOptions(**kw)
    _check_ranges(opts)
    robot = args.robot or (suite.robot if suite else "panda")
    limit = args.limit if args.limit is not None else (suite.limit if suite else 0)
    if limit < 0:
        raise BenchError(f"--limit must be >= 0 (0: every problem of each set), got {limit}")
    if args.problems:
        try:
            problems = expand_problems(args.problems, robot=robot, moveit_pairs=args.moveit_pairs, limit=limit)
        except (OSError, ValueError) as exc:  # a NUL byte, a name too long for the file system
            raise BenchError(f"PROBLEMS: not a usable path: {str(exc)[:200]}") from None
    else:
        problems = list(suite.problems) if suite else []
    report = args.report if args.report is not None else (suite.report if suite else None)
    if report is None:
        report = opts.db.with_name(opts.db.stem + "_report")
    # outputs are written during and after the batch: refuse unwritable places before it starts
    _check_writable("--db", opts.db, folder=False)
    _check_writable("--log-dir", opts.logs_path, folder=True)
    if not args.no_report and not args.summary_only:
        _check_writable("--report", report, folder=True)
    return opts, problems, (None if args.no_report else report)


def _check_ranges(opts: Any) -> None:
    """Limits the runs themselves enforce, checked before anything starts (run i uses seed + i)."""
    from ..planning.problem import SEED_MAX, TIME_LIMIT_MAX

    if opts.seed + opts.runs - 1 > SEED_MAX:
        raise BenchError(f"--seed: run i uses seed + i, which must stay <= {SEED_MAX} (2^32 - 1); got seed "
                         f"{opts.seed} with {opts.runs} runs")
    for k in ("time_limit", "simplify_time_limit", "timeout_margin"):
        if getattr(opts, k) > TIME_LIMIT_MAX:
            raise BenchError(f"--{k.replace('_', '-')} must be at most {TIME_LIMIT_MAX:g} s, got {getattr(opts, k)!r}")


def _check_writable(flag: str, path: Path, *, folder: bool) -> None:
    """``path`` (a file, or a folder with ``folder``) can be created: it is of the right kind if it
    exists, and its nearest existing ancestor is a folder we can create files in. Creates nothing."""
    import os
    import tempfile

    try:
        p = Path(path).expanduser().resolve()
        if p.exists() and p.is_dir() != folder:
            raise BenchError(f"{flag} {path}: is {'a file' if folder else 'a directory'}; expected "
                             f"{'a folder' if folder else 'a file path'}")
        anc = p if (folder and p.is_dir()) else p.parent
        while not anc.exists() and anc != anc.parent:
            anc = anc.parent
    except (OSError, ValueError, RuntimeError) as exc:
        raise BenchError(f"{flag} {path}: not a usable path: {exc}") from None
    if not anc.is_dir():
        raise BenchError(f"{flag} {path}: {anc} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".manipplan-check.", dir=str(anc))
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise BenchError(f"{flag} {path}: cannot create files in {anc}: {exc.strerror or exc}") from None


def write_report(db: Path, report: Path, *, title: str = "manipplan benchmark",
                 say: Any = print) -> Path:
    """Plots (if matplotlib is installed) and the self-contained ``summary.html``."""
    from ..errors import BackendNotFound
    from .summary import summarize, write_html

    rows = summarize(db)
    images: list[Path] = []
    try:
        from .plots import make_plots

        images = make_plots(db, report, rows)
    except BackendNotFound as exc:
        say(f"note: {exc}; skipping plots")
    return write_html(rows, report / "summary.html", images=images, title=title, note=f"database: {db}",
                      problem_rows=summarize(db, per_problem=True))


def run_bench_command(args: argparse.Namespace) -> int:
    """Run ``manipplan bench``; returns the exit code (0 done, 2 bad input, 130 interrupted)."""
    from rich.console import Console

    out = Console(file=sys.stdout, highlight=False)
    if not out.is_terminal:
        out = Console(file=sys.stdout, highlight=False, width=160)
    err = Console(file=sys.stderr, highlight=False, soft_wrap=True)
    quiet = bool(args.quiet)

    def say(msg: str) -> None:
        if not quiet:
            err.print(msg, markup=False)

    from .tasks import split_task_args

    try:
        task_files, args.problems = split_task_args(list(args.problems or []))
        opts, problems, report = _options(args)
        if task_files and not args.summary_only:
            code = _run_tasks(task_files, args, opts, report, out, say)
            if not problems:
                return code
        if args.summary_only:
            if not opts.db.is_file():
                raise BenchError(f"--summary-only: no database at {opts.db}")
            return _finish(opts.db, report, out, say, quiet, title=opts.name or "manipplan benchmark")
        if not problems:
            raise BenchError("no problems: give PROBLEMS (scene files, scene:request pairs, folders) or --suite")
        from .progress import BenchProgress
        from .runner import run_batch

        say(f"benchmark: {len(problems)} problems × {len(opts.planners)} planners × {opts.runs} runs, "
            f"{opts.time_limit:g} s limit, {opts.backend} backend"
            + (f" ({opts.n_workers} workers)" if opts.backend == "local" else ""))
        result = run_batch(problems, opts, progress=BenchProgress(quiet=quiet))
    except ManipplanError as exc:
        err.print(f"error: {exc}", markup=False)
        return 2
    if result.skipped:
        say(f"resumed: {result.skipped} of {result.total} runs were already in {opts.db}")
    faults = ", ".join(f"{n} {k}" for k, n in sorted(result.faults.items()))
    say(f"{result.completed} runs recorded in {result.elapsed:.1f} s"
        + (f" ({result.runs_per_second:.2f} runs/s)" if result.completed else "")
        + (f"; faults: {faults}" if faults else ""))
    say(f"database: {opts.db}; OMPL logs: {opts.logs_path} ({len(result.logs)} files)")
    code = _finish(opts.db, report, out, say, quiet, title=opts.name or "manipplan benchmark")
    if result.interrupted:
        err.print(f"interrupted: {result.completed} runs recorded this time; continue with the same command "
                  "and --resume", markup=False)
        return 130
    return code


def _run_tasks(task_files: list[Path], args: argparse.Namespace, opts: Any, report: Path | None, out: Any,  # noqa: ANN401
               say: Any) -> int:  # noqa: ANN401
    """Task files (``stages:``): every task ``runs`` times, success per task and per stage, whole-task time."""
    from .options import parse_planners
    from .tasks import render_task_table, run_task_bench, write_task_results

    planners: list[str | None] = [c.planner for c in parse_planners(args.planners)] if args.planners else [None]
    say(f"tasks: {len(task_files)} task files × {len(planners)} planners × {opts.runs} runs")
    rows = run_task_bench(task_files, runs=opts.runs, seed=opts.seed, planners=planners,
                          time_limit=args.time_limit, independent_check=bool(args.independent_check), say=say)
    if not args.quiet:
        out.print(render_task_table(rows))
    if report is not None:
        report.mkdir(parents=True, exist_ok=True)
        say(f"task results: {write_task_results(rows, report / 'tasks.json')}")
    return 0


def _finish(db: Path, report: Path | None, out: Any, say: Any, quiet: bool, *, title: str) -> int:
    from .summary import render_table, summarize

    rows = summarize(db)
    if not quiet:
        out.print(render_table(rows, title=title + " (per robot / problem set)"))
        out.print(render_table(summarize(db, per_problem=True), title=title + " (per problem)"))
    if report is not None:
        html = write_report(db, report, title=title, say=say)
        say(f"report: {html}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="manipplan bench", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bench_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    """``python -m manipplan.bench ...``"""
    return run_bench_command(build_parser().parse_args(argv))
