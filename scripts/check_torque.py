"""Worst joint torque of every returned trajectory, by RNEA outside manipplan.

    python scripts/check_torque.py [--mbm ../shared/mbm] [--per-set 100] [--robots panda,ur5]

Plans every bundled Panda/UR5 scene and the MBM problems (``--per-set`` of each set, default
all), samples each returned trajectory at 1 kHz and recomputes the torques with a fresh
Pinocchio model of the robot's URDF (effort limits read from the URDF XML). Prints per set the
number solved, the worst torque [% of the URDF effort limit] and how many trajectories manipplan
re-timed under torque limits; exits 1 if any trajectory exceeds 100 %.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _independent_rnea import IndependentDynamics  # noqa: E402

import manipplan  # noqa: E402
from manipplan.mbm import mbm_pairs  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mbm", default=str(REPO.parent / "shared" / "mbm"))
    ap.add_argument("--per-set", type=int, default=100)
    ap.add_argument("--robots", default="panda,ur5")
    ap.add_argument("--time-limit", type=float, default=1.0,
                    help="[s] planning budget of the MBM problems (their requests ask for 60 s)")
    args = ap.parse_args()
    robots = args.robots.split(",")
    dyn: dict[str, IndependentDynamics] = {}
    worst_all = 0.0
    sets: list[tuple[str, list[dict]]] = []
    scenes = [p for p in sorted((REPO / "scenes").glob("*.yaml")) if p.name.split("_")[0] in robots]
    sets.append(("bundled scenes", [{"scene": p} for p in scenes]))
    for robot in robots:
        root = Path(args.mbm) / robot
        if not root.is_dir():
            continue
        # a set that brings its own robot model (MBM's ur5/robot/ur5.urdf) is planned with it
        own = sorted((root / "robot").glob("*.urdf")) if (root / "robot").is_dir() else []
        model = str(own[0]) if own else robot
        for d in sorted(p for p in root.iterdir() if p.is_dir() and p.name != "robot"):
            pairs = mbm_pairs(d)[: args.per_set]
            sets.append((f"mbm {robot}/{d.name}", [{"moveit_scene": s, "moveit_request": r, "robot": model,
                                                   "time_limit": args.time_limit}
                                                  for s, r in pairs]))
    print(f"{'set':28s} {'problems':>8s} {'solved':>6s} {'worst torque %':>14s} {'retimed':>7s}  worst at")
    for name, items in sets:
        solved = retimed = errors = 0
        worst, where = 0.0, ""
        for kw in items:
            try:
                out = manipplan.plan(**kw) if "scene" not in kw else manipplan.plan(kw["scene"])
            except manipplan.ManipplanError as exc:
                if not errors:
                    print(f"  {name}: cannot load ({exc})", file=sys.stderr)
                errors += 1
                continue
            if not out.ok:
                continue
            solved += 1
            retimed += out.timing.torque == "retimed"
            r = out.problem.robot
            key = r.name
            if key not in dyn:
                dyn[key] = IndependentDynamics(r)
            _, q, qd, qdd = out.trajectory.sample_uniform(1000.0)
            pct, joint = dyn[key].worst_pct(q, qd, qdd)
            if pct > worst:
                label = Path(kw.get("scene") or kw.get("moveit_request")).stem
                worst, where = pct, f"{label} {joint}"
        worst_all = max(worst_all, worst)
        print(f"{name:28s} {len(items):8d} {solved:6d} {worst:14.2f} {retimed:7d}  {where}"
              + (f"  ({errors} could not be loaded)" if errors else ""))
    print(f"worst over all: {worst_all:.2f} % of the URDF effort limit")
    return 0 if worst_all <= 100.0 + 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
