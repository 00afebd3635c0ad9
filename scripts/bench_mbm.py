"""Plan every MotionBenchMaker problem with one planner; print success and timings per set.

    python scripts/bench_mbm.py [--mbm ../shared/mbm/panda] [--planner RRTConnect] [--time-limit 1]
                                [--limit N] [--sets table_pick,box] [--seed 0]

Success counts problems whose start and goal are valid under our model and for which a path
was returned (every returned path was re-validated with python-fcl at 0.01 rad).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from manipplan.planning import Status, solve
from manipplan.resolve import mbm_pairs, problem_from_moveit
from manipplan.robot import Robot
from manipplan.scene import load_moveit


def pct(xs: list[float], p: float) -> float:
    return float(np.percentile(xs, p)) if xs else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--planner", default="RRTConnect")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--limit", type=int, default=0, help="problems per set (0 = all)")
    ap.add_argument("--sets", default="")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", type=float, default=None)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    root = Path(args.mbm)
    sets = args.sets.split(",") if args.sets else sorted(p.name for p in root.iterdir() if p.is_dir())
    robot = Robot.load("panda")
    print(f"planner {args.planner}, time limit {args.time_limit:g} s, seed {args.seed}")
    print(f"{'set':<18} {'n':>4} {'valid':>5} {'solved':>6} {'succ%':>6} {'plan med':>9} {'p95':>7} "
          f"{'simp med':>9} {'p95':>7} {'valid. med':>10} {'len raw':>8} {'len':>6}")
    total_valid = total_solved = 0
    for name in sets:
        pairs = mbm_pairs(root / name)
        if args.limit:
            pairs = pairs[: args.limit]
        plan_t, simp_t, val_t, lraw, lsimp = [], [], [], [], []
        n_valid = n_solved = 0
        for sc, rq in pairs:
            mp = load_moveit(sc, rq)
            kw = dict(name=args.planner, time_limit=args.time_limit, seed=args.seed)
            if args.resolution:
                kw["resolution"] = args.resolution
            prob = problem_from_moveit(mp, robot, **kw)
            if prob.issue is not None:
                if args.verbose:
                    print(f"  {sc.name}: {prob.issue.value}: {prob.evidence}")
                continue
            n_valid += 1
            t0 = time.perf_counter()
            res = solve(prob)
            if res.status is Status.SOLVED:
                n_solved += 1
                plan_t.append(res.timings["plan"])
                simp_t.append(res.timings["simplify"])
                val_t.append(res.timings["validate"])
                lraw.append(res.length_raw)
                lsimp.append(res.length)
            elif args.verbose:
                print(f"  {sc.name}: {res.status.value}: {res.message} ({time.perf_counter() - t0:.2f} s)")
        total_valid += n_valid
        total_solved += n_solved
        med = statistics.median
        print(f"{name:<18} {len(pairs):>4} {n_valid:>5} {n_solved:>6} {100 * n_solved / max(n_valid, 1):>5.1f}% "
              f"{1e3 * med(plan_t) if plan_t else float('nan'):>7.1f}ms {1e3 * pct(plan_t, 95):>5.0f}ms "
              f"{1e3 * med(simp_t) if simp_t else float('nan'):>7.1f}ms {1e3 * pct(simp_t, 95):>5.0f}ms "
              f"{1e3 * med(val_t) if val_t else float('nan'):>8.1f}ms {med(lraw) if lraw else float('nan'):>8.2f} "
              f"{med(lsimp) if lsimp else float('nan'):>6.2f}")
    print(f"total: {total_solved}/{total_valid} valid problems solved "
          f"({100 * total_solved / max(total_valid, 1):.1f}%)")


if __name__ == "__main__":
    main()
