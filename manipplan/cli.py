"""The ``manipplan`` command line.

Exit codes: 0 a valid trajectory was produced (``check``: start and goal are valid);
1 no valid trajectory (the status says why: timeout, invalid_start, invalid_goal,
no_ik_solution, rejected_singularity, ...); 2 bad input or usage. Errors are one or two lines
on stderr; ``--debug`` shows the traceback.

Start-up stays fast: heavy modules are imported inside the commands.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

EXIT_OK, EXIT_NO_TRAJECTORY, EXIT_BAD_INPUT = 0, 1, 2


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("manipplan")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


class _VersionAction(argparse.Action):
    """``--version``, reading the installed version only when asked (importlib.metadata ~20 ms)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kw: Any) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:  # noqa: ANN401
        sys.stdout.write(f"manipplan {_version()}\n")
        parser.exit()


def _add_problem_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", help="scene.yaml (or use --moveit-scene/--moveit-request)")
    p.add_argument("--moveit-scene", metavar="S.yaml", help="moveit_msgs/PlanningScene YAML")
    p.add_argument("--moveit-request", metavar="R.yaml", help="moveit_msgs/MotionPlanRequest YAML")
    p.add_argument("--robot", help="registry name or URDF for MoveIt problems (default: panda)")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="manipplan",
        description="Collision-free, time-optimal motion planning for robot arms.",
        epilog="Exit codes: 0 valid trajectory, 1 no valid trajectory (see status), 2 bad input or usage.",
    )
    ap.add_argument("--version", action=_VersionAction, help="show the version and exit")
    ap.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("plan", help="plan, time-parameterize and validate a motion; print the report",
                       description="Plan a scene and print the planning report.",
                       epilog="Exit codes: 0 valid trajectory, 1 no valid trajectory, 2 bad input.")
    _add_problem_args(p)
    p.add_argument("--planner", help="planner name (see `manipplan planners`)")
    p.add_argument("--time-limit", type=float, metavar="S", help="planning time limit [s]")
    p.add_argument("--seed", type=int, metavar="N", help="random seed")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="planner parameter (repeatable), e.g. range=0.5")
    p.add_argument("--json", metavar="PATH", help="write the result as JSON (docs/json-schema.md)")
    p.add_argument("--csv", metavar="PATH", help="write the trajectory as CSV (t, q, qd, qdd)")
    p.add_argument("--html", metavar="PATH", help="write a self-contained HTML viewer with plots")
    p.add_argument("--ros-trajectory", metavar="PATH",
                   help="write the trajectory as a moveit_msgs/RobotTrajectory YAML (see docs/ros.md)")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                   help="CSV/JSON/ROS-trajectory sample rate (default 100)")
    p.add_argument("--torque", action="store_true", default=None,
                   help="always time under joint torque limits (without it, torque is checked on robots "
                        "with effort limits and the path re-timed under them only when exceeded)")
    p.add_argument("--jerk", nargs="?", type=float, const=1.0, default=None, metavar="SCALING",
                   help="jerk-limited trajectory: at rest with zero acceleration at both ends, jerk within "
                        "the robot's jerk limits (times SCALING in (0, 1], default 1)")
    p.add_argument("--singularity-policy", choices=["warn", "reject", "replan"], default="warn")
    p.add_argument("--independent-check", action="store_true",
                   help="also re-check the path and the timed trajectory with python-fcl at 0.01 rad "
                        "(a second, independent narrowphase; slower)")
    p.add_argument("--no-independent-check", action="store_true",
                   help="no python-fcl re-check (the default; kept for old scripts)")
    p.add_argument("--quiet", action="store_true", help="print only the status line")
    p.set_defaults(func=cmd_plan)

    c = sub.add_parser("check", help="validate a scene file, its start and goal; print what collides",
                       epilog="Exit codes: 0 start and goal valid, 1 start or goal invalid, 2 bad input.")
    _add_problem_args(c)
    c.set_defaults(func=cmd_check)

    r = sub.add_parser("robots", help="list the registered robots")
    r.set_defaults(func=cmd_robots)
    pl = sub.add_parser("planners", help="list the planners and their default parameters")
    pl.set_defaults(func=cmd_planners)
    try:
        from .bench.cli import add_bench_parser
    except ImportError:
        pass
    else:
        add_bench_parser(sub)
    from .task.cli import add_task_parser

    add_task_parser(sub)
    try:
        from .viz.cspace_cli import add_cspace_parser
    except ImportError:
        pass
    else:
        add_cspace_parser(sub)
    return ap


def _err(msg: str) -> None:
    sys.stderr.write(f"manipplan: error: {msg}\n")


def _params(items: list[str]) -> dict[str, Any]:
    from .planning.params import parse_param_items

    return parse_param_items(items)


MAX_RATE_HZ = 10_000.0  # CSV/JSON sample rate cap: 10 kHz x 10 s is already 100k rows


