"""MotionBenchMaker sets of any robot through the whole pipeline, as `manipplan plan` runs them,
with an independent check of every returned trajectory.

    python scripts/bench_mbm_robots.py --mbm ../shared/mbm/ur5 --robot ../shared/mbm/ur5/robot/ur5.urdf
    python scripts/bench_mbm_robots.py --mbm ../shared/mbm/panda --robot panda [--limit 20]
        [--sets box,table_pick] [--time-limit 1] [--planner NAME] [--seed 0]

Per problem: what `manipplan plan --moveit-scene S --moveit-request R --robot X --time-limit T`
runs (`problem_from_moveit` + `pipeline.run`; the request's planner_id unless --planner), except
that the report's clearance profile is sampled at 2 instead of 60 states (--clearance-samples;
distance queries on the UR5's non-convex meshes cost ~0.2 s each and are not part of planning). A problem is *valid* when its start and goal are
valid under the model (the pipeline reports invalid ones with a status and evidence). For every
returned trajectory, independently of the pipeline: python-fcl (a fresh fcl checker) at samples
no more than 0.01 rad apart (max over joints), position limits at those samples, and velocity /
acceleration limits (times the request's scaling) at 1 kHz; the report's robot name and DOF are
compared with the expected ones (--expect-dof).

Prints one row per set: n, valid, solved, success % of valid, median/p95 planning time [s] (all
attempts), median total (plan + time + validate) [s], median returned path length [rad], and the
independent check's failures (must be 0). ``--attempts N`` overrides the requests'
num_planning_attempts (e.g. 1 against the requests' 2, to see what the attempts cost and gain).
"""

from __future__ import annotations

import argparse
import math
import statistics
from pathlib import Path

import numpy as np

from manipplan.collision import make_checker
from manipplan.mbm import mbm_pairs
from manipplan.pipeline import PipelineOptions, run
from manipplan.resolve import problem_from_moveit
from manipplan.robot import Robot
from manipplan.scene import load_moveit


def dense_times(traj, max_step: float = 0.01) -> np.ndarray:  # noqa: ANN001
    """Sample times whose consecutive joint positions differ by at most ``max_step`` [rad]."""
    n = max(2, int(math.ceil(traj.duration * 1000)))
    while True:
        t = np.linspace(0.0, traj.duration, n)
        q = traj.sample(t)[0]
        if np.max(np.abs(np.diff(q, axis=0))) <= max_step or n > 2_000_000:
            return t
        n *= 2


def check_trajectory(out) -> list[str]:  # noqa: ANN001
    """Independent checks of one returned trajectory; the list of what failed."""
    prob, traj = out.problem, out.trajectory
    r = prob.robot
    bad: list[str] = []
    fcl = make_checker(r, prob.scene, "fcl")
    t = dense_times(traj)
    Q = traj.sample(t)[0]
    hits = [i for i, q in enumerate(Q) if not fcl.is_valid(q)]
    if hits:
        bad.append(f"fcl: {len(hits)} of {len(Q)} samples collide (first at t={t[hits[0]]:.3f} s: "
                   f"{fcl.explain(Q[hits[0]])})")
    lo = np.where(r.continuous, -np.inf, r.lower) - 1e-6
    hi = np.where(r.continuous, np.inf, r.upper) + 1e-6
    if np.any(Q < lo) or np.any(Q > hi):
        bad.append("position limits")
    tk = np.linspace(0.0, traj.duration, max(2, int(traj.duration * 1000) + 1))
    _, qd, qdd = traj.sample(tk)
    vmax = r.velocity_limits * out.options.velocity_scaling
    amax = r.acceleration_limits * out.options.acceleration_scaling
    if np.any(np.abs(qd) > vmax * (1 + 1e-3) + 1e-9):
        bad.append(f"velocity limits (peak {np.max(np.abs(qd) / vmax):.4f} of the limit)")
    if np.any(np.abs(qdd) > amax * (1 + 1e-2) + 1e-9):
        bad.append(f"acceleration limits (peak {np.max(np.abs(qdd) / amax):.4f} of the limit)")
    return bad


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", required=True, help="a folder of MBM sets (e.g. ../shared/mbm/ur5)")
    ap.add_argument("--robot", required=True, help="registry name, robot config or URDF path")
    ap.add_argument("--sets", default="")
    ap.add_argument("--limit", type=int, default=0, help="problems per set (0 = all)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--planner", default=None, help="default: each request's planner_id")
    ap.add_argument("--attempts", type=int, default=None,
                    help="planning attempts (default: each request's num_planning_attempts)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--expect-dof", type=int, default=None)
    ap.add_argument("--clearance-samples", type=int, default=2)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    root = Path(args.mbm)
    sets = args.sets.split(",") if args.sets else sorted(p.name for p in root.iterdir() if mbm_pairs(p))
    print(f"robot {args.robot}; planner {args.planner or 'request planner_id'}; time limit {args.time_limit:g} s; "
          f"attempts {args.attempts or 'request num_planning_attempts'}; seed {args.seed}")
    print(f"{'set':<18} {'n':>4} {'valid':>5} {'solved':>6} {'succ%':>6} {'plan med':>9} {'p95':>7} "
          f"{'total med':>9} {'len med':>7} {'check fails':>11}  robot/DOF")
    base = Robot.load(args.robot)
    for name in sets:
        pairs = mbm_pairs(root / name)[: args.limit or None]
        n_valid = n_solved = n_bad = 0
        plan_t: list[float] = []
        total_t: list[float] = []
        lengths: list[float] = []
        seen: set[str] = set()
        for sc, rq in pairs:
            mp = load_moveit(sc, rq)
            prob = problem_from_moveit(mp, base, name=args.planner, time_limit=args.time_limit, seed=args.seed,
                                       attempts=args.attempts)
            out = run(prob, PipelineOptions(velocity_scaling=mp.velocity_scaling,
                                            acceleration_scaling=mp.acceleration_scaling,
                                            clearance_samples=args.clearance_samples))
            r = out.problem.robot
            seen.add(f"{r.name}/{r.dof}")
            if args.expect_dof is not None and r.dof != args.expect_dof:
                n_bad += 1
                print(f"  {rq.name}: DOF {r.dof}, expected {args.expect_dof}")
            if out.problem.issue is not None:
                if args.verbose:
                    print(f"  {rq.name}: invalid problem: {out.problem.issue.value}: {out.problem.evidence[:160]}")
                continue
            n_valid += 1
            if not out.ok:
                if args.verbose:
                    print(f"  {rq.name}: {out.status.value}: {out.message[:160]}")
                continue
            n_solved += 1
            plan_t.append(out.plan.timings.get("plan", math.nan))
            total_t.append(out.timings["total"])
            lengths.append(out.plan.length)
            bad = check_trajectory(out)
            if bad:
                n_bad += 1
                print(f"  {rq.name}: INDEPENDENT CHECK FAILED: {'; '.join(bad)}")
        succ = 100.0 * n_solved / n_valid if n_valid else float("nan")
        med = statistics.median(plan_t) if plan_t else float("nan")
        p95 = float(np.percentile(plan_t, 95)) if plan_t else float("nan")
        tot = statistics.median(total_t) if total_t else float("nan")
        lmed = statistics.median(lengths) if lengths else float("nan")
        print(f"{name:<18} {len(pairs):>4} {n_valid:>5} {n_solved:>6} {succ:>6.1f} {med:>9.3f} {p95:>7.3f} "
              f"{tot:>9.3f} {lmed:>7.3f} {n_bad:>11}  {', '.join(sorted(seen))}", flush=True)


if __name__ == "__main__":
    main()
