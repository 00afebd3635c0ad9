"""Wall time of a one-shot ``manipplan plan`` process (start-up included), median over runs.

Runs ``manipplan plan SCENE`` (default ``scenes/panda_table.yaml``) ``--runs`` times (default 5)
after one untimed warm-up run (disk cache, ``.pyc`` files and numba's kernel cache written), and
prints the median, min and max wall time and the median CPU time (user + sys of the process).

``--tree DIR`` (repeatable) times the ``manipplan`` package found in DIR instead of this one
(``PYTHONPATH=DIR``), e.g. an export of main for a before/after comparison: the trees' runs are
interleaved (run 1 of every tree, then run 2, ...) so that both see the same machine load.
``--exe PATH`` (repeatable) times another ``manipplan`` executable, e.g. the console script of a
non-editable install in a scratch virtualenv: run without ``PYTHONPATH`` from a temporary folder
(not this checkout), with the scene given by its absolute path; interleaved with the trees.

Python writes ``.pyc`` files unless ``PYTHONDONTWRITEBYTECODE`` is set; an installed package has
them (pip compiles on install), so by default the runs have them too (``--no-pyc`` to measure
without: every module then compiles from source, ~0.1 s more).

    python scripts/bench_startup.py [--runs 5] [--tree /tmp/main-export] [--exe /tmp/v/bin/manipplan]
                                    [--scene S.yaml]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class _Target:
    """What one row of the table times: a tree (PYTHONPATH, run from this checkout) or an
    executable (no PYTHONPATH, run from a temporary folder)."""

    label: str
    cmd: tuple[str, ...]
    cwd: Path
    pythonpath: str | None


def _run(t: _Target, env: dict[str, str]) -> tuple[float, float, int]:
    e = dict(env)
    e.pop("PYTHONPATH", None)
    if t.pythonpath is not None:
        e["PYTHONPATH"] = t.pythonpath
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(t.cmd, cwd=t.cwd, env=e, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if p.returncode not in (0, 1):
        sys.exit(f"{' '.join(t.cmd)} ({t.label}) exited {p.returncode}:\n{p.stderr}")
    return wall, cpu, p.returncode


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--scene", default="scenes/panda_table.yaml")
    ap.add_argument("--tree", action="append", default=[], help="a tree holding manipplan/ (repeatable)")
    ap.add_argument("--exe", action="append", default=[],
                    help="another manipplan executable, e.g. of a non-editable install (repeatable)")
    ap.add_argument("--no-pyc", action="store_true", help="PYTHONDONTWRITEBYTECODE=1 (no .pyc files)")
    ap.add_argument("args", nargs="*", help="more arguments for `manipplan plan` (after --)")
    a = ap.parse_args()

    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if a.no_pyc:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    exe = Path(sys.executable).with_name("manipplan")
    base = [str(exe)] if exe.exists() else [sys.executable, "-m", "manipplan.cli"]
    cmd = (*base, "plan", a.scene, *a.args)
    targets = [_Target(str(t), cmd, REPO, str(t)) for t in (Path(x).resolve() for x in a.tree)]
    if not targets and not a.exe:
        targets = [_Target(str(REPO), cmd, REPO, str(REPO))]
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as elsewhere:
        return _bench(a, targets, cmd, Path(elsewhere), env)


def _bench(a: argparse.Namespace, targets: list[_Target], cmd: tuple[str, ...], elsewhere: Path,
           env: dict[str, str]) -> int:
    scene = str((REPO / a.scene).resolve())
    targets += [_Target(x, (x, "plan", scene, *a.args), elsewhere, None) for x in a.exe]
    print(f"command: {' '.join(cmd)}  ({'no .pyc' if a.no_pyc else 'with .pyc'})")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    walls: dict[_Target, list[float]] = {t: [] for t in targets}
    cpus: dict[_Target, list[float]] = {t: [] for t in targets}
    codes: dict[_Target, set[int]] = {t: set() for t in targets}
    for t in targets:  # warm-up: disk cache, .pyc, numba's kernel cache
        _run(t, env)
    for _ in range(a.runs):
        for t in targets:
            w, c, rc = _run(t, env)
            walls[t].append(w)
            cpus[t].append(c)
            codes[t].add(rc)
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    ref = statistics.median(walls[targets[0]])
    for t in targets:
        w = walls[t]
        med = statistics.median(w)
        print(f"{t.label:40s} wall median {med:.3f} s (min {min(w):.3f}, max {max(w):.3f}; "
              f"{len(w)} runs)  cpu median {statistics.median(cpus[t]):.3f} s  exit {sorted(codes[t])}"
              + ("" if t == targets[0] else f"  ratio to first {med / ref:.2f}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
