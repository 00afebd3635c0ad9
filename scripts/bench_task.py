"""Whole-task time of the bundled tasks: what a user waits for.

For each task: plan_task for --seeds seeds in one (warm) process, the medians of
``timings_s.total`` (the whole answer), ``timings_s.planning`` and, as the baseline measured in
the same runs, the sum of the pipeline answers (``Outcome.timings['total']``) of the accepted
move/lin stages: the ratio says what the task layer adds (IK look-ahead, failed IK candidates,
world bookkeeping, attach/detach and gripper checks). Then the wall time of ``manipplan task
TASK --quiet`` processes (cold start included).

    nice python scripts/bench_task.py [--seeds 10] [--processes 3] [TASK.yaml ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("tasks", nargs="*", type=Path,
                    default=[ROOT / "scenes/tasks/panda_pick_place.yaml", ROOT / "scenes/tasks/ur5_pick_place.yaml"])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--processes", type=int, default=3)
    a = ap.parse_args()
    import manipplan

    print(f"load average {os.getloadavg()[0]:.2f} (2-core machine shared with other jobs: figures are noisy)")
    for path in a.tasks:
        manipplan.plan_task(path)  # warm: robot model, numba kernels, caches
        tot, plan, base, dur, ok = [], [], [], [], 0
        for seed in range(a.seeds):
            res = manipplan.plan_task(path, seed=seed)
            ok += int(res.ok)
            tot.append(res.timings["total"])
            plan.append(res.timings["planning"])
            base.append(sum(s.outcome.timings.get("total", 0.0) for s in res.stages if s.outcome is not None and s.ok))
            dur.append(res.duration)
        med = statistics.median
        print(f"{path.name}: {ok}/{a.seeds} solved; warm whole answer median {1000 * med(tot):.0f} ms "
              f"(min {1000 * min(tot):.0f}, max {1000 * max(tot):.0f}), planning {1000 * med(plan):.0f} ms; "
              f"sum of the stages' pipeline answers {1000 * med(base):.0f} ms (task layer x{med(tot) / med(base):.2f}); "
              f"task duration {med(dur):.2f} s")
        walls = []
        for _ in range(a.processes):
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "manipplan.cli", "task", str(path), "--quiet"],
                               capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
            walls.append(time.perf_counter() - t0)
            if r.returncode != 0:
                print(f"  process exit {r.returncode}: {r.stdout.strip()} {r.stderr.strip()[-300:]}")
        print(f"  `manipplan task {path.name} --quiet` process wall time median {med(walls):.2f} s "
              f"(of {a.processes}: {', '.join(f'{w:.2f}' for w in walls)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
