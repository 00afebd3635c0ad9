"""``manipplan cspace``: a PNG of a scene's C-obstacles over two joints, with a planned path.

    manipplan cspace SCENE.yaml --joints j1,j2 --png out.png [--resolution N] [--planner GridAstar]

Exit codes: 0 picture written (and a path found, unless ``--planner none``); 1 picture written
but no path (start/goal invalid, or the planner found none); 2 bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Any

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT = 0, 1, 2


def add_cspace_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``cspace`` command to the ``manipplan`` subparsers."""
    p = sub.add_parser(
        "cspace", help="draw the C-obstacles of two joints as a PNG, with a planned path",
        description="Check every cell of a grid over two joints (the other joints at the start values), "
                    "draw free space light and each obstacle's C-obstacle dark, mark start and goal, and "
                    "draw the path of a planner (GridAstar by default; any planner's path is projected).",
        epilog="Exit codes: 0 picture and path, 1 picture but no path, 2 bad input.")
    p.add_argument("scene", help="scene.yaml")
    p.add_argument("--joints", metavar="J1,J2", help="the two joints to draw (default: both joints of a 2-DOF robot)")
    p.add_argument("--png", required=True, metavar="PATH", help="output PNG")
    p.add_argument("--resolution", type=int, default=256, metavar="N",
                   help="cells per joint of the picture, also used by the grid planners (default 256)")
    p.add_argument("--planner", default="GridAstar", metavar="NAME",
                   help="planner whose path is drawn, or 'none' (default GridAstar)")
    p.add_argument("--time-limit", type=float, metavar="S", help="planning time limit [s] (default: the scene's)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="planner parameter (repeatable)")
    p.add_argument("--no-workspace", action="store_true", help="leave out the top view of the world")
    p.add_argument("--no-labels", action="store_true", help="one colour for all C-obstacles (skips labelling)")
    p.add_argument("--raw", action="store_true", help="write the minimal zlib PNG even if matplotlib is installed")
    p.set_defaults(func=cmd_cspace)
    return p


def _check_args(args: argparse.Namespace) -> None:
    import os

    from ..errors import ManipplanError

    if args.resolution < 4 or args.resolution > 2048:
        raise ManipplanError(f"--resolution must be 4..2048 cells per joint, got {args.resolution}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise ManipplanError(f"--time-limit must be > 0 s, got {args.time_limit}")
    if os.path.isdir(args.png):
        raise ManipplanError(f"--png {args.png}: is a directory; give a file path")


@dataclass
class _SlicePlan:
    """What planning on the drawn slice gave (nothing planned: all empty)."""

    q_goals: list[Any]
    status: str = ""
    message: str = ""
    summary: str = ""
    paths: list[Any] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _plan_on_slice(problem: Any, robot: Any, joints: list[str], idx: Any, params: dict[str, Any],  # noqa: ANN401
                   resolution: int) -> _SlicePlan:
    """Solve ``problem`` for the picture: a grid planner plans in the drawn slice (the goal's other
    joints set to the start values), any other planner as given; the raw and returned paths."""
    from dataclasses import replace

    import numpy as np

    from ..planning import solve
    from ..planning.problem import build_problem

    others = np.setdiff1d(np.arange(robot.dof), idx)
    out = _SlicePlan(list(problem.q_goals))
    name = problem.settings.name
    grid_planner = name in ("GridAstar", "GridDijkstra")
    prob = problem
    if grid_planner:
        p = {"cells_per_joint": resolution, **params, "joints": ",".join(joints)}
        # plan in the drawn slice: the goal's other joints are set to the start values
        goals_sub = []
        for q in out.q_goals:
            qs = problem.q_start.copy()
            qs[idx] = q[idx]
            goals_sub.append(qs)
        if len(others) and np.abs(robot.distance(problem.q_start, out.q_goals[0])[others]).max() > 1e-9:
            out.notes.append("the goal moves other joints too; planned to its projection on the drawn slice "
                             "(other joints at the start values)")
        out.q_goals = goals_sub
        prob = build_problem(robot, problem.scene, problem.q_start, goals_sub[0],
                             replace(problem.settings, params=p), checker=problem.checker)
    elif params:
        prob = replace(problem, settings=replace(problem.settings, params=params))
    res = solve(prob)
    out.status, out.message = res.status.value, res.message
    if res.raw_path is not None:
        out.paths.append(res.raw_path)
        out.labels.append(f"{res.planner} path" + (" (grid)" if grid_planner else ""))
    if res.path is not None and (res.raw_path is None or res.path.shape != res.raw_path.shape
                                 or not np.allclose(res.path, res.raw_path)):
        out.paths.append(res.path)
        out.labels.append("after shortcutting")
    if res.solved:
        out.summary = f"{res.planner}: length {res.length_raw:.3f} rad (raw), {res.length:.3f} rad (returned)"
        if grid_planner:
            out.summary += (f"; {res.extra.get('expanded', res.planner_data_vertices):,} cells expanded, "
                            f"grid {res.extra.get('grid_build_s', 0):.3f} s, search {res.extra.get('search_s', 0):.3f} s")
        if len(others) and res.path is not None and np.abs(
                robot.distance(res.path[:1], res.path)[:, others]).max() > 1e-9:
            out.notes.append("the path moves other joints: it is drawn projected on the two joints, over the "
                             "C-obstacles of the slice at the start values")
    return out


def cmd_cspace(args: argparse.Namespace) -> int:
    """Run ``manipplan cspace``; returns the exit code, raises ManipplanError for bad input."""
    from ..loader import load, robot_of
    from ..planning.params import parse_param_items
    from ..scene import load_scene
    from .cspace import cspace_slice, render_png

    _check_args(args)
    params: dict[str, Any] = parse_param_items(args.param)
    spec = load_scene(args.scene)
    robot = robot_of(spec)
    joints = _slice_joints(robot, args.joints)
    planner = None if args.planner.lower() == "none" else args.planner
    overrides: dict[str, Any] = {"time_limit": args.time_limit}
    if planner is not None:
        from ..planning.registry import get_planner_spec

        overrides["name"] = get_planner_spec(planner).name
    problem = load(spec, robot=robot, settings=overrides, check_params=False).problem
    sl = cspace_slice(robot, problem.scene, joints, problem.q_start, cells_per_joint=args.resolution,
                      backend=problem.settings.backend, label=not args.no_labels)
    if problem.issue is not None:
        plan = _SlicePlan(list(problem.q_goals), problem.issue.value, problem.evidence)
    elif planner is not None:
        plan = _plan_on_slice(problem, robot, joints, sl.grid.joint_indices, params, args.resolution)
    else:
        plan = _SlicePlan(list(problem.q_goals))
    title = f"{spec.name}: C-space of {joints[0]}, {joints[1]}"
    if planner is not None and plan.status:
        title += f" — {problem.settings.name}: {plan.status}"
    render_png(sl, args.png, q_start=problem.q_start, q_goals=plan.q_goals[:1] if plan.q_goals else [],
               paths=plan.paths, path_labels=plan.labels, title=title, workspace=not args.no_workspace,
               engine="raw" if args.raw else "auto")
    occ = ", ".join(f"{n} {100 * c / sl.grid.n_cells:.1f}%" for n, c in sl.counts.items()) or "none"
    print(f"wrote {args.png}: {sl.grid.shape[0]} x {sl.grid.shape[1]} cells of {joints[0]}, {joints[1]} in "
          f"{sl.time_s:.2f} s; occupied {100 * sl.occupied_fraction:.1f}% ({occ})")
    if plan.summary:
        print(plan.summary)
    for n in plan.notes:
        print(f"note: {n}")
    if problem.issue is not None or (planner is not None and plan.status != "solved"):
        import sys

        sys.stderr.write(f"manipplan: no path: {plan.status}" + (f": {plan.message}" if plan.message else "") + "\n")
        return EXIT_NO_PATH
    return EXIT_OK


def _slice_joints(robot: Any, given: str | None) -> list[str]:  # noqa: ANN401
    """The two group joints to draw (``--joints a,b``; both joints of a 2-DOF robot by default)."""
    from ..errors import ManipplanError

    if given:
        joints = [j.strip() for j in given.split(",") if j.strip()]
    elif robot.dof == 2:
        joints = list(robot.joint_names)
    else:
        raise ManipplanError(f"--joints: robot {robot.name!r} has {robot.dof} joints; name two of "
                             f"{', '.join(robot.joint_names)} (e.g. --joints {robot.joint_names[0]},{robot.joint_names[1]})")
    if len(joints) != 2:
        raise ManipplanError(f"--joints: give exactly two joints, got {len(joints)} ({given})")
    for j in joints:
        if j not in robot.joint_names:
            import difflib

            close = difflib.get_close_matches(j, robot.joint_names, n=1)
            raise ManipplanError(f"--joints: {j!r} is not a planning-group joint of {robot.name!r}"
                                 + (f"; did you mean {close[0]!r}?" if close else "")
                                 + f" (group: {', '.join(robot.joint_names)})")
    if joints[0] == joints[1]:
        raise ManipplanError(f"--joints: the two joints must differ, got {joints[0]} twice")
    return joints
