"""Jerk-limited trajectories on MBM problems: limits at 1 kHz and the duration cost of jerk limiting.

    python scripts/bench_jerk_mbm.py [--mbm ../shared/mbm/panda] [--problems 20] [--seed 0]

For ``--problems`` MotionBenchMaker Panda problems (taken round-robin from the sets), plans once
with ``jerk=True`` (RRTConnect, seeded; the jerk-limited trajectory goes through the same
validation as any other) and checks on the 1 kHz samples: finite-difference jerk within the
robot's jerk limits and within the Franka datasheet's, |qd| and |qdd| within the scaled limits,
|qdd| at both ends <= 1 % of the acceleration limit, zero velocity at both ends, and the worst
torque by RNEA outside manipplan. The duration cost is the jerk-limited duration against the
unlimited-jerk TOPP-RA duration of the same path (both from the same run). Prints one row per
problem and the median cost; exits 1 on any violation.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _independent_rnea import IndependentDynamics  # noqa: E402

import manipplan  # noqa: E402
from manipplan.mbm import mbm_pairs  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATASHEET = np.array([7500, 3750, 5000, 6250, 7500, 10000, 10000], dtype=float)  # [rad/s^3]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(REPO.parent / "shared" / "mbm" / "panda"))
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    root = Path(args.mbm)
    sets = [mbm_pairs(d) for d in sorted(p for p in root.iterdir() if p.is_dir())]
    todo = [s[i] for i in range(max(len(s) for s in sets)) for s in sets if i < len(s)]  # round-robin
    costs: list[float] = []
    bad = 0
    dyn = None
    print(f"{'problem':36s} {'T_jerk s':>8s} {'T_topp s':>8s} {'cost %':>7s} {'jerk %':>7s} "
          f"{'jerk/ds %':>9s} {'|qdd| ends %':>12s} {'torque %':>8s}")
    for sc, rq in todo:
        if len(costs) + bad >= args.problems:
            break
        out = manipplan.plan(moveit_scene=sc, moveit_request=rq, robot="panda", seed=args.seed, jerk=True)
        label = f"{sc.parent.name}/{rq.stem}"
        if not out.ok:
            print(f"{label:36s} not solved: {out.status.value}")
            continue
        r = out.problem.robot
        dyn = dyn or IndependentDynamics(r)
        t, q, qd, qdd = out.trajectory.sample_uniform(1000.0)
        vmax = r.velocity_limits * out.options.velocity_scaling
        amax = r.acceleration_limits * out.options.acceleration_scaling
        jmax = r.jerk_limits * out.options.jerk_scaling
        jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None]
        j_pct = 100 * float(np.max(np.abs(jerk) / jmax))
        ds_pct = 100 * float(np.max(np.abs(jerk) / DATASHEET))
        ends = 100 * float(max(np.max(np.abs(qdd[0]) / amax), np.max(np.abs(qdd[-1]) / amax)))
        tq, _ = dyn.worst_pct(q, qd, qdd)
        ok = (j_pct <= 100 + 1e-6 and ds_pct <= 100 + 1e-6 and ends <= 1.0 and not qd[0].any()
              and not qd[-1].any() and np.all(np.abs(qd) <= vmax * (1 + 1e-3))
              and np.all(np.abs(qdd) <= amax * (1 + 1e-2)) and tq <= 100 + 1e-6)
        cost = out.timing.jerk_cost_pct
        costs.append(cost)
        bad += not ok
        print(f"{label:36s} {out.trajectory.duration:8.3f} {out.timing.unlimited_jerk_duration:8.3f} "
              f"{cost:7.2f} {j_pct:7.1f} {ds_pct:9.1f} {ends:12.3f} {tq:8.1f}" + ("" if ok else "  VIOLATION"))
    if costs:
        print(f"\n{len(costs)} problems; median duration cost of jerk limiting {statistics.median(costs):.2f} % "
              f"(max {max(costs):.2f} %); violations: {bad}")
    return 0 if bad == 0 and costs else 1


if __name__ == "__main__":
    sys.exit(main())
