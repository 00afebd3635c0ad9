"""Constrained planning speed: scenes/panda_upright_cup.yaml (or another scene with constraints)
for seeds 0..N-1 at the scene's own budget, through ``manipplan.pipeline.run``.

Prints per seed: status, plan time, total time, and the largest constraint angle over the timed
trajectory sampled at 1 kHz (must be <= the tolerance).

    python scripts/bench_constrained.py [--scene scenes/panda_upright_cup.yaml] [--seeds 10]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(Path(__file__).resolve().parents[1] / "scenes" / "panda_upright_cup.yaml"))
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()

    from manipplan.pipeline import run
    from manipplan.planning import Status
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    spec = load_scene(args.scene)
    print(f"{spec.name}: budget {spec.planner.time_limit:g} s, planner {spec.planner.name}")
    ok, plans, totals = 0, [], []
    for seed in range(args.seeds):
        prob = problem_from_spec(spec, seed=seed)
        out = run(prob)
        worst = float("nan")
        if out.status is Status.SOLVED:
            _t, q, _qd, _qdd = out.trajectory.sample_uniform(1000.0)
            worst = max(max(c.angle(prob.robot, x) for x in q) for c in prob.constraints)
            held = all(worst <= c.tolerance + 1e-9 for c in prob.constraints)
            ok += held
            plans.append(out.timings["plan"])
            totals.append(out.timings["total"])
        print(f"seed {seed}: {out.status.value:<10} plan {out.timings.get('plan', float('nan')):6.3f} s  "
              f"total {out.timings['total']:6.3f} s  max angle {worst:.4f} rad")
    med = statistics.median
    print(f"solved with the constraint held at every 1 kHz sample: {ok}/{args.seeds}; "
          f"median plan {med(plans) if plans else float('nan'):.3f} s, median total {med(totals) if totals else float('nan'):.3f} s")
    return 0 if ok == args.seeds else 1


if __name__ == "__main__":
    raise SystemExit(main())
