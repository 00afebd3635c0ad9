"""Paired A/B of one switch on whole answers, in one process: every MBM problem is answered with
the switch off and on (the order alternating problem by problem), so a machine whose speed wanders
between runs minutes apart still compares like with like. Prints, per stage of
``Outcome.timings``, the median with the switch off and on and the median of the per-problem
differences (on - off) with their mean, and the ratio of the medians.

Switches (the baseline is "off"):

* ``rnea``: the compiled library's inverse dynamics for the 1 kHz torque checks
  (``MANIPPLAN_NATIVE_RNEA``; off: Pinocchio's ``rneaInParallel``);
* ``indexed``: the planner callbacks reading OMPL's states in the library
  (``SphereBroadphaseChecker.indexed_calls``; off: the states' values sliced into lists);
* ``pair-tables``: the compiled checker's self-pair cell tables (``MANIPPLAN_PAIR_TABLES``; used
  when a checker is built, so each problem is loaded again for each side);
* ``overlap``: the path's geometry certified on the library's thread while TOPP-RA times it
  (``PieceCertifier.begin``; off: certified first, then timed);
* ``gate``: TOPP-RA polling the geometry's certificate run beside it (once its constraints are set
  up, then every few stages of its passes) and stopping when it has refused the path
  (``_Verdict.gate``; off: the solve finishes and is thrown away);
* ``passes``: TOPP-RA's two passes as plain loops around toppra's stage solver
  (``timing.toppra_passes``; off: toppra's own ``TOPPRA`` class; the same trajectories);
* ``samples``: a timed trajectory's samples (the 1 kHz checks') in one pass of the library
  (``MANIPPLAN_NATIVE_SAMPLES``; off: numpy's ``path_state`` and spline evaluation; the same values);
* ``shortcut``: the path shortcut in one call of the library (``MANIPPLAN_NATIVE_SHORTCUT``; off:
  ``paths.shortcut``'s Python loop; the same paths).

    python scripts/bench_paired.py rnea [--mbm ../shared/mbm/panda] [--robot panda] [--per-set 10]
    python scripts/bench_paired.py indexed --mbm ../shared/mbm/ur5 --robot ../shared/mbm/ur5/robot/ur5.urdf --per-set 8
"""

from __future__ import annotations

import argparse
import os
import statistics
from collections.abc import Callable
from pathlib import Path

SWITCHES = "rnea, indexed, pair-tables, overlap, gate, passes, samples or shortcut"
STAGES = ("plan", "simplify", "validate", "retime", "check", "analysis", "total")


def _switch(name: str) -> tuple[Callable[[bool], None], bool]:
    """(set(on), rebuild): a function turning the switch on or off, and whether the problem must
    be loaded again after switching (the switch is read when a checker is built)."""
    if name == "rnea":
        return (lambda on: os.environ.__setitem__("MANIPPLAN_NATIVE_RNEA", "1" if on else "0")), False
    if name == "gate":
        from manipplan.timing import validated

        orig_gate = validated._Verdict.gate

        def set_gate(on: bool) -> None:
            validated._Verdict.gate = orig_gate if on else (lambda self: True)  # type: ignore[method-assign]

        return set_gate, False
    if name == "passes":
        from manipplan.timing import toppra_piece

        lean = toppra_piece._algorithm_class

        def set_passes(on: bool) -> None:
            import toppra.algorithm as talgo

            toppra_piece._algorithm_class = lean if on else (lambda: talgo.TOPPRA)  # type: ignore[assignment]

        return set_passes, False
    if name == "shortcut":
        return (lambda on: os.environ.__setitem__("MANIPPLAN_NATIVE_SHORTCUT", "1" if on else "0")), False
    if name == "samples":
        return (lambda on: os.environ.__setitem__("MANIPPLAN_NATIVE_SAMPLES", "1" if on else "0")), False
    if name == "pair-tables":
        from manipplan.collision.native import tables

        def set_tables(on: bool) -> None:
            tables.ENABLED = on  # what MANIPPLAN_PAIR_TABLES sets at import

        return set_tables, True
    if name == "indexed":
        from manipplan.collision.broadphase import SphereBroadphaseChecker

        orig = SphereBroadphaseChecker.indexed_calls

        def set_indexed(on: bool) -> None:
            SphereBroadphaseChecker.indexed_calls = orig if on else (lambda self: None)  # type: ignore[method-assign]

        return set_indexed, False
    if name == "overlap":
        from manipplan.collision.certified.validator import PieceCertifier

        orig_begin = PieceCertifier.begin

        def set_overlap(on: bool) -> None:
            if on:
                PieceCertifier.begin = orig_begin  # type: ignore[method-assign]
            elif "begin" in PieceCertifier.__dict__:
                del PieceCertifier.begin  # retime_validated then certifies before timing

        return set_overlap, False
    raise SystemExit(f"unknown switch {name!r}: {SWITCHES}")


def main() -> int:
    from manipplan.pipeline import run
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("switch", help=SWITCHES)
    ap.add_argument("--mbm", default=str(Path(__file__).resolve().parents[2] / "shared" / "mbm" / "panda"))
    ap.add_argument("--robot", default="panda", help="registry name or URDF path")
    ap.add_argument("--per-set", type=int, default=10, help="problems per set (0 = all)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    turn, rebuild = _switch(a.switch)
    root = Path(a.mbm)
    base = Robot.load(a.robot)
    sets = sorted(p.name for p in root.iterdir() if p.is_dir() and mbm_pairs(p))
    pairs = [pr for s in sets for pr in (mbm_pairs(root / s)[: a.per_set] if a.per_set else mbm_pairs(root / s))]

    def load(pr):  # noqa: ANN001, ANN202
        return problem_from_moveit(load_moveit(*pr), base, time_limit=1.0, seed=a.seed)

    probs = [(pr, load(pr)) for pr in pairs]
    probs = [(pr, p) for pr, p in probs if p.issue is None]
    if not probs:
        raise SystemExit("no valid problems")
    for on in (False, True):  # warm both paths (imports, the library, caches)
        turn(on)
        run(load(probs[0][0]) if rebuild else probs[0][1])
    times: dict[bool, dict[str, list[float]]] = {False: {}, True: {}}
    statuses: dict[bool, int] = {False: 0, True: 0}
    for k, (pr, prob) in enumerate(probs):
        for on in ((False, True) if k % 2 == 0 else (True, False)):
            turn(on)
            out = run(load(pr) if rebuild else prob)
            statuses[on] += bool(out.ok)
            for key in STAGES:
                times[on].setdefault(key, []).append(1e3 * out.timings.get(key, 0.0))
    print(f"switch {a.switch}: {len(probs)} problems of {root} ({a.robot}), each answered off and on "
          f"(alternating order); answers ok: off {statuses[False]}, on {statuses[True]}")
    print(f"{'stage':<9} {'off med':>9} {'on med':>9} {'paired diff med':>16} {'mean':>7} {'ratio':>6}   (ms)")
    for key in STAGES:
        off, on = times[False][key], times[True][key]
        d = [y - x for x, y in zip(off, on, strict=True)]
        mo, mn = statistics.median(off), statistics.median(on)
        print(f"{key:<9} {mo:9.1f} {mn:9.1f} {statistics.median(d):+16.2f} {statistics.mean(d):+7.2f} "
              f"{mn / mo if mo > 0 else float('nan'):6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
