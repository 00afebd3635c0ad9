"""Soak test: thousands of planning runs; every returned trajectory re-checked independently.

Runs come from two sources, interleaved:

* MotionBenchMaker problems (``--mbm``, default ``../shared/mbm/panda``: every ``<set>/sceneNNNN`` +
  ``requestNNNN`` pair, cycled with a new seed each time), loaded with
  :func:`manipplan.scene.load_moveit` and :func:`manipplan.resolve.problem_from_moveit`;
* random scenes: a random robot of the registry, 1-6 random boxes / spheres / cylinders around it,
  a random collision-free start and goal within the joint limits, random limit scalings.

Each run goes through ``manipplan.pipeline.run(problem, PipelineOptions(independent_check=False))``
with coal as the planning *and* validation backend, so python-fcl is never used by the pipeline.
Every trajectory the pipeline returns is then re-checked here:

* collisions with python-fcl (``make_checker(robot, scene, "fcl")``) on
  ``timing.collision_samples(traj, max_step=0.01)``;
* limits with ``timing.check_limits`` at 1 kHz against the scaled velocity and acceleration limits
  and the position limits, and at rest at both ends;
* the ends: it starts at the problem's start and ends at a member of its goal set.

A trajectory failing any of these is *invalid* (must be 0); an exception or a dead or hung worker is
a *crash* (must be 0). Planning failures (timeout, invalid_start, ...) are statuses, not errors.

python-fcl 0.7.0.11 reports false sphere-vs-mesh collisions (depth = the sphere's radius, the
sphere clearly apart from the mesh); such hits get a second opinion, which lives in the fcl
backend itself
(``FclChecker._confirm``: exact closest-point distance to the triangles).

    python scripts/soak.py --runs 300                  # a few minutes on 2 cores
    python scripts/soak.py --runs 5000 --time-limit 1  # the long soak (about 1.5 h on 2 cores)

Exit code 0 when there were no invalid trajectories and no crashes, else 1.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import traceback
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DEFAULT_MBM = REPO.parent / "shared" / "mbm" / "panda"


@dataclass(frozen=True)
class Task:
    index: int
    kind: str  # "mbm" | "random"
    seed: int
    time_limit: float  # [s]
    simplify_time_limit: float  # [s]
    scene: str = ""  # MBM scene file
    request: str = ""  # MBM request file


# ------------------------------------------------------------------------------ worker side

_ROBOTS: dict[str, Any] = {}
_REACH: dict[str, float] = {}


def _robot(name: str) -> Any:
    from manipplan.robot import Robot

    if name not in _ROBOTS:
        _ROBOTS[name] = Robot.load(name)
    return _ROBOTS[name]


def _reach(robot: Any) -> float:
    """Largest distance of the tip from the world origin over random configurations [m]."""
    import numpy as np

    if robot.name not in _REACH:
        rng = np.random.default_rng(0)
        d = [float(np.linalg.norm(robot.fk(q)[:3, 3])) for q in robot.random_q(rng, 64)]
        _REACH[robot.name] = max(0.2, max(d))
    return _REACH[robot.name]


def _random_quat(rng: Any) -> tuple[float, float, float, float]:
    import numpy as np

    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def _random_problem(task: Task) -> tuple[Any, float, float, str]:
    """(problem, velocity scaling, acceleration scaling, label) of a random scene."""
    import numpy as np

    from manipplan.collision import make_checker
    from manipplan.planning.problem import PlannerSettings, build_problem
    from manipplan.registry import available_robots
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    rng = np.random.default_rng(task.seed)
    names = available_robots()
    name = names[int(rng.integers(len(names)))]
    robot = _robot(name)
    reach = _reach(robot)
    for _attempt in range(30):
        obstacles = []
        for i in range(int(rng.integers(1, 7))):
            kind = ("box", "sphere", "cylinder")[int(rng.integers(3))]
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            centre = reach * rng.uniform(0.35, 1.1) * d
            s = reach * rng.uniform(0.04, 0.3)
            if kind == "box":
                shape = Shape("box", size=tuple(float(x) for x in s * rng.uniform(0.3, 1.0, size=3)))
            elif kind == "sphere":
                shape = Shape("sphere", radius=float(s / 2))
            else:
                shape = Shape("cylinder", radius=float(s / 3), length=float(s * rng.uniform(0.5, 2.0)))
            pose = Pose(tuple(float(x) for x in centre), _random_quat(rng))
            obstacles.append(Obstacle(f"{kind}{i}", shape, pose))
        scene = Scene(obstacles=tuple(obstacles), name=f"random{task.seed}")
        checker = make_checker(robot, scene, "coal")
        qs = robot.random_q(rng, 80)
        ok = qs[checker.is_valid_batch(qs)]
        if len(ok) >= 2:
            far = np.argmax(np.linalg.norm(robot.distance(ok[0], ok[1:]), axis=1)) + 1
            q_start, q_goal = ok[0], ok[far]
            break
    else:  # nothing valid around this robot: plan in free space
        scene = Scene(name=f"random{task.seed}-empty")
        q_start, q_goal = robot.random_q(rng, 2)
    settings = PlannerSettings(time_limit=task.time_limit, seed=task.seed % (2**32), validation_backend="coal",
                               simplify_time_limit=task.simplify_time_limit)
    problem = build_problem(robot, scene, q_start, q_goal, settings)
    vs, acc = float(rng.uniform(0.2, 1.0)), float(rng.uniform(0.2, 1.0))
    return problem, vs, acc, f"random:{name}:{len(scene.obstacles)}obst:seed{task.seed}"


def _mbm_problem(task: Task) -> tuple[Any, float, float, str]:
    from manipplan.resolve import problem_from_moveit
    from manipplan.scene import load_moveit

    mp = load_moveit(task.scene, task.request)
    problem = problem_from_moveit(mp, _robot("panda"), time_limit=task.time_limit, seed=task.seed % (2**32),
                                  validation_backend="coal", simplify_time_limit=task.simplify_time_limit)
    label = f"mbm:{Path(task.scene).parent.name}/{Path(task.request).stem}:seed{task.seed}"
    return problem, mp.velocity_scaling, mp.acceleration_scaling, label


def _recheck(problem: Any, traj: Any, vs: float, acc: float) -> tuple[str, int]:
    """('' when the trajectory is valid, else why not; python-fcl false positives overruled)."""
    import numpy as np

    from manipplan.collision import make_checker
    from manipplan.timing import check_limits, collision_samples

    robot = problem.robot
    t, qs = collision_samples(traj, max_step=0.01)
    fcl = make_checker(robot, problem.scene, "fcl")
    ok = fcl.is_valid_batch(qs)
    overruled = 0  # python-fcl's false sphere-vs-mesh hits are now settled inside FclChecker._confirm
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        coal = make_checker(robot, problem.scene, "coal")
        other = "free" if coal.is_valid(qs[k]) else coal.explain(qs[k])
        return f"fcl: collision at t={t[k]:.3f} s: {fcl.explain(qs[k])} (coal: {other})", overruled
    lower = np.where(robot.continuous, -1e9, robot.lower)
    upper = np.where(robot.continuous, 1e9, robot.upper)
    lim = check_limits(traj, robot.velocity_limits * vs, robot.acceleration_limits * acc, rate_hz=1000.0,
                       position_lower=lower, position_upper=upper)
    if lim.violations:
        return f"limits: {lim.summary()}", overruled
    if not lim.at_rest:
        return f"not at rest at the ends (start {lim.start_speed:.3g}, end {lim.end_speed:.3g} rad/s)", overruled
    q0, q1 = traj.sample(np.array([0.0, traj.duration]))[0]
    if np.linalg.norm(robot.distance(problem.q_start, q0)) > 1e-6:
        return f"starts {np.linalg.norm(robot.distance(problem.q_start, q0)):.2e} rad away from the start", overruled
    if min(np.linalg.norm(robot.distance(g, q1)) for g in problem.q_goals) > 1e-4:
        return "does not end at a member of the goal set", overruled
    return "", overruled


def run_task(task: Task) -> dict[str, Any]:
    """One soak run; never raises (exceptions are reported as crashes)."""
    import logging

    logging.getLogger("manipplan").setLevel(logging.ERROR)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"index": task.index, "kind": task.kind, "label": "", "status": "", "invalid": "",
                           "crash": "", "samples": 0}
    try:
        from manipplan.pipeline import PipelineOptions, run

        problem, vs, acc, out["label"] = _mbm_problem(task) if task.kind == "mbm" else _random_problem(task)
        res = run(problem, PipelineOptions(independent_check=False, velocity_scaling=vs, acceleration_scaling=acc))
        out["status"] = res.status.value
        out["message"] = res.message
        if res.trajectory is not None:
            out["checked"] = True
            out["invalid"], out["fcl_false_positives"] = _recheck(problem, res.trajectory, vs, acc)
    except Exception as exc:  # noqa: BLE001 - a crash is what the soak is looking for
        out["crash"] = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=6)}"
    out["time"] = time.perf_counter() - t0
    return out


# ------------------------------------------------------------------------------ parent side


def make_tasks(n: int, *, seed: int, time_limit: float, simplify_time_limit: float, mbm: Path | None,
               mbm_fraction: float) -> list[Task]:
    import random

    from manipplan.resolve import mbm_pairs

    pairs: list[tuple[Path, Path]] = []
    if mbm is not None and mbm.is_dir():
        for d in sorted(p for p in mbm.iterdir() if p.is_dir()):
            pairs += mbm_pairs(d)
    rnd = random.Random(seed)
    order = list(range(len(pairs)))
    rnd.shuffle(order)
    tasks = []
    k_mbm = 0
    for i in range(n):
        s = seed * 100_003 + i
        if pairs and rnd.random() < mbm_fraction:
            sc, rq = pairs[order[k_mbm % len(order)]]
            k_mbm += 1
            tasks.append(Task(i, "mbm", s, time_limit, simplify_time_limit, str(sc), str(rq)))
        else:
            tasks.append(Task(i, "random", s, time_limit, simplify_time_limit))
    return tasks


def _kill(pool: ProcessPoolExecutor) -> None:
    for p in list(getattr(pool, "_processes", {}).values()):
        try:
            p.kill()
        except Exception:  # noqa: BLE001, S110
            pass
    pool.shutdown(wait=False, cancel_futures=True)


def soak(tasks: list[Task], workers: int, *, hang_after: float, say: Any = print) -> list[dict[str, Any]]:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # fresh interpreters: no state shared with the parent
    results: list[dict[str, Any]] = []
    todo = list(reversed(tasks))
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    running: dict[Future, tuple[Task, float]] = {}
    t0 = time.perf_counter()
    last = t0
    try:
        while todo or running:
            while todo and len(running) < 2 * workers:
                task = todo.pop()
                running[pool.submit(run_task, task)] = (task, time.perf_counter())
            done, _ = wait(list(running), timeout=5.0, return_when=FIRST_COMPLETED)
            broken = False
            for f in done:
                task, _ = running.pop(f)
                try:
                    results.append(f.result())
                except BrokenProcessPool:
                    broken = True
                    results.append({"index": task.index, "kind": task.kind, "label": task.kind, "status": "",
                                    "invalid": "", "crash": "worker process died (segfault or killed)", "time": 0.0})
            now = time.perf_counter()
            hung = [(f, tk) for f, (tk, ts) in running.items() if now - ts > hang_after]
            if hung or broken:
                hung_ids = {id(f) for f, _ in hung}
                for f, (task, _) in list(running.items()):
                    if id(f) in hung_ids or broken:
                        why = f"hung (killed after {hang_after:.0f} s)" if id(f) in hung_ids else \
                            "lost with a dead worker"
                        results.append({"index": task.index, "kind": task.kind, "label": task.kind, "status": "",
                                        "invalid": "", "crash": why, "time": 0.0})
                    else:  # innocent bystander of a hang: run it again
                        todo.append(task)
                running.clear()
                _kill(pool)
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
            if now - last > 30:
                last = now
                rate = len(results) / (now - t0)
                say(f"  ... {len(results)}/{len(tasks)} runs, {rate:.2f} runs/s", flush=True)
    finally:
        _kill(pool) if running else pool.shutdown(wait=True)
    return sorted(results, key=lambda r: r["index"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=300, help="number of planning runs (default 300)")
    ap.add_argument("--time-limit", type=float, default=1.0, help="planning time limit per run [s] (default 1)")
    ap.add_argument("--simplify-time-limit", type=float, default=0.25, help="simplification budget [s]")
    ap.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--mbm", type=Path, default=DEFAULT_MBM, help="folder of MotionBenchMaker sets")
    ap.add_argument("--mbm-fraction", type=float, default=0.5, help="share of MBM runs (default 0.5)")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error(f"--runs must be >= 1, got {args.runs}")
    if not (math.isfinite(args.time_limit) and args.time_limit > 0):
        ap.error(f"--time-limit must be > 0, got {args.time_limit}")
    if not (math.isfinite(args.simplify_time_limit) and args.simplify_time_limit > 0):
        ap.error(f"--simplify-time-limit must be > 0, got {args.simplify_time_limit}")
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    if not 0 <= args.mbm_fraction <= 1:
        ap.error(f"--mbm-fraction must be in [0, 1], got {args.mbm_fraction}")
    if args.seed < 0:
        ap.error(f"--seed must be >= 0, got {args.seed}")
    mbm = args.mbm if args.mbm.is_dir() else None
    if mbm is None and args.mbm_fraction > 0:
        print(f"note: no MotionBenchMaker folder at {args.mbm}; random scenes only")
    tasks = make_tasks(args.runs, seed=args.seed, time_limit=args.time_limit,
                       simplify_time_limit=args.simplify_time_limit, mbm=mbm, mbm_fraction=args.mbm_fraction)
    print(f"soak: {len(tasks)} runs ({sum(t.kind == 'mbm' for t in tasks)} MBM, "
          f"{sum(t.kind == 'random' for t in tasks)} random scenes), {args.time_limit:g} s limit, "
          f"{args.workers} workers", flush=True)
    t0 = time.perf_counter()
    hang_after = 3 * (args.time_limit + args.simplify_time_limit) + 180.0
    results = soak(tasks, args.workers, hang_after=hang_after)
    dt = time.perf_counter() - t0

    statuses = Counter(r["status"] or "crash" for r in results)
    by_kind = {k: Counter(r["status"] or "crash" for r in results if r["kind"] == k) for k in ("mbm", "random")}
    invalid = [r for r in results if r["invalid"]]
    crashes = [r for r in results if r["crash"]]
    checked = sum(1 for r in results if r.get("checked"))
    print(f"\nruns: {len(results)} in {dt:.0f} s ({len(results) / dt:.2f} runs/s, {args.workers} workers)")
    print("statuses: " + ", ".join(f"{k} {v}" for k, v in statuses.most_common()))
    for k, c in by_kind.items():
        if c:
            print(f"  {k}: " + ", ".join(f"{s} {v}" for s, v in c.most_common()))
    refused = [r for r in results if r["status"] in ("timing_failed", "approximate", "invalid_path")]
    for r in refused[:20]:  # what the library said when it returned no trajectory (not errors)
        print(f"  refused {r['label']}: {r['status']}: {str(r.get('message', ''))[:160]}")
    print(f"trajectories re-checked (python-fcl collisions at <= 0.01 rad steps, limits at 1 kHz, ends): {checked}")
    fp = [r for r in results if r.get("fcl_false_positives")]
    print(f"python-fcl sphere-vs-mesh false positives overruled (settled in FclChecker): {sum(r['fcl_false_positives'] for r in fp)} "
          f"samples in {len(fp)} trajectories")
    print(f"invalid trajectories: {len(invalid)}")
    for r in invalid[:10]:
        print(f"  {r['label']}: {r['invalid']}")
    print(f"crashes: {len(crashes)}")
    for r in crashes[:10]:
        print(f"  {r['label'] or r['kind']} (run {r['index']}): {r['crash']}")
    return 0 if not invalid and not crashes else 1


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
