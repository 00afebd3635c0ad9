"""Agreement and speed of the collision backends on random Panda configurations in MBM scenes.

    python scripts/bench_backends.py [--n 10000] [--scenes 4] [--seed 0]

For each scene (the first problem of each MBM set, fingers at the request's values) it draws
``n`` uniform random configurations within the joint limits and checks each with: coal through
``pin.computeCollisions`` (plain), coal with our sphere broadphase (the default), and python-fcl.
Prints agreement counts and checks/s per backend.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from manipplan.collision import make_checker
from manipplan.resolve import mbm_pairs, problem_from_moveit
from manipplan.robot import Robot
from manipplan.scene import load_moveit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    root = Path(args.mbm)
    base = Robot.load("panda")
    print(f"{'scene':<28} {'n':>6} {'free%':>6} {'fcl=coal':>9} {'fast=coal':>9} "
          f"{'coal/s':>8} {'fast/s':>8} {'fcl/s':>8}")
    tot = agree_fcl = agree_fast = 0
    for set_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        sc, rq = mbm_pairs(set_dir)[0]
        prob = problem_from_moveit(load_moveit(sc, rq), base)
        r, scene = prob.robot, prob.scene
        plain = make_checker(r, scene, "coal", broadphase=False)
        fast = make_checker(r, scene, "coal")
        fcl = make_checker(r, scene, "fcl")
        Q = r.random_q(np.random.default_rng(args.seed), args.n)
        fast.is_valid(Q[0])
        res, rate = {}, {}
        for name, c in (("coal", plain), ("fast", fast), ("fcl", fcl)):
            t0 = time.perf_counter()
            res[name] = np.array([c.is_valid(q) for q in Q])
            rate[name] = len(Q) / (time.perf_counter() - t0)
        a_fcl = int((res["fcl"] == res["coal"]).sum())
        a_fast = int((res["fast"] == res["coal"]).sum())
        tot += len(Q)
        agree_fcl += a_fcl
        agree_fast += a_fast
        label = f"{set_dir.name}/{sc.name}"
        print(f"{label:<28} {len(Q):>6} {100 * res['coal'].mean():>5.1f}% {a_fcl:>9} {a_fast:>9} "
              f"{rate['coal']:>8.0f} {rate['fast']:>8.0f} {rate['fcl']:>8.0f}")
        for k in np.flatnonzero(res["fcl"] != res["coal"])[:3]:
            print(f"   disagreement at q={np.round(Q[k], 4).tolist()}: coal {res['coal'][k]}, fcl {res['fcl'][k]}; "
                  f"coal says {plain.explain(Q[k]) or 'free'}; fcl says {fcl.explain(Q[k]) or 'free'}")
    print(f"total {tot}: python-fcl agrees with coal on {agree_fcl} ({100 * agree_fcl / tot:.3f}%), "
          f"fast coal agrees on {agree_fast} ({100 * agree_fast / tot:.3f}%)")


if __name__ == "__main__":
    main()
