"""The planner's motion-check step: MoveIt's default for the robot against a fixed baseline step.

Every valid problem of the MotionBenchMaker sets under ``--mbm`` (the first ``--per-set`` of each
set) is answered twice in one warm process with :func:`manipplan.pipeline.run`: with the library's
default ``resolution`` (MoveIt's step for the robot, :func:`manipplan.planning.problem.default_resolution`)
and with ``--baseline`` rad, in alternating order (so that neither gains from the other's warm
caches). Printed: the medians of the stages [ms], the medians and means of the per-problem
differences (default minus baseline), how many answers returned the same trajectory duration,
the per-problem ratio of the durations, segment repairs and failures. Figures are paired, so a
machine that slows down during the run shifts both columns alike.

    python scripts/bench_resolution.py [--per-set 100] [--baseline 0.03]
    python scripts/bench_resolution.py --mbm ../shared/mbm/ur5 --robot ../shared/mbm/ur5/robot/ur5.urdf
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
from collections import defaultdict
from pathlib import Path

STAGES = ("plan", "simplify", "validate", "retime", "check", "analysis", "total")


def _default_mbm() -> Path:
    repo = Path(__file__).resolve().parents[1]
    return repo.parent / "shared" / "mbm" / "panda"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(_default_mbm()))
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--per-set", type=int, default=100, help="problems per set (0 = all)")
    ap.add_argument("--baseline", type=float, default=0.03, help="[rad] the step compared with the default")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from manipplan.pipeline import run
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    root = Path(args.mbm)
    base = Robot.load(args.robot)
    sets = sorted(p.name for p in root.iterdir() if p.is_dir() and mbm_pairs(p))
    probs = []
    for name in sets:
        pairs = mbm_pairs(root / name)
        for sc, rq in pairs[: args.per_set] if args.per_set else pairs:
            p = problem_from_moveit(load_moveit(sc, rq), base, time_limit=args.time_limit, seed=args.seed)
            if p.issue is None:
                probs.append(p)
    if not probs:
        raise SystemExit(f"no valid problems under {root}")
    step = probs[0].resolution
    print(f"{len(probs)} problems from {', '.join(sets)}; default step {step:.4f} rad, baseline {args.baseline:g} rad")
    run(probs[0])  # warm-up
    rows: dict[str, dict[str, list[float]]] = {"default": defaultdict(list), "baseline": defaultdict(list)}
    for i, p in enumerate(probs):
        variants = {"default": p, "baseline": dataclasses.replace(
            p, settings=dataclasses.replace(p.settings, resolution=args.baseline))}
        for mode in (("default", "baseline") if i % 2 == 0 else ("baseline", "default")):
            o = run(variants[mode])
            r = rows[mode]
            for k in STAGES:
                r[k].append(o.timings.get(k, 0.0) * 1e3)
            r["duration"].append(o.trajectory.duration if o.ok else math.nan)
            r["repairs"].append(float(o.plan.extra.get("segment_repairs", 0)))
            r["failed"].append(0.0 if o.ok else 1.0)
    d, b = rows["default"], rows["baseline"]
    print(f"{'stage':>9} {'baseline':>9} {'default':>9} {'diff med':>9} {'diff mean':>9}   [ms]")
    for k in STAGES:
        diff = [x - y for x, y in zip(d[k], b[k], strict=True)]
        print(f"{k:>9} {statistics.median(b[k]):9.2f} {statistics.median(d[k]):9.2f} "
              f"{statistics.median(diff):+9.2f} {statistics.mean(diff):+9.2f}")
    tot = statistics.median(d["total"]) / statistics.median(b["total"])
    print(f"whole answer: default / baseline median {tot:.3f}")
    ratio = [x / y for x, y in zip(d["duration"], b["duration"], strict=True) if x == x and y == y]
    same = sum(abs(r - 1.0) < 1e-9 for r in ratio)
    if ratio:
        print(f"trajectory duration default / baseline: median {statistics.median(ratio):.4f}, mean "
              f"{statistics.mean(ratio):.4f}, max {max(ratio):.3f}; the same duration in {same} of {len(ratio)}")
    print(f"segment repairs: baseline {int(sum(b['repairs']))}, default {int(sum(d['repairs']))}; "
          f"failed: baseline {int(sum(b['failed']))}, default {int(sum(d['failed']))}")


if __name__ == "__main__":
    main()
