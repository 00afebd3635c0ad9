"""Certified vs fixed-resolution checking of planned paths on MotionBenchMaker problems.

    python scripts/bench_certified.py [--mbm ../shared/mbm/panda] [--sets table_pick,box]
                                      [--per-set 10] [--time-limit 1] [--plan-per-set 4] [--seed 0]

Part 1 (final check). Every problem is solved as usual (discrete final check); every path that
reaches ``validate_for_return`` (simplified, repaired, raw) is recorded. On each candidate the
script times the planning backend's dense check at 0.01 rad (fast coal), the certified check,
and the independent python-fcl dense check at 0.01 rad, and counts refusals; a dense coal check
at 0.0005 rad classifies the disagreements (certified refusal with no sampled collision: contact
within the 0.1 mm touch tolerance or an exhausted budget; discrete acceptance with a sampled
collision: tunnelling). Medians and ratios are printed per set and overall.

Part 2 (planning). A few problems per set are solved twice: with the default motion validator
(states at ``resolution``) and with certified edges (``make_certified_checker``); planning time,
total time and success are compared.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from manipplan.collision import make_checker
from manipplan.collision.certified import CertifiedValidator, make_certified_checker
from manipplan.paths import validate_path
from manipplan.planning.context import PlanningContext
from manipplan.resolve import mbm_pairs, problem_from_moveit
from manipplan.robot import Robot
from manipplan.scene import load_moveit

# the module (``manipplan.planning.solve`` the attribute is the function of the same name)
solve_mod = importlib.import_module("manipplan.planning.solve")


def med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def timed(fn, *args):  # noqa: ANN001, ANN002, ANN201
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def final_check(root: Path, sets: list[str], per_set: int, time_limit: float, seed: int, padding: float) -> None:
    robot = Robot.load("panda")
    recorded: list[np.ndarray] = []
    original = solve_mod.validate_for_return

    def recording(problem, path, *args, **kw):  # noqa: ANN001, ANN002, ANN003, ANN202
        recorded.append(np.array(path, dtype=float))
        return original(problem, path, *args, **kw)

    solve_mod.validate_for_return = recording
    print(f"Part 1: final check of candidate paths (times per path; planning padding {padding * 1000:g} mm)")
    print(f"{'set':<18} {'probs':>5} {'paths':>5} {'disc ms':>8} {'cert ms':>8} {'fcl ms':>8} {'cert/disc':>9} "
          f"{'n cfg':>6} {'n exact':>7} {'disc ref':>8} {'cert ref':>8} {'fcl ref':>7} {'tunnel':>6} "
          f"{'graze':>5} {'build ms':>8}")
    all_rows: list[dict] = []
    try:
        for name in sets:
            rows: list[dict] = []
            n_probs = 0
            builds = []
            for sc, rq in mbm_pairs(root / name)[:per_set]:
                prob = problem_from_moveit(load_moveit(sc, rq), robot, time_limit=time_limit, seed=seed,
                                           planning_padding=padding)
                if prob.issue is not None:
                    continue
                n_probs += 1
                recorded.clear()
                solve_mod.solve(prob)
                if not recorded:
                    continue
                cert, t_build = timed(CertifiedValidator, prob.checker)
                builds.append(t_build)
                fcl = PlanningContext(prob).validator
                if fcl is prob.checker:
                    fcl = make_checker(prob.robot, prob.scene, "fcl")
                cert.validate_path(prob.robot, recorded[0][:2])  # warm-up (kernel load)
                for path in recorded:
                    disc, t_disc = timed(validate_path, prob.robot, prob.checker, path, 0.01)
                    cer, t_cert = timed(cert.validate_path, prob.robot, path)
                    fc, t_fcl = timed(validate_path, prob.robot, fcl, path, 0.01)
                    truth = validate_path(prob.robot, prob.checker, path, 0.0005).ok
                    rows.append(dict(t_disc=t_disc, t_cert=t_cert, t_fcl=t_fcl, disc=disc.ok, cert=cer.ok,
                                     fcl=fc.ok, truth=truth, n_cfg=cer.n_checked, n_exact=cer.n_exact,
                                     evidence=cer.evidence))
            all_rows += rows
            _print_row(name, n_probs, rows, builds)
    finally:
        solve_mod.validate_for_return = original
    _print_row("all", 0, all_rows, [])
    if all_rows:
        r = sum(x["t_cert"] for x in all_rows) / max(sum(x["t_disc"] for x in all_rows), 1e-12)
        print(f"total time certified / discrete over all paths: {r:.2f}")
    for x in all_rows:
        if not x["cert"] and x["truth"]:
            print(f"  certified refusal without a sampled collision: {x['evidence']}")
        if x["disc"] and not x["truth"]:
            print("  tunnelling: the 0.01 rad check accepted a path that collides at 0.0005 rad")


def _print_row(name: str, n_probs: int, rows: list[dict], builds: list[float]) -> None:
    if not rows:
        print(f"{name:<18} {n_probs:>5} {0:>5}")
        return
    td = [x["t_disc"] for x in rows]
    tc = [x["t_cert"] for x in rows]
    tf = [x["t_fcl"] for x in rows]
    ratio = med([c / max(d, 1e-9) for c, d in zip(tc, td, strict=True)])
    disc_ref = sum(not x["disc"] for x in rows)
    cert_ref = sum(not x["cert"] for x in rows)
    fcl_ref = sum(not x["fcl"] for x in rows)
    tunnel = sum(x["disc"] and not x["truth"] for x in rows)
    graze = sum((not x["cert"]) and x["truth"] for x in rows)
    print(f"{name:<18} {n_probs or '':>5} {len(rows):>5} {med(td) * 1e3:>8.2f} {med(tc) * 1e3:>8.2f} "
          f"{med(tf) * 1e3:>8.2f} {ratio:>9.2f} {med([x['n_cfg'] for x in rows]):>6.0f} "
          f"{med([x['n_exact'] for x in rows]):>7.0f} {disc_ref:>8} {cert_ref:>8} {fcl_ref:>7} {tunnel:>6} "
          f"{graze:>5} {med(builds) * 1e3 if builds else float('nan'):>8.1f}")


def thin_wall(seed: int) -> None:
    """The bundled tunnelling scene through the whole pipeline, per edge_validation mode."""
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    spec = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "panda_thin_wall.yaml")
    print("Part 0: scenes/panda_thin_wall.yaml through solve()")
    for mode in ("discrete", "certified"):
        prob = problem_from_spec(spec, edge_validation=mode, seed=seed)
        out, t = timed(solve_mod.solve, prob)
        verdict = ""
        if out.path is not None:
            verdict = "certified free" if CertifiedValidator(prob.checker).validate_path(prob.robot, out.path).ok \
                else "COLLIDES between samples"
        print(f"  edge_validation={mode:<9} {out.status.value:<12} {t:.3f} s, segment repairs "
              f"{out.extra.get('segment_repairs', 0)}; returned path: {verdict or out.message}")
    print()


def planning(root: Path, sets: list[str], per_set: int, time_limit: float, seed: int) -> None:
    robot = Robot.load("panda")
    print("\nPart 2: planning with certified edges (make_certified_checker) vs states at `resolution`")
    print(f"{'set':<18} {'mode':<10} {'n':>3} {'solved':>6} {'plan med s':>10} {'total med s':>11} "
          f"{'simp med s':>10} {'motion chk':>10}")
    for name in sets:
        res: dict[str, list] = {"discrete": [], "certified": []}
        for sc, rq in mbm_pairs(root / name)[:per_set]:
            mp = load_moveit(sc, rq)
            for mode in res:
                prob = problem_from_moveit(mp, robot, time_limit=time_limit, seed=seed, edge_validation=mode)
                if prob.issue is not None:
                    break
                if mode == "certified":
                    prob = replace(prob, planning_checker=make_certified_checker(prob.planner_checker))
                out, t_total = timed(solve_mod.solve, prob)
                res[mode].append((out.solved, out.timings.get("plan", 0.0), t_total,
                                  out.timings.get("simplify", 0.0), out.n_motion_checks))
        for mode, rows in res.items():
            if not rows:
                continue
            print(f"{name:<18} {mode:<10} {len(rows):>3} {sum(r[0] for r in rows):>6} "
                  f"{med([r[1] for r in rows]):>10.3f} {med([r[2] for r in rows]):>11.3f} "
                  f"{med([r[3] for r in rows]):>10.3f} {med([r[4] for r in rows]):>10.0f}")
        if res["discrete"] and res["certified"]:
            pr = med([c[1] / max(d[1], 1e-9) for d, c in zip(res["discrete"], res["certified"], strict=True)])
            tr = med([c[2] / max(d[2], 1e-9) for d, c in zip(res["discrete"], res["certified"], strict=True)])
            print(f"{'':<18} median ratio certified/discrete: plan {pr:.2f}, total {tr:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--sets", default="", help="comma-separated set names (default: all)")
    ap.add_argument("--per-set", type=int, default=10, help="problems per set for part 1")
    ap.add_argument("--plan-per-set", type=int, default=4, help="problems per set for part 2 (0 = skip)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planning-padding", type=float, default=0.005, help="[m] (0: paths that graze obstacles)")
    args = ap.parse_args()
    root = Path(args.mbm)
    sets = args.sets.split(",") if args.sets else sorted(p.name for p in root.iterdir() if p.is_dir())
    thin_wall(args.seed)
    if args.per_set:
        final_check(root, sets, args.per_set, args.time_limit, args.seed, args.planning_padding)
    if args.plan_per_set:
        planning(root, sets, args.plan_per_set, args.time_limit, args.seed)


if __name__ == "__main__":
    main()
