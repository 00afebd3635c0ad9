"""IK benchmark: success rate and median time per registered robot.

Targets are FK of random in-limit configurations (reachable by construction). Success means
converged to 0.1 mm / 0.001 rad with every joint within limits.

    python scripts/bench_ik.py [--n 1000] [--robots panda,ur5] [--seed 0]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from manipplan.ik import solve_ik
from manipplan.registry import available_robots
from manipplan.robot import Robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--robots", default=",".join(available_robots()))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"{'robot':<10} {'dof':>3} {'success':>8} {'median ms':>10} {'p95 ms':>8} {'attempts(mean)':>14}")
    for name in args.robots.split(","):
        robot = Robot.load(name)
        rng = np.random.default_rng(args.seed)
        times, ok, attempts = [], 0, []
        for _ in range(args.n):
            T = robot.fk(robot.random_q(rng))
            t0 = time.perf_counter()
            res = solve_ik(robot, T, rng=rng, q_seed=robot.home)
            times.append(time.perf_counter() - t0)
            attempts.append(res.attempts)
            if res.success and res.q is not None:
                assert robot.within_limits(res.q)
                ok += 1
        times.sort()
        print(
            f"{name:<10} {robot.dof:>3} {100 * ok / args.n:>7.1f}% {1e3 * statistics.median(times):>10.2f} "
            f"{1e3 * times[int(0.95 * len(times))]:>8.2f} {statistics.mean(attempts):>14.2f}"
        )


if __name__ == "__main__":
    main()
