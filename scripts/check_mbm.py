"""Check that every MotionBenchMaker problem imports; optionally validate start/goal on our robot.

    python scripts/check_mbm.py [--mbm ../shared/mbm/panda] [--sets table_pick,box] [--validate]
                                [--robot panda] [--verbose]

Without ``--validate`` only the MoveIt import is exercised (no robot, no collision checking):
per set it prints the number of problems, obstacles per scene, the shape kinds, and the load
time. With ``--validate`` each problem is also built for the robot and infeasible starts/goals
are counted (with the evidence under ``--verbose``). Exits 1 if any file fails to import.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

from manipplan.errors import ManipplanError
from manipplan.mbm import mbm_pairs
from manipplan.scene import load_moveit


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"
    ap.add_argument("--mbm", default=str(default), help="folder of problem sets")
    ap.add_argument("--sets", default="", help="comma-separated set names (default: all)")
    ap.add_argument("--validate", action="store_true", help="build each problem for the robot")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()

    root = Path(args.mbm)
    if not root.is_dir():
        print(f"no MotionBenchMaker problems at {root}", file=sys.stderr)
        return 2
    sets = (
        args.sets.split(",") if args.sets else sorted(p.name for p in root.iterdir() if p.is_dir())
    )
    robot = None
    if args.validate:
        from manipplan.resolve import problem_from_moveit
        from manipplan.robot import Robot

        robot = Robot.load(args.robot)

    failures = 0
    print(f"{'set':<18} {'n':>4} {'objects':>9} {'kinds':<28} {'load ms':>8} {'valid':>6}")
    for name in sets:
        ps = mbm_pairs(root / name)
        kinds: collections.Counter[str] = collections.Counter()
        n_obj: list[int] = []
        n_valid = 0
        t_load = 0.0
        issues: collections.Counter[str] = collections.Counter()
        for sc, rq in ps:
            t0 = time.perf_counter()
            try:
                mp = load_moveit(sc, rq)
            except ManipplanError as exc:
                failures += 1
                print(f"  IMPORT FAILED: {exc}")
                continue
            t_load += time.perf_counter() - t0
            n_obj.append(len(mp.scene.obstacles))
            kinds.update(o.shape.kind for o in mp.scene.obstacles)
            if robot is not None:
                prob = problem_from_moveit(mp, robot)
                if prob.issue is None:
                    n_valid += 1
                else:
                    issues[prob.issue.value] += 1
                    if args.verbose:
                        print(f"  {name}/{sc.name}: {prob.issue.value}: {prob.evidence}")
        objs = f"{min(n_obj, default=0)}-{max(n_obj, default=0)}"
        kind_text = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))
        valid = f"{n_valid}/{len(ps)}" if robot is not None else "-"
        ms = 1e3 * t_load / max(len(ps), 1)
        print(f"{name:<18} {len(ps):>4} {objs:>9} {kind_text:<28} {ms:>8.1f} {valid:>6}")
        for issue, n in sorted(issues.items()):
            print(f"    {issue}: {n}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
