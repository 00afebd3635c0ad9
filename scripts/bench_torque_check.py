"""Cost of the default 1 kHz torque check: batched RNEA against one RNEA call per sample.

    python scripts/bench_torque_check.py [--repeat 5]

For every bundled Panda/UR5 scene, plans once, then times (best of ``--repeat``, same process)
the 1 kHz limit check of the returned trajectory without torque, with torque by batched RNEA
(``Robot.inverse_dynamics_batch``, Pinocchio's rneaInParallel) and with one Python RNEA call per
sample. Prints per scene and the medians; the ratios are measured in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import manipplan
from manipplan.timing import check_limits
from manipplan.timing.checked import RobotTorque

REPO = Path(__file__).resolve().parents[1]


def best(fn, repeat: int) -> float:  # noqa: ANN001
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rows = []
    print(f"{'scene':28s} {'samples':>7s} {'no torque ms':>12s} {'batched ms':>10s} {'per-sample ms':>13s}")
    for scene in sorted((REPO / "scenes").glob("*.yaml")):
        if not scene.name.startswith(("panda_", "ur5_")):
            continue
        out = manipplan.plan(scene)
        if not out.ok:
            continue
        r, tr = out.problem.robot, out.trajectory
        v = r.velocity_limits * out.options.velocity_scaling
        a = r.acceleration_limits * out.options.acceleration_scaling
        batched = RobotTorque(r)

        kw = {"rate_hz": 1000.0}
        fast = {"torque_fn": batched, "effort_max": r.effort_limits, **kw}
        slow = {"torque_fn": r.inverse_dynamics, "effort_max": r.effort_limits, **kw}
        t0 = best(lambda: check_limits(tr, v, a, **kw), args.repeat)  # noqa: B023 - called at once
        t1 = best(lambda: check_limits(tr, v, a, **fast), args.repeat)  # noqa: B023
        t2 = best(lambda: check_limits(tr, v, a, **slow), args.repeat)  # noqa: B023
        n = int(tr.duration * 1000) + 1
        rows.append((t0, t1, t2))
        print(f"{scene.stem:28s} {n:7d} {1e3 * t0:12.2f} {1e3 * t1:10.2f} {1e3 * t2:13.2f}")
    med = [statistics.median(x) for x in zip(*rows, strict=True)]
    print(f"median: no torque {1e3 * med[0]:.2f} ms, batched {1e3 * med[1]:.2f} ms, per-sample {1e3 * med[2]:.2f} ms; "
          f"per-sample / batched = {med[2] / med[1]:.1f}x")


if __name__ == "__main__":
    main()
