"""MPLib side of ``scripts/bench_mplib.py``; runs in MPLib's own virtualenv (MPLib needs numpy < 2).

Reads JSON lines on stdin: first ``{"robot": {...}}`` (URDF, SRDF, package folder, move group,
joint names and velocity/acceleration limits), then one problem per line (start, goal, held
joints, world obstacles with 4x4 poses, allowed pairs, planning time; MPLib's OMPL seeds itself). For each problem it
replaces the planning world's objects and runs what ``Planner.plan_qpos`` runs, timed step by
step: OMPL RRTConnect (``simplify=False``), ``OMPLPlanner.simplify_path`` and ``Planner.TOPP``
(TOPP-RA, velocity + acceleration limits). Writes one JSON line per problem. Does not import
manipplan.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np


def _geometry(fcl, ob: dict):  # noqa: ANN001, ANN202
    kind = ob["kind"]
    if kind == "box":
        return fcl.Box(np.asarray(ob["size"], dtype=float))
    if kind == "sphere":
        return fcl.Sphere(float(ob["radius"]))
    if kind == "cylinder":
        return fcl.Cylinder(float(ob["radius"]), float(ob["length"]))
    if kind == "capsule":
        return fcl.Capsule(float(ob["radius"]), float(ob["length"]))
    if kind == "mesh" and ob.get("mesh_path"):
        return fcl.load_mesh_as_BVH(ob["mesh_path"], np.asarray(ob.get("scale", [1, 1, 1]), dtype=float))
    raise ValueError(f"obstacle {ob['name']}: shape {kind!r} not supported by this worker")


def main() -> int:
    import mplib
    import mplib.collision_detection.fcl as fcl
    import toppra as ta

    ta.setup_logging("WARNING")
    robot = json.loads(sys.stdin.readline())["robot"]
    planner = mplib.Planner(
        urdf=robot["urdf"], srdf=robot["srdf"], move_group=robot["move_group"],
        new_package_keyword=robot["package_dir"],
        joint_vel_limits=np.asarray(robot["vmax"], dtype=float),
        joint_acc_limits=np.asarray(robot["amax"], dtype=float),
    )
    names = list(planner.user_joint_names)
    group = [names[i] for i in planner.move_group_joint_indices]
    if group != robot["joints"]:
        print(json.dumps({"error": f"MPLib's move group joints {group} != manipplan's {robot['joints']}"}), flush=True)
        return 2
    world = planner.planning_world
    acm = planner.acm
    print(json.dumps({"ready": True, "mplib": getattr(mplib, "__version__", "?"), "numpy": np.__version__}), flush=True)
    added: list[str] = []
    allowed: list[tuple[str, str]] = []
    for line in sys.stdin:
        if not line.strip():
            continue
        p = json.loads(line)
        for n in added:
            world.remove_object(n)
        for a, b in allowed:
            acm.remove_entry(a, b)
        added, allowed = [], []
        for ob in p["obstacles"]:
            obj = fcl.FCLObject(ob["name"], mplib.Pose(np.asarray(ob["T"], dtype=float)),
                                [fcl.CollisionObject(_geometry(fcl, ob))], [mplib.Pose()])
            world.add_object(obj)
            added.append(ob["name"])
        for a, b in p["allowed"]:
            acm.set_entry(a, b, True)
            allowed.append((a, b))
        full = np.zeros(len(names))
        for j, v in p["held"].items():
            if j in names:
                full[names.index(j)] = v
        q0 = np.asarray(p["q_start"], dtype=float)
        for k, i in enumerate(planner.move_group_joint_indices):
            full[i] = q0[k]
        planner.robot.set_qpos(full, True)
        out: dict = {"name": p["name"]}
        q_goal = [np.asarray(p["q_goal"], dtype=float)]
        kw = {"time": float(p["time_limit"]), "range": float(p["rrt_range"])}
        t0 = time.perf_counter()  # the search alone
        status, _ = planner.planner.plan(q0, q_goal, simplify=False, **kw)
        out["plan_s"] = time.perf_counter() - t0
        out["status"] = status
        t1 = time.perf_counter()  # what plan_qpos runs: search + simplification, then TOPP-RA
        status, path = planner.planner.plan(q0, q_goal, simplify=True, **kw)
        t2 = time.perf_counter()
        out["plan_simplify_s"] = t2 - t1
        if status != "Exact solution":
            out["status"] = status
            print(json.dumps(out), flush=True)
            continue
        try:
            _ts, _qs, _qds, _qdds, duration = planner.TOPP(np.asarray(path), float(p["time_step"]))
        except RuntimeError as exc:
            out["status"] = f"TOPP failed: {exc}"
            print(json.dumps(out), flush=True)
            continue
        t3 = time.perf_counter()
        out.update(topp_s=t3 - t2, total_s=t3 - t1, duration=float(duration), waypoints=int(len(path)),
                   path=np.asarray(path).tolist())
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
