"""manipplan against MPLib on the same MotionBenchMaker problems, in the same run.

MPLib (https://github.com/haosulab/MPlib, ``pip install mplib``) needs numpy < 2, so it runs in
its own virtualenv (``--mplib-python``, default ``$MPLIB_PYTHON`` or ``/work/mplib-venv/bin/python``),
as a worker process (``scripts/_mplib_worker.py``) fed the problems one by one over a pipe. For
every problem, in turn:

* manipplan: :func:`manipplan.pipeline.run` (warm process; ``timings_s``: plan, simplify,
  certified validation, TOPP-RA + certification of the timed spline, 1 kHz limit check,
  analysis = the whole answer);
* MPLib: its plan time is OMPL RRTConnect alone (``simplify=False``, MPLib's default
  ``rrt_range`` 0.1); its answer is what ``Planner.plan_qpos`` runs, timed in a second search:
  RRTConnect with its simplification (``simplify=True``) then ``Planner.TOPP`` (TOPP-RA,
  velocity + acceleration limits, sampled at MPLib's default 0.1 s). MPLib does not re-check
  the timed trajectory for collisions or limits.

Both get the same robot (``--robot``: example-robot-data's Panda URDF/SRDF by default, its
collision meshes, fingers as the problem holds them; or any URDF with its SRDF beside it, e.g.
the MBM UR5's, handed to MPLib as a copy of the URDF with the collision meshes manipplan resolved), the same world objects (boxes, cylinders, spheres at their world poses,
as manipplan reads the MoveIt scene), the scene's allowed collision pairs, the same velocity and
acceleration limits and the same planning budget (``--time-limit``, 1 s). manipplan plans with
``--planner`` (default RRTConnect, MPLib's only planner) and ``--attempts`` (default 1: MPLib
plans once); ``--planner request`` uses the requests' planner_id and num_planning_attempts.

Printed per set: problems, solved by each, medians [ms] of manipplan's plan and total and of
MPLib's plan, plan + simplify, TOPP-RA and the answer (plan + simplify + TOPP-RA), each over the
problems that system solved, and the ratios (manipplan / MPLib) of the medians over the problems
both solved: plan (target <= 0.1) and whole answer (target <= 0.3). Also the ratios over all sets
and how many problems each solved within the budget.

    python scripts/bench_mplib.py [--per-set 25] [--sets box,table_pick] [--mplib-python PY]
    python scripts/bench_mplib.py --mbm ../shared/mbm/ur5 --robot ../shared/mbm/ur5/robot/ur5.urdf --rrt-range 0
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def med(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def _default_mbm() -> Path:
    repo = HERE.parent
    for p in (repo.parent / "shared" / "mbm" / "panda", repo.parent.parent / "shared" / "mbm" / "panda"):
        if p.is_dir():
            return p
    return repo.parent / "shared" / "mbm" / "panda"


def _robot_message(robot, tmp: Path) -> dict:  # noqa: ANN001
    """What the worker needs to build MPLib's Planner for manipplan's robot: example-robot-data's
    files as they are, any other robot as a copy of its URDF in ``tmp`` whose collision meshes
    are the files manipplan resolved (relative to ``tmp``: MPLib reads them from the URDF's folder) and without visual elements, with its SRDF."""
    urdf = Path(robot.urdf_path)
    spec_srdf = str(robot.spec.srdf or "")
    share = next((p for p in urdf.parents if (p / "example-robot-data").is_dir()), None)
    limits = {"joints": list(robot.joint_names), "vmax": robot.velocity_limits.tolist(),
              "amax": robot.acceleration_limits.tolist(), "move_group": robot.tip_frame}
    if spec_srdf.startswith("package://") and share is not None:
        # MPLib resolves the replaced package:// paths from the URDF's folder
        return {"urdf": str(urdf), "srdf": str(share / spec_srdf[len("package://"):]),
                "package_dir": os.path.relpath(share, urdf.parent) + "/", **limits}
    if not spec_srdf or not Path(spec_srdf).is_file():
        sys.exit(f"bench_mplib: robot {robot.name}: MPLib needs an SRDF file, got {spec_srdf!r}")
    import xml.etree.ElementTree as ET

    from manipplan.robot_files import _resolved_urdf_text, package_dirs

    root = ET.fromstring(_resolved_urdf_text(str(urdf), tuple(package_dirs(robot.spec.package_dirs))))
    for link in root.findall("link"):
        for v in link.findall("visual"):
            link.remove(v)
        for mesh in link.findall("collision/geometry/mesh"):  # MPLib reads them from the URDF's folder
            mesh.set("filename", os.path.relpath(mesh.get("filename") or "", tmp))
    out = tmp / urdf.name
    out.write_text(ET.tostring(root, encoding="unicode"))
    return {"urdf": str(out), "srdf": str(Path(spec_srdf).resolve()), "package_dir": "", **limits}


def _problem_message(prob, name: str, time_limit: float, rrt_range: float, time_step: float) -> dict:  # noqa: ANN001
    obstacles = []
    for o in prob.scene.obstacles:
        s = o.shape
        ob = {"name": o.name, "kind": s.kind, "T": o.pose.matrix().tolist()}
        if s.kind == "box":
            ob["size"] = list(s.size)
        elif s.kind == "sphere":
            ob["radius"] = s.radius
        elif s.kind in ("cylinder", "capsule"):
            ob.update(radius=s.radius, length=s.length)
        elif s.kind == "mesh" and s.mesh_path:
            ob.update(mesh_path=str(s.mesh_path), scale=list(s.scale))
        else:
            raise ValueError(f"{name}: obstacle {o.name} ({s.kind}) cannot be sent to MPLib")
        obstacles.append(ob)
    if prob.scene.attached:
        raise ValueError(f"{name}: attached objects are not sent to MPLib")
    held = dict(prob.robot.fixed_values)
    if "panda_finger_joint1" in held:  # example-robot-data's finger 2 mimics finger 1
        held.setdefault("panda_finger_joint2", held["panda_finger_joint1"])
    allowed = [sorted(p) for p in prob.scene.allowed_pairs if len(p) == 2]
    return {"name": name, "q_start": prob.q_start.tolist(), "q_goal": prob.q_goals[0].tolist(), "held": held,
            "obstacles": obstacles, "allowed": allowed, "time_limit": time_limit, "rrt_range": rrt_range,
            "time_step": time_step}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(_default_mbm()))
    ap.add_argument("--robot", default="panda", help="registry name or URDF path (SRDF beside it)")
    ap.add_argument("--per-set", type=int, default=25, help="problems per set (0 = all)")
    ap.add_argument("--sets", default="", help="comma-separated set names (default: every folder)")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--planner", default="RRTConnect", help="manipplan's planner, or 'request' (planner_id)")
    ap.add_argument("--attempts", type=int, default=1, help="manipplan's planning attempts (0: the request's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rrt-range", type=float, default=0.1, help="MPLib's RRTConnect range (its default 0.1)")
    ap.add_argument("--time-step", type=float, default=0.1, help="MPLib's TOPP sample step [s] (its default)")
    ap.add_argument("--mplib-python", default=os.environ.get("MPLIB_PYTHON", "/work/mplib-venv/bin/python"))
    ap.add_argument("--json", help="write every problem's figures here")
    args = ap.parse_args()

    from manipplan.pipeline import PipelineOptions, run
    from manipplan.planning import Status
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    root = Path(args.mbm)
    sets = [s for s in args.sets.split(",") if s] or sorted(
        p.name for p in root.iterdir() if p.is_dir() and mbm_pairs(p))
    base = Robot.load(args.robot)
    opts = PipelineOptions()
    settings: dict = {"time_limit": args.time_limit, "seed": args.seed}
    if args.planner != "request":
        settings["name"] = args.planner
    if args.attempts > 0:
        settings["attempts"] = args.attempts

    worker = subprocess.Popen([args.mplib_python, str(HERE / "_mplib_worker.py")], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, bufsize=1)
    assert worker.stdin is not None and worker.stdout is not None

    def ask(msg: dict) -> dict:
        worker.stdin.write(json.dumps(msg) + "\n")
        worker.stdin.flush()
        line = worker.stdout.readline()
        if not line:
            sys.exit(f"bench_mplib: the MPLib worker ({args.mplib_python}) exited (code {worker.wait()})")
        return json.loads(line)

    tmp = Path(tempfile.mkdtemp(prefix="bench_mplib_"))
    hello = ask({"robot": _robot_message(base, tmp)})
    if "error" in hello:
        sys.exit(f"bench_mplib: {hello['error']}")
    # warm-up both (kernels, first calls)
    sc, rq = mbm_pairs(root / sets[0])[0]
    wp = problem_from_moveit(load_moveit(sc, rq), base, **settings)
    run(wp, opts)
    ask(_problem_message(wp, "warm-up", args.time_limit, args.rrt_range, args.time_step))

    print(f"manipplan {args.planner} (attempts {args.attempts or 'from the request'}) vs MPLib {hello.get('mplib')} "
          f"RRTConnect (range {args.rrt_range:g}), {args.time_limit:g} s budget; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    head = (f"{'set':<17} {'n':>3} {'mp ok':>5} {'ML ok':>5} | {'mp plan':>8} {'mp total':>8} | {'ML plan':>8} "
            f"{'ML p+s':>8} {'ML topp':>8} {'ML sum':>8} | {'plan x':>6} {'total x':>7}")
    print(head + "   (medians, ms; x = manipplan / MPLib)")
    rows: list[dict] = []
    agg: dict[str, list[float]] = {k: [] for k in ("mp_plan", "mp_total", "ml_plan", "ml_total")}  # both solved
    for name in sets:
        pairs = mbm_pairs(root / name)
        if args.per_set:
            pairs = pairs[: args.per_set]
        per: dict[str, list[float]] = {k: [] for k in ("mp_plan", "mp_total", "ml_plan", "ml_ps", "ml_topp", "ml_total")}
        pair: dict[str, list[float]] = {k: [] for k in ("mp_plan", "mp_total", "ml_plan", "ml_total")}
        n = ok_mp = ok_ml = 0
        for sc, rq in pairs:
            prob = problem_from_moveit(load_moveit(sc, rq), base, **settings)
            if prob.issue is not None:
                continue
            try:
                msg = _problem_message(prob, f"{name}/{rq.stem}", args.time_limit, args.rrt_range, args.time_step)
            except ValueError as exc:
                print(f"  skipped: {exc}")
                continue
            n += 1
            out = run(prob, opts)
            ml = ask(msg)
            row = {"set": name, "problem": rq.name, "manipplan_status": out.status.value,
                   "manipplan_ms": {k: 1e3 * v for k, v in out.timings.items()},
                   "mplib_status": ml.get("status"),
                   "mplib_ms": {k[:-2]: 1e3 * v for k, v in ml.items() if k.endswith("_s")}}
            rows.append(row)
            both = out.status is Status.SOLVED and "total_s" in ml
            if both:  # the ratios compare the problems both solved
                pair["mp_plan"].append(1e3 * out.timings["plan"])
                pair["mp_total"].append(1e3 * out.timings["total"])
                pair["ml_plan"].append(1e3 * ml["plan_s"])
                pair["ml_total"].append(1e3 * ml["total_s"])
            if out.status is Status.SOLVED:
                ok_mp += 1
                per["mp_plan"].append(1e3 * out.timings["plan"])
                per["mp_total"].append(1e3 * out.timings["total"])
            if ml.get("status") == "Exact solution" or "total_s" in ml:
                per["ml_plan"].append(1e3 * ml["plan_s"])
            if "total_s" in ml:
                ok_ml += 1
                per["ml_ps"].append(1e3 * ml["plan_simplify_s"])
                per["ml_topp"].append(1e3 * ml["topp_s"])
                per["ml_total"].append(1e3 * ml["total_s"])
        for k in agg:
            agg[k] += pair[k]
        m = {k: med(v) for k, v in per.items()}
        r = {k: med(v) for k, v in pair.items()}
        print(f"{name:<17} {n:>3} {ok_mp:>5} {ok_ml:>5} | {m['mp_plan']:>8.1f} {m['mp_total']:>8.1f} | "
              f"{m['ml_plan']:>8.1f} {m['ml_ps']:>8.1f} {m['ml_topp']:>8.1f} {m['ml_total']:>8.1f} | "
              f"{r['mp_plan'] / r['ml_plan']:>6.2f} {r['mp_total'] / r['ml_total']:>7.2f}")
    r = {k: med(v) for k, v in agg.items()}
    print(f"{'all (both solved)':<17} {len(agg['mp_total']):>3} {'':>5} {'':>5} | {r['mp_plan']:>8.1f} "
          f"{r['mp_total']:>8.1f} | {r['ml_plan']:>8.1f} {'':>8} {'':>8} {r['ml_total']:>8.1f} | "
          f"{r['mp_plan'] / r['ml_plan']:>6.2f} {r['mp_total'] / r['ml_total']:>7.2f}")
    n_all = len(rows)
    print(f"solved at {args.time_limit:g} s: manipplan {sum(r_['manipplan_status'] == 'solved' for r_ in rows)}/{n_all}, "
          f"MPLib {sum('total' in r_['mplib_ms'] for r_ in rows)}/{n_all}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    worker.stdin.close()
    worker.wait(timeout=30)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
