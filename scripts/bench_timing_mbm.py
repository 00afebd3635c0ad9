"""TOPP-RA on the MotionBenchMaker solutions: compute time, duration, trapezoidal comparison.

    python scripts/bench_timing_mbm.py [--per-set 25] [--torque] [--repeat 3]

Each MBM problem is planned (RRTConnect, 1 s, simplified and re-validated); the returned path is
retimed with TOPP-RA under the Panda's velocity and acceleration limits (and torque limits with
``--torque``) with the 1 kHz limit validation included; the fastest of ``--repeat`` runs counts
(the machine is shared). Prints per set: median / p95 retime ms, median duration, median
trapezoidal duration and saving %, peak velocity/acceleration utilisation, and limit violations.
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
from manipplan.timing import TimingOptions, check_limits, retime, trapezoidal


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--per-set", type=int, default=25)
    ap.add_argument("--torque", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    base = Robot.load("panda")
    opts = TimingOptions(use_torque=args.torque)
    print(f"TOPP-RA on MBM solutions ({'velocity+acceleration+torque' if args.torque else 'velocity+acceleration'} limits)")
    print(f"{'set':<18} {'n':>3} {'retime med':>10} {'p95':>7} {'dur med':>8} {'trap med':>8} {'saving':>7} "
          f"{'peak v%':>7} {'peak a%':>7} {'viol':>4}")
    all_t = []
    for set_dir in sorted(p for p in Path(args.mbm).iterdir() if p.is_dir()):
        ts, dur, trap, sav, pv, pa = [], [], [], [], [], []
        viol = 0
        for sc, rq in mbm_pairs(set_dir)[: args.per_set]:
            prob = problem_from_moveit(load_moveit(sc, rq), base, validation_backend="coal")
            if prob.issue is not None:
                continue
            res = solve(prob)
            if res.status is not Status.SOLVED:
                continue
            r = prob.robot
            best = np.inf
            traj = None
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                traj = retime(res.path, r.velocity_limits, r.acceleration_limits, joint_names=r.joint_names,
                              options=opts, torque_fn=r.inverse_dynamics if args.torque else None,
                              effort_max=r.effort_limits if args.torque else None)
                best = min(best, time.perf_counter() - t0)
            assert traj is not None
            lim = check_limits(traj, r.velocity_limits, r.acceleration_limits, rate_hz=1000.0)
            viol += not lim.ok
            td = trapezoidal(res.path, r.velocity_limits, r.acceleration_limits).duration
            ts.append(best)
            dur.append(traj.duration)
            trap.append(td)
            sav.append(100 * (1 - traj.duration / td))
            pv.append(100 * float(np.max(lim.velocity_utilisation)))
            pa.append(100 * float(np.max(lim.acceleration_utilisation)))
        all_t += ts
        med = statistics.median
        print(f"{set_dir.name:<18} {len(ts):>3} {1e3 * med(ts):>8.1f}ms {1e3 * np.percentile(ts, 95):>5.1f}ms "
              f"{med(dur):>7.3f}s {med(trap):>7.3f}s {med(sav):>6.1f}% {med(pv):>7.1f} {med(pa):>7.1f} {viol:>4}")
    print(f"all: {len(all_t)} paths, retime median {1e3 * statistics.median(all_t):.1f} ms")


if __name__ == "__main__":
    main()