def _check_outputs(args: argparse.Namespace) -> None:
    """Before any planning: every output path must be writable, and not an input or another output.

    Failing here means nothing was planned and no file was written (exit 2).
    """
    import tempfile
    from pathlib import Path

    from .errors import ManipplanError

    inputs: dict[Path, str] = {}
    for opt in ("scene", "moveit_scene", "moveit_request"):
        v = getattr(args, opt, None)
        if v:
            try:
                inputs[Path(v).resolve()] = "the scene file" if opt == "scene" else f"the --{opt.replace('_', '-')} file"
            except (OSError, ValueError, RuntimeError):
                pass
    outputs: dict[Path, str] = {}
    for opt in ("json", "csv", "html", "ros_trajectory"):
        path = getattr(args, opt, None)
        if path is None:
            continue
        flag = opt.replace("_", "-")
        if not path.strip():
            raise ManipplanError(f"--{opt.replace('_', '-')}: expected a file path, got an empty string")
        try:
            p = Path(path).expanduser().resolve()
            parent = p.parent
            is_dir, parent_exists, parent_is_dir = p.is_dir(), parent.exists(), parent.is_dir()
        except (OSError, ValueError, RuntimeError) as exc:
            raise ManipplanError(f"--{flag} {path}: not a usable file path: {exc}") from None
        if is_dir:
            raise ManipplanError(f"--{flag} {path}: is a directory; give a file path")
        if not parent_exists:
            raise ManipplanError(f"--{flag} {path}: the folder {parent} does not exist; create it first "
                                 "(nothing was planned)")
        if not parent_is_dir:
            raise ManipplanError(f"--{flag} {path}: {parent} is not a folder")
        try:  # the real test (os.access says yes to root even on read-only file systems)
            fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=str(parent))
            os.close(fd)
            os.unlink(tmp)
        except OSError as exc:
            raise ManipplanError(f"--{flag} {path}: cannot create a file in {parent}: {exc.strerror or exc} "
                                 "(nothing was planned)") from None
        if p in inputs:
            raise ManipplanError(f"--{flag} {path}: is {inputs[p]}; writing it would overwrite the input")
        if p in outputs:
            raise ManipplanError(f"--{flag} {path}: same file as --{outputs[p].replace('_', '-')}; give each output its own path")
        outputs[p] = opt


def _write(opt: str, path: str, fn: Any, *a: Any, **kw: Any) -> None:
    """Write one output; an OSError (disk full, permissions changed while planning) is an error
    naming the option and the file. Writes are atomic, so no partial file is left."""
    from .errors import ManipplanError

    try:
        fn(*a, **kw)
    except OSError as exc:
        raise ManipplanError(f"--{opt} {path}: cannot write the file: {exc.strerror or exc}; "
                             "no file was written (the report above is complete)") from None


def _check_problem_args(args: argparse.Namespace) -> None:
    from .errors import ManipplanError

    if args.scene and (args.moveit_scene or args.moveit_request):
        raise ManipplanError("give either a scene file or --moveit-scene/--moveit-request, not both")
    if not args.scene and not (args.moveit_scene and args.moveit_request):
        raise ManipplanError("give a scene file, or both --moveit-scene and --moveit-request")
    if args.scene and args.robot:
        raise ManipplanError("--robot is for MoveIt problems; a scene file names its robot")


def cmd_plan(args: argparse.Namespace) -> int:
    from .errors import ManipplanError

    _check_problem_args(args)
    from .planning.problem import SEED_MAX, TIME_LIMIT_MAX

    if args.time_limit is not None and not 0 < args.time_limit <= TIME_LIMIT_MAX:
        raise ManipplanError(f"--time-limit must be > 0 and <= {TIME_LIMIT_MAX:g} s, got {args.time_limit}")
    if args.jerk is not None and not 0 < args.jerk <= 1:
        raise ManipplanError(f"--jerk takes a scaling in (0, 1] of the robot's jerk limits, got {args.jerk}")
    if not 0 < args.rate <= MAX_RATE_HZ:
        raise ManipplanError(f"--rate must be > 0 and <= {MAX_RATE_HZ:g} Hz, got {args.rate}")
    if args.seed is not None and not 0 <= args.seed <= SEED_MAX:
        raise ManipplanError(f"--seed must be an integer in 0 .. {SEED_MAX} (2^32 - 1), got {args.seed}")
    params = _params(args.param)
    _check_outputs(args)
    if args.quiet:  # OMPL's own C++ console messages too (warnings about planner options, ...)
        from .planning.ompl_bridge import set_log_level

        set_log_level("none")
    from .api import plan
    from .report import build_report, render_terminal, write_csv, write_json

    out = plan(
        args.scene,
        moveit_scene=args.moveit_scene,
        moveit_request=args.moveit_request,
        robot=args.robot,
        planner=args.planner,
        time_limit=args.time_limit,
        seed=args.seed,
        params=params or None,
        torque_limits=args.torque,
        jerk=args.jerk,
        singularity_policy=args.singularity_policy,
        independent_check=bool(args.independent_check) and not args.no_independent_check,
    )
    rep = build_report(out, user_planner=args.planner is not None, source=args.scene or args.moveit_request)
    if args.quiet:
        print(f"{out.status.value}" + (f": {out.message}" if out.message else ""))
    else:
        render_terminal(rep)
    if args.json:
        _write("json", args.json, write_json, out, rep, args.json, rate_hz=args.rate)
    if out.ok and getattr(args, "ros_trajectory", None):
        from .timing.ros import write_ros_trajectory

        _write("ros-trajectory", args.ros_trajectory, write_ros_trajectory, out, args.ros_trajectory, rate_hz=args.rate)
    if out.ok and args.csv:
        _write("csv", args.csv, write_csv, out, args.csv, rate_hz=args.rate)
    if args.html:
        if out.trajectory is None:
            _err(f"--html: no trajectory to show ({out.status.value}); no file written")
        else:
            from .viz.html import write_html

            _write("html", args.html, write_html, out, rep, args.html)
    if not out.ok and not args.quiet:
        _err(f"no valid trajectory: {out.status.value}" + (f": {out.message}" if out.message else ""))
    return EXIT_OK if out.ok else EXIT_NO_TRAJECTORY


