"""manipplan's own methods (CHOMP, RRTConnect+CHOMP, APF) vs OMPL RRTConnect on the MBM sets.

    python scripts/bench_seed_methods.py [--mbm ../shared/mbm/panda] [--sets box,table_pick]
        [--per-set 10] [--methods RRTConnect,CHOMP,RRTConnect+CHOMP,APF] [--time-limit 1]
        [--seed 0] [--no-timing] [--json out.json] [--params '{"APF": {"random_walks": 10}}']

For each set and method: the first ``--per-set`` scene/request pairs are planned with
``manipplan.planning.solve`` (problems built by ``problem_from_moveit`` with coal validation)
and, unless ``--no-timing``, time-parameterized with ``manipplan.pipeline.run`` (TOPP-RA; a
run then counts as a success only if the timed trajectory passes its checks). Per set and
method it prints: success rate, median planning time over all runs, median joint-space path
length and trajectory duration over the successful runs, and for the CHOMP methods the median
objective before/after optimisation. Failure statuses are tallied (APF's local minima show up
as "timeout").
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

METHODS = "RRTConnect,CHOMP,RRTConnect+CHOMP,APF"


def _median(xs: list[float]) -> float:
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def run_one(mp: Any, robot: Any, method: str, time_limit: float, seed: int, timing: bool,
            params: dict[str, Any] | None = None) -> dict[str, Any]:
    """Plan (and time) one MBM problem with one method; a flat record."""
    from manipplan import pipeline
    from manipplan.planning import solve
    from manipplan.resolve import problem_from_moveit

    prob = problem_from_moveit(mp, robot, time_limit=time_limit, validation_backend="coal", name=method,
                               seed=seed, params=dict(params or {}))
    t0 = time.perf_counter()
    if timing:
        out = pipeline.run(prob)
        res, status, msg = out.plan, str(out.status), out.message
        duration = out.trajectory.duration if out.ok else math.nan
    else:
        res = solve(prob)
        status, msg, duration = str(res.status), res.message, math.nan
    wall = time.perf_counter() - t0
    extra = getattr(res, "extra", {}) or {}
    return {
        "method": method,
        "status": status,
        "solved": status == "solved",
        "plan_time": float(res.timings.get("plan", math.nan)),
        "wall_time": wall,
        "length": float(res.length) if res.path is not None else math.nan,
        "duration": float(duration),
        "objective_before": float(extra.get("objective_before", math.nan)),
        "objective_after": float(extra.get("objective_after", math.nan)),
        "iterations": extra.get("iterations"),
        "message": msg[:300],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--sets", default="", help="comma-separated set names (default: every set folder)")
    ap.add_argument("--per-set", type=int, default=10)
    ap.add_argument("--methods", default=METHODS)
    ap.add_argument("--time-limit", type=float, default=1.0, help="[s] planning budget per run")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-timing", action="store_true", help="skip TOPP-RA time parameterization")
    ap.add_argument("--json", default="", help="write every run record to this file")
    ap.add_argument("--params", default="{}", help='JSON: method -> planner params, e.g. \'{"APF": {"random_walks": 10}}\'')
    args = ap.parse_args(argv)

    from manipplan.resolve import mbm_pairs
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    root = Path(args.mbm)
    sets = [s for s in args.sets.split(",") if s] or sorted(p.name for p in root.iterdir() if p.is_dir())
    methods = [m for m in args.methods.split(",") if m]
    params: dict[str, dict[str, Any]] = json.loads(args.params)
    robot = Robot.load("panda")
    records: list[dict[str, Any]] = []
    for set_name in sets:
        pairs = mbm_pairs(root / set_name)[: args.per_set]
        for k, (scene_path, request_path) in enumerate(pairs):
            mp = load_moveit(scene_path, request_path)
            for method in methods:
                rec = run_one(mp, robot, method, args.time_limit, args.seed, not args.no_timing,
                              params.get(method))
                rec.update(set=set_name, problem=request_path.stem)
                records.append(rec)
                print(f"{set_name:18s} {k + 1:3d}/{len(pairs)} {method:18s} {rec['status']:14s} "
                      f"plan {rec['plan_time']:.3f} s  len {rec['length']:.2f}  dur {rec['duration']:.2f}",
                      file=sys.stderr, flush=True)

    hdr = ("| set | method | success | median plan time [s] | median length [rad] | "
           "median duration [s] | objective before -> after | failures |")
    print(hdr)
    print("|" + "---|" * 8)
    for set_name in sets:
        for method in methods:
            rs = [r for r in records if r["set"] == set_name and r["method"] == method]
            if not rs:
                continue
            ok = [r for r in rs if r["solved"]]
            fails = Counter(r["status"] for r in rs if not r["solved"])
            ob, oa = _median([r["objective_before"] for r in rs]), _median([r["objective_after"] for r in rs])
            obj = f"{ob:.2f} -> {oa:.2f}" if math.isfinite(ob) else ""
            print(f"| {set_name} | {method} | {len(ok)}/{len(rs)} | {_median([r['plan_time'] for r in rs]):.3f} | "
                  f"{_median([r['length'] for r in ok]):.2f} | {_median([r['duration'] for r in ok]):.2f} | "
                  f"{obj} | {', '.join(f'{s} {n}' for s, n in fails.items())} |")
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
