"""Every exact collision check of whole MBM answers, recorded and replayed: the compiled checker's
cost per answer, and the pruned segment walk against the full walk in the same run.

``manipplan.run`` answers MBM problems (warm process; the requests' planner and attempts); every
``check``, ``segment_free`` and ``segment_between`` call on the compiled models is recorded (the planner's states and
motions, the shortcutter's segments, the retiming's waypoints), then replayed on the same models:

* **replay**: the calls as made (the pruned walk), best of ``--reps`` runs, per answer;
* **full walk**: each recorded segment checked at every state (``NativeModel.segment``, the
  bisection order, no pruning, no culling): the baseline, in the same run.

Every verdict of the replay must be the recorded one, and every pruned segment's verdict the full
walk's (mismatches are printed and fail the run with exit code 1).

    python scripts/bench_checks.py [--mbm ../shared/mbm/panda] [--robot panda] [--per-set 6] [--reps 5]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--robot", default="panda", help="registry name or URDF path")
    ap.add_argument("--per-set", type=int, default=6)
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()

    from manipplan.collision.broadphase import _segment_order
    from manipplan.collision.native import models
    from manipplan.pipeline import PipelineOptions, run
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    root = Path(args.mbm)
    base = Robot.load(args.robot)
    probs = []
    for set_dir in sorted(p for p in root.iterdir() if p.is_dir() and any(p.glob("request*.yaml"))):
        for sc, rq in mbm_pairs(set_dir)[: args.per_set]:
            p = problem_from_moveit(load_moveit(sc, rq), base, time_limit=1.0, seed=0)
            if p.issue is None:
                probs.append(p)
    if not probs:
        print(f"no valid problems under {root}", file=sys.stderr)
        return 2
    opts = PipelineOptions()
    rec: list[tuple] = []  # (model, kind, a, d, n, start_valid, verdict, checked)
    check, seg, between = models.NativeModel.check, models.NativeModel.segment_free, models.NativeModel.segment_between

    def rec_check(self, q):  # noqa: ANN001, ANN202
        r = check(self, q)
        rec.append((self, "c", np.array(q, dtype=float), None, 0, False, r, 1))
        return r

    def rec_seg(self, a, d, n, start_valid=False):  # noqa: ANN001, ANN202
        r = seg(self, a, d, n, start_valid)
        rec.append((self, "s", np.array(a, dtype=float), np.array(d, dtype=float), int(n), bool(start_valid), r[0], r[1]))
        return r

    def rec_between(self, a, b, resolution, start_valid=False):  # noqa: ANN001, ANN202
        # recorded as the segment_free call it is: the direction and step count as the library
        # computes them (the short way round continuous joints, max(1, ceil(|d| / resolution)))
        a = np.array(a, dtype=float)
        d = np.array(b, dtype=float) - a
        c = self.continuous
        d[c] = (d[c] + np.pi) % (2 * np.pi) - np.pi
        n = max(1, math.ceil(math.sqrt(float(d @ d)) / resolution))
        r = between(self, a, b, resolution, start_valid)
        rec.append((self, "s", a, d, n, bool(start_valid), r[0], r[1]))
        return r

    models.NativeModel.check, models.NativeModel.segment_free = rec_check, rec_seg
    models.NativeModel.segment_between = rec_between
    try:
        run(probs[0], opts)  # warm-up, not recorded
        rec.clear()
        for p in probs:
            run(p, opts)
    finally:
        models.NativeModel.check, models.NativeModel.segment_free = check, seg
        models.NativeModel.segment_between = between
    if not rec:
        print("no compiled checks were recorded (is the compiled checker built? "
              "python -m manipplan.collision.native)", file=sys.stderr)
        return 2
    n_seg = sum(1 for r in rec if r[1] == "s")
    print(f"robot {args.robot}, {len(probs)} answers from {root}; {len(rec)} calls recorded "
          f"({n_seg} segments, {len(rec) - n_seg} states); load average {os.getloadavg()[0]:.2f}")

    bad = recount = 0
    times = []
    for _ in range(args.reps):
        t0 = time.perf_counter()
        for m, kind, a, d, n, sv, verdict, checked in rec:
            if kind == "c":
                bad += m.check(a) != verdict
            else:
                ok, c = m.segment_free(a, d, n, sv)
                bad += ok != verdict
                recount += c != checked  # the hull queries' warm-started GJK: a slack may differ
        times.append(time.perf_counter() - t0)
    pruned_states = sum(r[7] for r in rec if r[1] == "s")
    full_states = 0
    disagree = 0
    orders: dict[tuple[int, bool], np.ndarray] = {}
    t0 = time.perf_counter()
    for m, kind, a, d, n, sv, verdict, _checked in rec:
        if kind != "s":
            continue
        order = orders.get((n, sv))
        if order is None:
            order = _segment_order(n)
            order = orders[(n, sv)] = np.ascontiguousarray(order[order != 0] if sv else order)
        j = m.segment(a, d, float(n), order)
        full = j >= len(order)
        full_states += len(order) if full else j + 1
        disagree += full != verdict
    t_full_seg = time.perf_counter() - t0
    t_seg = []
    for _ in range(args.reps):
        t0 = time.perf_counter()
        for m, kind, a, d, n, sv, _v, _c in rec:
            if kind == "s":
                m.segment_free(a, d, n, sv)
        t_seg.append(time.perf_counter() - t0)
    best = min(times)
    print(f"replay (as made): best {1e3 * best / len(probs):.2f} ms per answer (median "
          f"{1e3 * statistics.median(times) / len(probs):.2f}); verdicts differing from the recorded ones: {bad}; "
          f"segments with another count of states checked: {recount}")
    print(f"segments: pruned walk {1e3 * min(t_seg) / len(probs):.2f} ms per answer, {pruned_states} states; "
          f"full walk {1e3 * t_full_seg / len(probs):.2f} ms per answer, {full_states} states; "
          f"ratio time {min(t_seg) / t_full_seg:.2f}, states {pruned_states / max(1, full_states):.2f}; "
          f"verdicts differing from the full walk: {disagree}")
    return 1 if bad or disagree else 0


if __name__ == "__main__":
    sys.exit(main())
