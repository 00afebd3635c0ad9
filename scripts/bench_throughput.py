"""Throughput of the benchmark runner: runs/s with 1 worker vs N workers on the same small batch.

    python scripts/bench_throughput.py [--mbm ../shared/mbm/panda] [--set box] [--problems 4]
                                       [--planners RRTConnect,KPIECE1] [--runs 3] [--time-limit 0.5]
                                       [--workers 2]

Runs/s are counted from the first run started to the last recorded (worker start-up excluded);
the figure with start-up is printed too. Goal: >= 1.7x with 2 workers on 2 cores.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from manipplan.bench import BenchOptions, expand_problems, parse_planners, run_batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--set", default="box")
    ap.add_argument("--problems", type=int, default=4, help="first N problems of the set")
    ap.add_argument("--planners", default="RRTConnect,KPIECE1")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    problems = expand_problems([Path(args.mbm) / args.set], limit=args.problems)
    planners = parse_planners(args.planners)
    n_runs = len(problems) * len(planners) * args.runs
    print(f"batch: {len(problems)} problems ({args.set}) x {len(planners)} planners x {args.runs} runs = "
          f"{n_runs} runs, {args.time_limit:g} s limit")
    rates: dict[int, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-throughput-") as tmp:
        for w in (1, args.workers):
            opts = BenchOptions(planners=planners, runs=args.runs, time_limit=args.time_limit,
                                db=Path(tmp) / f"w{w}.db", workers=w, quiet=True)
            res = run_batch(problems, opts, write_log_files=False)
            rates[w] = (res.runs_per_second, res.completed / res.elapsed)
            print(f"workers {w}: {res.completed} runs, {res.run_elapsed:.1f} s running "
                  f"({res.runs_per_second:.2f} runs/s), {res.elapsed:.1f} s with start-up "
                  f"({res.completed / res.elapsed:.2f} runs/s)")
    r, r_all = (rates[args.workers][i] / rates[1][i] for i in (0, 1))
    print(f"speed-up with {args.workers} workers: {r:.2f}x (with start-up: {r_all:.2f}x); goal >= 1.7x")


if __name__ == "__main__":
    main()