def cmd_check(args: argparse.Namespace) -> int:
    _check_problem_args(args)
    from rich.console import Console

    from .loader import load

    prob = load(args.scene, moveit_scene=args.moveit_scene, moveit_request=args.moveit_request,
                robot=args.robot, check_params=False).problem
    src = args.scene or args.moveit_request
    con = Console()
    r = prob.robot
    con.print(f"[bold]{src}[/bold]: robot {r.name} ({r.dof} DOF), {len(prob.scene.obstacles)} obstacles, "
              f"{len(prob.scene.attached)} attached, {prob.checker.n_pairs} checked pairs")
    if prob.issue is None:
        con.print(f"[green]start and goal valid[/green] (goal set of {len(prob.q_goals)})")
        d_s = prob.checker.min_distance(prob.q_start)
        d_g = min(prob.checker.min_distance(g) for g in prob.q_goals)
        con.print(f"clearance: start {1000 * d_s:.1f} mm, goal {1000 * d_g:.1f} mm")
        for n in prob.notes:
            con.print(f"note: {n}")
        return EXIT_OK
    con.print(f"[red]{prob.issue.value}[/red]: {prob.evidence}")
    return EXIT_NO_TRAJECTORY


def cmd_robots(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from .registry import available_robots
    from .robot import Robot

    t = Table(title="registered robots")
    for col in ("name", "DOF", "tip", "continuous", "description"):
        t.add_column(col)
    for name in available_robots():
        r = Robot.load(name)
        cont = ", ".join(n for n, c in zip(r.joint_names, r.continuous, strict=True) if c) or "—"
        t.add_row(name, str(r.dof), r.tip_frame, cont, r.spec.description)
    Console().print(t)
    return EXIT_OK


def cmd_planners(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from .planning.registry import PLANNERS, available_planners

    avail = set(available_planners())
    t = Table(title="planners")
    for col in ("name", "family", "optimizing", "defaults", "description"):
        t.add_column(col)
    for name, spec in PLANNERS.items():
        if name not in avail:
            continue
        d = ", ".join(f"{k}={v}" for k, v in spec.defaults.items()) or "—"
        t.add_row(name, spec.family, "yes" if spec.optimizing else "no", d, spec.description)
    Console().print(t)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    # --debug works anywhere on the command line (before a "--" that ends the options)
    end = argv.index("--") if "--" in argv else len(argv)
    debug = "--debug" in argv[:end]
    argv = [a for i, a in enumerate(argv) if not (i < end and a == "--debug")]
    args = ap.parse_args(argv)
    args.debug = debug
    if not getattr(args, "command", None):
        ap.print_help()
        return EXIT_BAD_INPUT
    try:
        from .errors import ManipplanError
    except ImportError:  # pragma: no cover
        raise
    try:
        code = int(args.func(args))
    except ManipplanError as exc:
        if args.debug:
            raise
        _err(str(exc))
        code = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _err("interrupted")
        code = 130
    except BrokenPipeError:  # e.g. `manipplan robots | head`
        code = EXIT_OK
    sys.stdout.flush()
    sys.stderr.flush()
    return code


def entry() -> None:
    """Console-script entry: exit without interpreter finalizers (OMPL's bindings report
    reference cycles as "leaks" at exit). A one-shot process: if a numba kernel runs (the
    compiled checker is not there yet, a planner that needs one), numba's BLAS check is satisfied
    without importing all of scipy.linalg (:func:`manipplan._lazy.one_shot_process`)."""
    from ._lazy import one_shot_process

    one_shot_process()
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
