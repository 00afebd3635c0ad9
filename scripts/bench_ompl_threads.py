"""Can two planning attempts run at once? Two experiments with the installed ``ompl`` wheel.

1. OMPL alone (no Python callback: ``AllValidStateValidityChecker``, OMPL's own motion
   validator): two 0.3 s BKPIECE1 solves on an unsolvable problem, one after the other, then in two
   threads. If ``solve`` released the GIL, the threaded pair would take ~0.3 s on 2 cores; the
   start times of the threads show whether the second could even begin while the first solved.
2. The real case: the MBM Panda problems' two BKPIECE1 attempts (each with its own bridge and its
   own collision checker, since a checker serialises its callers with a lock), one after the
   other vs two threads; and what the second checker costs to build.

    python scripts/bench_ompl_threads.py [--mbm ../shared/mbm/panda] [--per-set 6]

Measured (2 cores, other jobs running, load 1.2-5.4): experiment 1: 0.61 s either way, the second
thread starts only when the first solve returns (``solve`` holds the GIL; only the checker's ctypes
calls let the other thread run); experiment 2: threads 0.88x-1.11x the sequential time over runs,
while the second checker costs 10-26 ms, more than the ~5 ms an attempt takes. So manipplan runs
the attempts one after another (planning/attempts.py).
"""

from __future__ import annotations

import argparse
import os
import statistics
import threading
import time
from dataclasses import replace
from pathlib import Path


def _cpp_only() -> None:
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_NONE)
    keep = []

    def planner():  # noqa: ANN202
        space = ob.RealVectorStateSpace(7)
        b = ob.RealVectorBounds(7)
        b.setLow(-1.0)
        b.setHigh(1.0)
        space.setBounds(b)
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(ob.AllValidStateValidityChecker(si))
        si.setup()
        pdef = ob.ProblemDefinition(si)
        s, g = si.allocState(), si.allocState()
        for i in range(7):
            s[i], g[i] = 0.0, 5.0  # the goal is outside the bounds: never reached
        pdef.addStartState(s)
        pdef.setGoalState(g, 1e-9)
        p = og.BKPIECE1(si)
        p.setProblemDefinition(pdef)
        p.setup()
        keep.append((space, si, pdef, s, g))
        return p

    p1, p2 = planner(), planner()
    t0 = time.perf_counter()
    p1.solve(ob.timedPlannerTerminationCondition(0.3))
    p2.solve(ob.timedPlannerTerminationCondition(0.3))
    seq = time.perf_counter() - t0
    p1, p2 = planner(), planner()
    spans: dict[int, tuple[float, float]] = {}

    def work(i: int, p) -> None:  # noqa: ANN001
        a = time.perf_counter()
        p.solve(ob.timedPlannerTerminationCondition(0.3))
        spans[i] = (a, time.perf_counter())

    th = [threading.Thread(target=work, args=(i, p)) for i, p in enumerate((p1, p2))]
    t0 = time.perf_counter()
    for t in th:
        t.start()
    for t in th:
        t.join()
    par = time.perf_counter() - t0
    starts = ", ".join(f"thread {i}: {a - t0:.3f}..{b - t0:.3f} s" for i, (a, b) in sorted(spans.items()))
    print(f"1. OMPL alone, two 0.3 s solves: one after the other {seq:.3f} s, two threads {par:.3f} s ({starts})")


def _mbm(root: Path, per_set: int) -> None:
    import numpy as np

    from manipplan.collision import make_checker
    from manipplan.planning.ompl_bridge import OmplBridge
    from manipplan.planning.registry import get_planner_spec
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    base = Robot.load("panda")
    probs = [problem_from_moveit(load_moveit(sc, rq), base, time_limit=1.0, seed=0)
             for s in sorted(p.name for p in root.iterdir() if p.is_dir()) for sc, rq in mbm_pairs(root / s)[:per_set]]
    probs = [p for p in probs if p.issue is None]
    spec = get_planner_spec("BKPIECE1")
    seq, par, build = [], [], []
    for k, p in enumerate([probs[0], *probs]):
        t0 = time.perf_counter()
        second = replace(p, planning_checker=make_checker(p.robot, p.scene, "coal"))
        tb = time.perf_counter() - t0
        b1, b2 = OmplBridge(p), OmplBridge(second)
        prm = p.settings.params
        t0 = time.perf_counter()
        b1.solve(spec, prm, 1.0, 0)
        b2.solve(spec, prm, 1.0, 1)
        ts = time.perf_counter() - t0
        th = [threading.Thread(target=b.solve, args=(spec, prm, 1.0, i)) for i, b in enumerate((b1, b2))]
        t0 = time.perf_counter()
        for t in th:
            t.start()
        for t in th:
            t.join()
        tp = time.perf_counter() - t0
        b1.close()
        b2.close()
        if k:  # the first run warms up
            seq.append(ts)
            par.append(tp)
            build.append(tb)
    ratio = statistics.median(np.array(par) / np.array(seq))
    print(f"2. MBM Panda, {len(seq)} problems, two BKPIECE1 attempts: one after the other median "
          f"{1e3 * statistics.median(seq):.2f} ms, two threads {1e3 * statistics.median(par):.2f} ms "
          f"(ratio {ratio:.2f}); a second collision checker {1e3 * statistics.median(build):.2f} ms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "mbm" / "panda"))
    ap.add_argument("--per-set", type=int, default=6)
    args = ap.parse_args()
    _cpp_only()
    if Path(args.mbm).is_dir():
        _mbm(Path(args.mbm), args.per_set)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
