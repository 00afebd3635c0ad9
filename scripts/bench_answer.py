"""The whole answer, stage by stage: ``manipplan.run`` on MotionBenchMaker problems, warm process.

For each set (``--mbm``, default ``../shared/mbm/panda``; every sub-folder), the first
``--per-set`` problems are built with :func:`manipplan.resolve.problem_from_moveit` and run through
:func:`manipplan.pipeline.run` with the library's defaults (what ``manipplan plan`` does), after
one warm-up run. Printed per set: valid problems, success %, medians (and p95 of the total) of
every stage of ``Outcome.timings`` [ms], the CPU time of the process per answer (``cpu``: less
sensitive than wall time to other jobs on the machine) and the total minus the plan stage
(``aft plan``: what follows the search), the median duration of the returned trajectories
(``traj s``: the 1 kHz limit and torque checks cost in proportion to it; the MBM UR5's
0.5 rad/s joints give 7-13 s trajectories against the Panda's 1.3-3 s), and how many returned trajectories an independent
python-fcl check at ``--fcl-step`` rad (not timed, after the run) found in collision (must be 0).

``--independent-check`` times the python-fcl second opinion as part of the answer instead.

    python scripts/bench_answer.py [--per-set 25] [--time-limit 1] [--sets box,table_pick]
    python scripts/bench_answer.py --json answer.json     # the rows, for comparison scripts
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

STAGES = ("plan", "simplify", "validate", "retime", "check", "analysis", "total")


def med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def _default_mbm() -> Path:
    repo = Path(__file__).resolve().parents[1]
    for p in (repo.parent / "shared" / "mbm" / "panda", repo.parent.parent / "shared" / "mbm" / "panda"):
        if p.is_dir():
            return p
    return repo.parent / "shared" / "mbm" / "panda"


def _parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(_default_mbm()))
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--per-set", type=int, default=25, help="problems per set (0 = all)")
    ap.add_argument("--sets", default="", help="comma-separated set names (default: every folder)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--independent-check", action="store_true", help="python-fcl re-checks inside the answer")
    ap.add_argument("--fcl-step", type=float, default=0.01, help="[rad] step of the untimed python-fcl audit")
    ap.add_argument("--no-audit", action="store_true", help="skip the untimed python-fcl audit")
    ap.add_argument("--json", help="write every run's timings here")
    return ap.parse_args()


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _run_set(name: str, pairs: list, base, args: argparse.Namespace, opts, extra: dict,  # noqa: ANN001
             rows: list[dict]) -> tuple[dict[str, list[float]], int, int, int]:
    """Every problem of one set through ``run``: (per-stage values of the solved ones [ms],
    valid, solved, trajectories the python-fcl audit found in collision); a row per run in ``rows``."""
    from manipplan.collision import make_checker
    from manipplan.pipeline import run
    from manipplan.planning import Status
    from manipplan.resolve import problem_from_moveit
    from manipplan.scene import load_moveit
    from manipplan.timing import collision_samples

    per: dict[str, list[float]] = {s: [] for s in (*STAGES, "cpu", "after plan", "duration")}
    valid = solved = bad = 0
    for sc, rq in pairs:
        prob = problem_from_moveit(load_moveit(sc, rq), base, time_limit=args.time_limit, seed=args.seed, **extra)
        if prob.issue is not None:
            continue
        valid += 1
        c0 = time.process_time()
        out = run(prob, opts)
        cpu = time.process_time() - c0
        row = {"set": name, "problem": rq.name, "status": out.status.value,
               "timings_ms": {k: 1e3 * v for k, v in out.timings.items()}}
        rows.append(row)
        if out.status is not Status.SOLVED:
            continue
        solved += 1
        row["duration_s"] = float(out.trajectory.duration)
        per["duration"].append(float(out.trajectory.duration))
        for s in STAGES:
            per[s].append(1e3 * out.timings.get(s, 0.0))
        per["cpu"].append(1e3 * cpu)
        per["after plan"].append(1e3 * (out.timings["total"] - out.timings.get("plan", 0.0)))
        if not args.no_audit:
            fcl = make_checker(prob.robot, prob.scene, "fcl")
            _t, qs = collision_samples(out.trajectory, max_step=args.fcl_step, rate_hz=100.0)
            ok = bool(fcl.is_valid_batch(qs).all())
            row["fcl_ok"] = ok
            bad += not ok
    return per, valid, solved, bad


def main() -> int:
    args = _parse_args()
    from manipplan.pipeline import PipelineOptions, run
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    root = Path(args.mbm)
    sets = [s for s in args.sets.split(",") if s] or sorted(  # every folder holding problems (not robot/)
        p.name for p in root.iterdir() if p.is_dir() and mbm_pairs(p))
    base = Robot.load(args.robot)
    opts = PipelineOptions(independent_check=args.independent_check)
    extra = {"validation_backend": "fcl"} if args.independent_check else {}
    # warm-up: compile/load kernels, first-call costs of every library
    sc, rq = mbm_pairs(root / sets[0])[0]
    run(problem_from_moveit(load_moveit(sc, rq), base, time_limit=args.time_limit, **extra), opts)

    print(f"robot {args.robot}, the requests' planner_id and num_planning_attempts, {args.time_limit:g} s budget, "
          f"seed {args.seed}, "
          f"independent python-fcl check in the answer: {'yes' if args.independent_check else 'no'}; "
          f"load average at the start {_load()}")
    head = (f"{'set':<18} {'valid':>5} {'succ%':>6} " + " ".join(f"{s:>8}" for s in STAGES)
            + f" {'p95 tot':>8} {'cpu':>6} {'aft plan':>8} {'traj s':>6} {'fcl bad':>7}")
    print(head + "   (medians, ms)")
    rows: list[dict] = []
    every: dict[str, list[float]] = {"total": [], "plan": [], "cpu": [], "after plan": [], "duration": []}
    n_valid = n_ok = n_bad = 0
    for name in sets:
        pairs = mbm_pairs(root / name)
        per, valid, solved, bad = _run_set(name, pairs[: args.per_set] if args.per_set else pairs, base, args,
                                           opts, extra, rows)
        for k, v in every.items():
            v += per[k]
        n_valid, n_ok, n_bad = n_valid + valid, n_ok + solved, n_bad + bad
        p95 = float(np.percentile(per["total"], 95)) if per["total"] else float("nan")
        print(f"{name:<18} {valid:>5} {100 * solved / max(valid, 1):>5.1f}% "
              + " ".join(f"{med(per[s]):>8.1f}" for s in STAGES)
              + f" {p95:>8.1f} {med(per['cpu']):>6.1f} {med(per['after plan']):>8.1f} {med(per['duration']):>6.2f} {bad:>7}")
    print(f"{'all':<18} {n_valid:>5} {100 * n_ok / max(n_valid, 1):>5.1f}%  median plan {med(every['plan']):.1f} ms, "
          f"median total {med(every['total']):.1f} ms (CPU {med(every['cpu']):.1f} ms), after the plan "
          f"{med(every['after plan']):.1f} ms, trajectories {med(every['duration']):.2f} s; load average {_load()}; trajectories in collision under python-fcl: {n_bad}")
    if args.json:
        Path(args.json).write_text(json.dumps({"when": time.strftime("%Y-%m-%dT%H:%M:%S"), "rows": rows}, indent=1))
    return 0 if n_bad == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
