"""Speed of exact collision checking and of the planning pipeline on MBM problems (Panda by default).

Part 1 — states/s: every configuration the planner asked about while solving MBM problems
(RRTConnect) is re-checked by the plain coal full-model check (``pin.computeCollisions``
through Python, the straightforward baseline), by the numba sphere broadphase + coal per pair
from Python (the fallback), and by the compiled checker (sphere broadphase + coal narrowphase
in C++, :mod:`manipplan.collision.native`; built now if missing), and the compiled checker
without its self-pair cell tables (``pair_tables=False``, the baseline of the tables), and the
compiled checker called through ctypes instead of the library's CPython module (the baseline of
the module: mpn_python.hpp), single-state calls (``is_valid``) for all, interleaved per problem;
the compiled checker again in a pass of its own over the problems (each problem's states in a
row, as a planner asks them: a check that the interleaving does not leave it cold; measured
0.87-1.18x the interleaved rate, no systematic difference); and the compiled checker as the
planner calls it (``indexed_calls``: OMPL states, read by the library); each one's
disagreements with plain coal must be 0. Then the planner's motion checks
replayed through its motion callback (the pruned segment walk): states checked per CPU second, and
their verdicts against plain coal on every state of a motion at the planning resolution.

Part 2 — per MBM set: success on valid problems, median and p95 of plan, simplify and retime
times, with our default settings.

    python scripts/bench_speed.py [--states 100000] [--per-set 25] [--time-limit 1]
    python scripts/bench_speed.py --mbm ../shared/mbm/ur5 --robot ../shared/mbm/ur5/robot/ur5.urdf --skip-pipeline
    python scripts/bench_speed.py --padded ...   # part 1 with the planner's padding, as it checks
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from manipplan.collision import make_checker
from manipplan.collision.broadphase import _warm_up
from manipplan.planning import PlannerSettings, Status, solve
from manipplan.resolve import mbm_pairs, problem_from_moveit
from manipplan.robot import Robot
from manipplan.scene import load_moveit


def p95(xs: list[float]) -> float:
    return float(np.percentile(xs, 95)) if xs else float("nan")


def med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--robot", default="panda", help="registry name or URDF path (e.g. the MBM UR5's)")
    ap.add_argument("--states", type=int, default=100_000, help="states to compare (part 1)")
    ap.add_argument("--per-set", type=int, default=25, help="problems per set (part 2; 0 = all)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--skip-states", action="store_true")
    ap.add_argument("--skip-pipeline", action="store_true")
    ap.add_argument("--padded", action="store_true",
                    help="part 1 on the scenes as the planner checks them (the planner's padding, 5 mm on MBM "
                         "problems) instead of as given")
    ap.add_argument("--simplifier-per-set", type=int, default=15, help="problems per set (part 3; 0 = skip)")
    args = ap.parse_args()
    root = Path(args.mbm)
    sets = sorted(p.name for p in root.iterdir() if p.is_dir() and mbm_pairs(p))
    base = Robot.load(args.robot)

    if not args.skip_states:
        print("== part 1: exact checking, states sampled from planning on MBM scenes")
        per_problem = max(1, int(1.3 * args.states) // (len(sets) * 25))  # some problems record fewer
        rows = []  # (problem, states)
        for name in sets:
            for sc, rq in mbm_pairs(root / name)[:25]:
                prob = problem_from_moveit(load_moveit(sc, rq), base, time_limit=args.time_limit,
                                           validation_backend="coal")
                if prob.issue is not None:
                    continue
                pc = prob.planner_checker
                pc.record = []
                motions: list[tuple[np.ndarray, np.ndarray, float]] = []
                seg = pc.segment_valid

                def recorded(a, b, resolution, *, start_valid=False, _seg=seg, _m=motions):  # noqa: ANN001, ANN202
                    _m.append((np.array(a, dtype=float), np.array(b, dtype=float), float(resolution)))
                    return _seg(a, b, resolution, start_valid=start_valid)

                pc.segment_valid = recorded  # the planner's motions (the bridge binds this attribute)
                solve(prob)
                del pc.segment_valid
                Q = np.vstack(pc.record) if pc.record else np.zeros((0, base.dof))
                pc.record = None
                if len(Q) == 0:
                    continue
                rng = np.random.default_rng(0)
                if len(Q) > per_problem:
                    Q = Q[rng.choice(len(Q), per_problem, replace=False)]
                rows.append((prob, Q, motions))
        n = sum(len(Q) for _, Q, _ in rows)
        from manipplan.collision import native

        lib = native.library()
        if lib is None and native.status().reason.startswith("not built"):
            native.build()
            native._STATE.clear()
            lib = native.library()
        print(f"compiled checker: {native.status().path or '-'} ({native.status().reason})")
        # wall (perf_counter) and CPU time of this thread (thread_time: what one core spends,
        # unaffected by other processes sharing the machine)
        wall = {"plain": 0.0, "numba": 0.0, "native": 0.0, "notables": 0.0, "ctypes": 0.0, "planner": 0.0, "own": 0.0}
        cpu = dict(wall)
        disagree = dis_nat = n_free = 0

        def timed(kind: str, f, Q: np.ndarray) -> list[bool]:  # noqa: ANN001
            w, c = time.perf_counter(), time.thread_time()
            out = [f(q) for q in Q]
            cpu[kind] += time.thread_time() - c
            wall[kind] += time.perf_counter() - w
            return out

        kept = []  # (checker, states, plain coal's verdicts): the compiled checker's own pass below
        mot = {"motions": 0, "checked": 0, "grid": 0, "cpu": 0.0, "audited": 0, "audit_states": 0, "disagree": 0}
        for prob, Q, motions in rows:
            scene = prob.planner_checker.scene if args.padded else prob.scene
            plain = make_checker(prob.robot, scene, "coal", broadphase=False)
            fast = make_checker(prob.robot, scene, "coal")
            nat = fast.native
            fast.native = None  # this one: numba + Python per pair
            _warm_up(fast)
            fast.is_valid(Q[0])  # compile/warm
            a = timed("plain", plain.is_valid, Q)
            b = timed("numba", fast.is_valid, Q)
            disagree += sum(x != y for x, y in zip(a, b, strict=True))
            n_free += sum(a)
            if nat is not None:
                # the same compiled checker without the self pairs' cell tables (the baseline)
                fast.native = type(nat)(nat._lib, fast, pair_tables=False)
                e = timed("notables", fast.is_valid, Q)
                fast.native = nat
                c = timed("native", fast.is_valid, Q)
                if nat._fast_check is not None:  # the same model called through ctypes (the baseline of the module)
                    keep, nat._fast_check = nat._fast_check, None
                    g = timed("ctypes", fast.is_valid, Q)
                    nat._fast_check = keep
                    dis_nat += sum(x != y for x, y in zip(a, g, strict=True))
                calls = fast.indexed_calls()
                if calls is not None:  # as the planner asks: OMPL's states through its callback
                    si = _ompl_space(base.dof)
                    states = [_state(si, q) for q in Q]
                    p = timed("planner", calls[0], states)
                    dis_nat += sum(x != y for x, y in zip(a, p, strict=True))
                    _motions(prob, fast, calls[1], plain, motions, si, mot)
                dis_nat += sum(x != y for x, y in zip(a, c, strict=True)) + sum(x != y for x, y in zip(a, e, strict=True))
                kept.append((fast, Q, a))
        # the compiled checker in a pass of its own, each problem's states one after another as a
        # planner asks them: above, each problem's compiled run follows ~0.1 s of plain coal and the
        # other checkers on the same problem (were its caches left cold, this rate would be higher)
        for fast, Q, a in kept:
            dis_nat += sum(x != y for x, y in zip(a, timed("own", fast.is_valid, Q), strict=True))
        print(f"states compared: {n} ({100 * n_free / max(n, 1):.1f}% free) from {len(rows)} problems, "
              f"{'with the planner padding' if args.padded else 'scenes as given'}; "
              f"load average {os.getloadavg()[0]:.1f}")

        def line(label: str, kind: str) -> str:
            return (f"{label:<36}{n / cpu[kind]:10.0f} states/s CPU ({1e6 * cpu[kind] / n:.1f} us/state), "
                    f"{n / wall[kind]:8.0f} wall")

        print(line("plain coal (pin.computeCollisions):", "plain"))
        print(line("numba spheres + coal per pair:", "numba")
              + f"  {cpu['plain'] / cpu['numba']:.1f}x plain, disagreements: {disagree}")
        if lib is not None:
            print(line("compiled, no self-pair tables:", "notables")
                  + f"  {cpu['plain'] / cpu['notables']:.1f}x plain")
            print(line("compiled (C++ spheres + coal):", "native")
                  + f"  {cpu['plain'] / cpu['native']:.1f}x plain, {cpu['numba'] / cpu['native']:.1f}x numba, "
                  f"{cpu['notables'] / cpu['native']:.2f}x no tables, disagreements (any): {dis_nat}")
            if cpu["own"]:
                print(line("compiled, in a pass of its own:", "own")
                      + f"  each problem's states in a row, as a planner asks them ({cpu['native'] / cpu['own']:.2f}x "
                      "interleaved)")
            if cpu["ctypes"]:
                print(line("compiled, called through ctypes:", "ctypes")
                      + f"  the module's calls {cpu['ctypes'] / cpu['native']:.2f}x faster")
            if cpu["planner"]:
                print(line("compiled, the planner's callback:", "planner")
                      + f"  (OMPL states read by the library: {cpu['native'] / cpu['planner']:.2f}x is_valid on rows)")
            if mot["cpu"]:
                print(f"{'compiled, the planner motion checks:':<36}{mot['checked'] / mot['cpu']:10.0f} states checked/s CPU "
                      f"({mot['motions']} motions, {mot['checked']} states checked of {mot['grid']} at the planning "
                      f"resolution: {mot['grid'] / mot['cpu']:.0f} states/s proved); against plain coal on every "
                      f"state of {mot['audited']} motions ({mot['audit_states']} states): {mot['disagree']} verdicts differ")
        else:
            print(f"compiled checker unavailable: {native.status().reason}")

    if args.skip_pipeline:
        if args.simplifier_per_set:
            simplifier_comparison(root, args.simplifier_per_set, args.time_limit, args.robot)
        return
    print(f"\n== part 2: pipeline per MBM set (RRTConnect, {args.time_limit:g} s, our defaults)")
    print(f"{'set':<18} {'valid':>5} {'succ%':>6} {'plan med':>9} {'p95':>7} {'simp med':>9} {'p95':>7} "
          f"{'retime med':>10} {'p95':>7} {'total med':>9} {'fcl ok':>7}")
    try:
        from manipplan.timing import retime  # noqa: F401
        have_timing = True
    except ImportError:
        have_timing = False
    for name in sets:
        pairs = mbm_pairs(root / name)
        if args.per_set:
            pairs = pairs[: args.per_set]
        plan_t, simp_t, ret_t, tot_t = [], [], [], []
        valid = solved = fcl_ok = 0
        for sc, rq in pairs:
            prob = problem_from_moveit(load_moveit(sc, rq), base, time_limit=args.time_limit,
                                       validation_backend="coal")
            if prob.issue is not None:
                continue
            valid += 1
            res = solve(prob)
            if res.status is not Status.SOLVED:
                continue
            solved += 1
            plan_t.append(res.timings["plan"])
            simp_t.append(res.timings["simplify"])
            tr = 0.0
            if have_timing:
                from manipplan.timing import retime

                r = prob.robot
                t0 = time.perf_counter()
                retime(res.path, r.velocity_limits, r.acceleration_limits, joint_names=r.joint_names)
                tr = time.perf_counter() - t0
                ret_t.append(tr)
            tot_t.append(res.timings["plan"] + res.timings["simplify"] + tr)
            # independent check of what was returned (not timed)
            from manipplan.paths import validate_path

            fcl = make_checker(prob.robot, prob.scene, "fcl")
            fcl_ok += validate_path(prob.robot, fcl, res.path, 0.01).ok
        print(f"{name:<18} {valid:>5} {100 * solved / max(valid, 1):>5.1f}% {1e3 * med(plan_t):>7.1f}ms "
              f"{1e3 * p95(plan_t):>5.0f}ms {1e3 * med(simp_t):>7.1f}ms {1e3 * p95(simp_t):>5.0f}ms "
              f"{1e3 * med(ret_t):>8.1f}ms {1e3 * p95(ret_t):>5.0f}ms {1e3 * med(tot_t):>7.1f}ms {fcl_ok:>4}/{solved}")
    if args.simplifier_per_set:
        simplifier_comparison(root, args.simplifier_per_set, args.time_limit, args.robot)





MOTIONS_PER_PROBLEM = 120  # replayed motion checks per problem (the planner's, in its order)
AUDITED_PER_PROBLEM = 12  # of those, checked state by state by plain coal


def _motions(prob, fast, motion_valid, plain, motions, si, mot: dict) -> None:  # noqa: ANN001
    """The planner's recorded motions replayed through its motion callback (OMPL states, the
    compiled pruned walk, the start assumed valid as OMPL does): states checked per CPU second;
    the first ``AUDITED_PER_PROBLEM`` also by plain coal at every state a + d t / n, t = 1..n
    (the walk's verdict must be theirs)."""
    import math

    robot = prob.robot
    todo = motions[:MOTIONS_PER_PROBLEM]
    pairs = [(_state(si, a), _state(si, b)) for a, b, _res in todo]
    n0 = fast.n_checks
    c = time.thread_time()
    verdicts = [motion_valid(sa, sb, res) for (sa, sb), (_, _, res) in zip(pairs, todo, strict=True)]
    mot["cpu"] += time.thread_time() - c
    mot["checked"] += fast.n_checks - n0
    mot["motions"] += len(todo)
    for k, (a, b, res) in enumerate(todo):
        d = np.asarray(robot.distance(a, b), dtype=float)
        steps = max(1, math.ceil(float(np.linalg.norm(d)) / res))
        mot["grid"] += steps
        if k < AUDITED_PER_PROBLEM:
            free = all(plain.is_valid(a + d * (t / steps)) for t in range(1, steps + 1))
            mot["audited"] += 1
            mot["audit_states"] += steps
            mot["disagree"] += int(free != verdicts[k])


def _state(si, q: np.ndarray):  # noqa: ANN001, ANN202 - an OMPL state holding q
    st = si.allocState()
    for i, v in enumerate(np.asarray(q, dtype=float).tolist()):
        st[i] = v
    return st


def _ompl_space(dof: int):  # noqa: ANN202 - ompl.base.SpaceInformation
    """A SpaceInformation over a dof-dimensional joint box, to allocate OMPL states in."""
    from ompl import base as ob

    space = ob.RealVectorStateSpace(dof)
    b = ob.RealVectorBounds(dof)
    b.setLow(-1e3)
    b.setHigh(1e3)
    space.setBounds(b)
    si = ob.SpaceInformation(space)
    _ompl_space.keep = (space, si)  # type: ignore[attr-defined]  # states live as long as their space
    return si


def simplifier_comparison(root: Path, per_set: int, time_limit: float, robot: str = "panda") -> None:
    """Part 3: our budgeted shortcutter vs OMPL's PathSimplifier on the same raw paths."""
    from manipplan.paths import path_length, shortcut, validate_path
    from manipplan.planning.ompl_bridge import OmplBridge

    base = Robot.load(robot)
    print("\n== part 3: simplification of the same raw RRTConnect paths")
    print(f"{'set':<18} {'n':>3} {'raw len':>8} {'ours len':>8} {'ours ms':>8} {'OMPL len':>8} {'OMPL ms':>8} "
          f"{'time ratio':>10} {'len ratio':>9}")
    for set_dir in sorted(p for p in root.iterdir() if p.is_dir() and mbm_pairs(p)):
        rows = []
        for sc, rq in mbm_pairs(set_dir)[:per_set]:
            # both simplifiers check new segments at the pipeline's shortcut step (OMPL's through
            # the motion validator, whose step is the problem's resolution)
            prob = problem_from_moveit(load_moveit(sc, rq), base, time_limit=time_limit, simplify=False,
                                       validation_backend="coal", resolution=PlannerSettings().dense_resolution)
            if prob.issue is not None:
                continue
            res = solve(prob)
            if res.raw_path is None or res.status is not Status.SOLVED:
                continue
            raw = res.raw_path
            chk = prob.planner_checker
            t0 = time.perf_counter()
            ours = shortcut(prob.robot, chk.is_valid, raw, resolution=prob.dense_resolution,
                            time_limit=prob.settings.simplify_time_limit, rng=np.random.default_rng(0))
            t1 = time.perf_counter()
            bridge = OmplBridge(prob)
            try:
                t2 = time.perf_counter()
                theirs = bridge.simplify(raw, prob.settings.simplify_time_limit)
                t3 = time.perf_counter()
            finally:
                bridge.close()
            ok = validate_path(prob.robot, prob.checker, ours, 0.01).ok
            rows.append((path_length(prob.robot, raw), path_length(prob.robot, ours), t1 - t0,
                         path_length(prob.robot, theirs), t3 - t2, ok))
        if not rows:
            continue
        a = np.array([r[:5] for r in rows])
        m = np.median(a, axis=0)
        print(f"{set_dir.name:<18} {len(rows):>3} {m[0]:>8.2f} {m[1]:>8.2f} {1e3 * m[2]:>8.1f} {m[3]:>8.2f} "
              f"{1e3 * m[4]:>8.1f} {np.median(a[:, 4] / a[:, 2]):>9.1f}x {np.median(a[:, 1] / a[:, 3]):>9.3f}"
              f"   (ours valid at 0.01: {sum(r[5] for r in rows)}/{len(rows)})")


def _main() -> None:
    main()


if __name__ == "__main__":
    _main()
