"""The certified validation of the answer, on its own: set-up + certify per MBM problem.

Every problem is solved once through :func:`manipplan.pipeline.run` (the library's defaults)
while the inputs of the certified validator are recorded: the path ``validate_path`` is given
(the planned path) and the timed trajectories ``uncertified_pieces`` / ``validate_trajectory``
are given (retiming). Then, per problem and interleaved (so the load is the same for both), a
fresh :class:`~manipplan.collision.certified.CertifiedValidator` is built and those inputs are
certified again, once with the compiled search (``search="native"``) and once with the Python
search (``search="python"``), in alternating order; the verdicts of both must agree (the script counts the
disagreements: must be 0).

Printed: medians per problem [ms] of the set-up, ``validate_path``, the pieces' certification
(all the retiming's calls), their sum, and the ratio Python / compiled; the load average.
``--clock cpu`` times with this thread's CPU time instead of the wall clock (on a machine shared
with other jobs; the work is single-threaded).

    python scripts/bench_certify.py [--mbm ../shared/mbm/panda] [--per-set 10] [--repeat 3] [--clock cpu]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np


def med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def _record(prob, run, opts):  # noqa: ANN001, ANN202
    """(paths, trajectories) the certified validator was asked about while ``run`` answered."""
    from manipplan.collision.certified import CertifiedValidator

    paths: list[np.ndarray] = []
    trajs: list = []
    vp, up = CertifiedValidator.validate_path, CertifiedValidator.uncertified_pieces

    def rec_path(self, robot, path):  # noqa: ANN001, ANN202
        paths.append(np.array(path, dtype=float))
        return vp(self, robot, path)

    def rec_pieces(self, traj):  # noqa: ANN001, ANN202
        trajs.append(traj)
        return up(self, traj)

    CertifiedValidator.validate_path, CertifiedValidator.uncertified_pieces = rec_path, rec_pieces
    try:
        out = run(prob, opts)
    finally:
        CertifiedValidator.validate_path, CertifiedValidator.uncertified_pieces = vp, up
    return out, paths, trajs


def _once(checker, robot, paths, trajs, search: str) -> tuple[float, float, float, list]:  # noqa: ANN001
    from manipplan.collision.certified import CertifiedValidator

    clock = _CLOCK[0]
    t0 = clock()
    v = CertifiedValidator(checker, search=search)
    t1 = clock()
    verdicts: list = [v.validate_path(robot, p).ok for p in paths]
    t2 = clock()
    verdicts += [tuple(v.uncertified_pieces(tr)) for tr in trajs]
    t3 = clock()
    return t1 - t0, t2 - t1, t3 - t2, verdicts


_CLOCK = [time.perf_counter]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "mbm" / "panda"))
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--per-set", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions per problem (median taken)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="wall: perf_counter; cpu: this thread's CPU time (less sensitive to other jobs)")
    args = ap.parse_args()
    _CLOCK[0] = time.perf_counter if args.clock == "wall" else time.thread_time
    os.environ.setdefault("MANIPPLAN_NATIVE", "build")

    from manipplan.collision import native
    from manipplan.pipeline import PipelineOptions, run
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    if native.library() is None:
        print(f"the compiled library is unavailable: {native.status().reason}")
        return 1
    root = Path(args.mbm)
    sets = sorted(p.name for p in root.iterdir() if p.is_dir() and p.name != "robot")
    robot = Robot.load(args.robot)
    opts = PipelineOptions()
    rows: dict[str, dict[str, list[float]]] = {}
    n_dis = n_probs = 0
    for name in sets:
        per: dict[str, list[float]] = {k: [] for k in ("setup_n", "path_n", "pieces_n", "all_n",
                                                       "setup_p", "path_p", "pieces_p", "all_p")}
        for sc, rq in mbm_pairs(root / name)[: args.per_set]:
            prob = problem_from_moveit(load_moveit(sc, rq), robot, time_limit=args.time_limit)
            if prob.issue is not None:
                continue
            _out, paths, trajs = _record(prob, run, opts)
            if not paths and not trajs:
                continue
            n_probs += 1
            reps: dict[str, list[tuple]] = {"native": [], "python": []}
            for r in range(args.repeat):  # interleaved, the order alternating (caches warmed alike)
                for search in (("native", "python") if r % 2 == 0 else ("python", "native")):
                    reps[search].append(_once(prob.checker, prob.robot, paths, trajs, search))
            if reps["native"][0][3] != reps["python"][0][3]:
                n_dis += 1
                print(f"  disagreement on {name}/{rq.name}: {reps['native'][0][3]} vs {reps['python'][0][3]}")
            for search, tag in (("native", "n"), ("python", "p")):
                s, a, b = (med([r[i] for r in reps[search]]) for i in range(3))
                per[f"setup_{tag}"].append(1e3 * s)
                per[f"path_{tag}"].append(1e3 * a)
                per[f"pieces_{tag}"].append(1e3 * b)
                per[f"all_{tag}"].append(1e3 * (s + a + b))
        rows[name] = per
    print(f"robot {args.robot}: {n_probs} problems, medians per problem [ms, {args.clock} clock]; compiled search "
          "vs Python search, interleaved")
    print(f"{'set':<18} {'setup':>7} {'path':>7} {'pieces':>7} {'sum':>7} | {'py setup':>8} {'py path':>7} "
          f"{'py piec':>7} {'py sum':>7} | {'py/c cert':>9} {'py/c sum':>8}")
    allp: dict[str, list[float]] = {}
    for name, per in [*rows.items(), ("all", None)]:
        if per is None:
            per = allp
        else:
            for k, xs in per.items():
                allp.setdefault(k, []).extend(xs)
        cn = [a + b for a, b in zip(per["path_n"], per["pieces_n"], strict=True)]
        cp = [a + b for a, b in zip(per["path_p"], per["pieces_p"], strict=True)]
        print(f"{name:<18} {med(per['setup_n']):>7.2f} {med(per['path_n']):>7.2f} {med(per['pieces_n']):>7.2f} "
              f"{med(per['all_n']):>7.2f} | {med(per['setup_p']):>8.2f} {med(per['path_p']):>7.2f} "
              f"{med(per['pieces_p']):>7.2f} {med(per['all_p']):>7.2f} | {med(cp) / med(cn):>9.1f} "
              f"{med(per['all_p']) / med(per['all_n']):>8.1f}")
    print(f"disagreements (verdicts compiled vs Python): {n_dis}; load average "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    return 0 if n_dis == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
