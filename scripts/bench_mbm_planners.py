"""The standard MBM planner suite: every MotionBenchMaker set x RRTConnect, PRM, KPIECE1, BITstar.

    python scripts/bench_mbm_planners.py [--mbm ../shared/mbm/panda] [--runs 1] [--time-limit 1]
                                         [--limit N] [--db mbm_planners.db] [--workers N]
                                         [--resume] [--backend local|ray] [extra manipplan bench flags]

Equivalent to ``manipplan bench <mbm>/panda --planners RRTConnect,PRM,KPIECE1,BITstar --time-limit 1``;
writes the Planner Arena database, OMPL logs (mbm_planners_logs/) and the report
(mbm_planners_report/summary.html). Interrupted? Run it again with --resume.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from manipplan.bench.cli import main as bench_main

PLANNERS = "RRTConnect,PRM,KPIECE1,BITstar"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--runs", default="1")
    ap.add_argument("--time-limit", default="1")
    ap.add_argument("--db", default="mbm_planners.db")
    args, extra = ap.parse_known_args()
    return bench_main([args.mbm, "--planners", PLANNERS, "--runs", args.runs, "--time-limit", args.time_limit,
                       "--db", args.db, *extra])


if __name__ == "__main__":
    sys.exit(main())
