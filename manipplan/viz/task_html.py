"""The HTML page of a planned task (:func:`write_task_html`): the same self-contained viewer as a
single motion (:mod:`manipplan.viz.html`, ``static/viewer.js``) playing the whole combined
timeline. Objects a stage attaches move with their link while carried and stay where they
were left; the held joints (fingers) move during gripper stages; every stage boundary is a
jump button under the view and a dashed line in the plots; the summary is the stage list.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..scene.model import Scene
from .html import (
    ATTACHED_COLOR,
    DEFAULT_FPS,
    MAX_FRAMES,
    MAX_ROBOT_TRIANGLES,
    MAX_SCENE_TRIANGLES,
    STATIC,
    _atomic_write,
    _e,
    _framing,
    _obstacle_geoms,
    _poses,
    _robot_geoms,
    _three_js,
    page_html,
)
from .svg_plots import Plot
from .viewer_geometry import b64, budgeted, local_box, mesh_entry, scene_shape, xyzquat


def write_task_html(res: Any, rep: dict[str, Any], path: str | Path, **options: Any) -> Path:  # noqa: ANN401
    """Write the viewer of a solved :class:`~manipplan.task.TaskResult` and its report dict
    (:func:`manipplan.task.report.task_report`) to ``path``, atomically."""
    return _atomic_write(Path(path), build_task_html(res, rep, **options))


def _moving_objects(res: Any) -> list[str]:  # noqa: ANN401
    """Objects attached at some point of the task (they are animated; the others are static)."""
    names: list[str] = []
    for s in res.stages:
        for w in (s.world, s.world_after):
            if w is not None:
                names += [a.name for a in w.attached if a.name not in names]
    return names


def task_scene_data(res: Any, *, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES,  # noqa: ANN401
                    notes: list[str] | None = None) -> dict[str, Any]:
    """What ``viewer.js`` animates, for the whole task: robot geometry (held joints per frame),
    carried objects as animated slots, static obstacles, stage boundaries as events."""
    notes = notes if notes is not None else []
    T = float(res.duration)
    n = int(min(max_frames, max(2, math.ceil(T * fps) + 1)))
    times = np.linspace(0.0, T, n)
    Q, H, _idx = res.sample(times)
    first = res.stages[0].world
    robot = first.robot
    moving = _moving_objects(res)
    poses = res.object_poses(times) if moving else {}
    geoms: list[dict[str, Any]] = []
    robot_meshes: list[tuple[int, np.ndarray, np.ndarray]] = []
    scene_meshes: list[tuple[int, np.ndarray, np.ndarray]] = []
    dyn_robot = _robot_geoms(robot, [], geoms, robot_meshes, notes)
    shapes = {o.name: o.shape for o in first.obstacles} | {a.name: a.shape for a in first.attached}
    for k, name in enumerate(moving):
        shape, mesh = scene_shape(shapes[name])
        if mesh is not None:
            scene_meshes.append((len(geoms), *mesh))
        geoms.append({"name": name, "group": "attached", "slot": len(dyn_robot) + k, "color": ATTACHED_COLOR,
                      "opacity": 1.0, "shape": shape, "box": local_box(shape, mesh)})
    static = Scene(obstacles=tuple(o for o in first.obstacles if o.name not in moving))
    obstacle_boxes = _obstacle_geoms(static, [], geoms, scene_meshes, notes)
    for meshes, budget in ((robot_meshes, MAX_ROBOT_TRIANGLES), (scene_meshes, MAX_SCENE_TRIANGLES)):
        for i, (V, F) in budgeted(meshes, budget).items():
            geoms[i]["shape"] = mesh_entry(V, F)
    n_slots = len(dyn_robot) + len(moving)
    X = np.zeros((n, max(n_slots, 1), 7))
    tip = np.zeros((n, 3))
    probe = robot.with_fixed_joints({})  # its held joints follow the timeline (fingers)
    for k in range(n):
        if res.held_names:
            probe.set_fixed_joints({j: float(H[k, i]) for i, j in enumerate(res.held_names)})
        Xk, tk = _poses(probe, Q[k:k + 1], dyn_robot, [])
        X[k, :len(dyn_robot)] = Xk[0, :len(dyn_robot)]
        tip[k] = tk[0]
        for j, name in enumerate(moving):
            import pinocchio as pin

            P = poses[name][k]
            X[k, len(dyn_robot) + j] = xyzquat(pin.SE3(P[:3, :3], P[:3, 3]))
    lo, hi = _framing(geoms, X, obstacle_boxes)
    for g in geoms:
        g.pop("box", None)
    events = [{"t": float(s.t_start), "label": f"{s.index} {s.name} ({s.kind})"} for s in res.stages]
    return {
        "duration": T, "nframes": n, "nslots": n_slots, "times_uniform": True,
        "frames": b64(X[:, :max(n_slots, 1)], "<f4"), "tip": b64(tip, "<f4"), "geoms": geoms,
        "view": {"center": (0.5 * (lo + hi)).tolist(), "radius": max(0.2, 0.5 * float(np.linalg.norm(hi - lo))),
                 "floor": float(min(0.0, lo[2]))},
        "events": events, "between": [], "stages": [
            {"index": s.index, "name": s.name, "type": s.kind, "t_start": float(s.t_start),
             "t_end": float(s.t_end)} for s in res.stages],
    }


def _plots(res: Any) -> str:  # noqa: ANN401
    """Joint positions and held joints over the whole task, stage boundaries dashed."""
    T = float(res.duration)
    t = np.linspace(0.0, T, int(min(2000, max(2, math.ceil(T * 100) + 1))))
    Q, H, _ = res.sample(t)
    cells = []
    series = [("joint positions", "rad", Q, list(res.joint_names))]
    if res.held_names:
        series.append(("held joints (gripper)", "m or rad", H, list(res.held_names)))
    for title, unit, Y, names in series:
        p = Plot(title, unit, T)
        for j, name in enumerate(names):
            p.line(t, Y[:, j], f"s{j % 3}", name)
        lo, hi = float(np.nanmin(Y)), float(np.nanmax(Y))
        for s in res.stages[1:]:
            p.line(np.array([s.t_start, s.t_start]), np.array([lo, hi]), "phys", f"stage {s.index} {s.name}")
        cells.append(p.svg())
    return ('<section class="plots"><h2>The whole task</h2><p class="note">Dashed lines: stage boundaries.</p>'
            '<div class="row">' + "".join(f'<div class="cell">{c}</div>' for c in cells) + "</div></section>")


def _stage_table(rep: dict[str, Any]) -> str:
    from ..report.terminal import _stage_details

    rows = "".join(
        f'<tr class="{"" if s["status"] == "solved" else "warn"}"><th>{_e(s["index"])} {_e(s["name"])}</th>'
        f'<td>{_e(s["type"])}, {_e(s["status"])}, t = {s["t_start_s"]:.2f} s, {s["duration_s"]:.2f} s; '
        f"{_e(_stage_details(s))}</td></tr>" for s in rep["stages"])
    T = rep["timings_s"]
    head = (f'<tr><th>task</th><td>{_e(rep["task"])}: {rep["stages_planned"]} of {rep["stages_total"]} stages, '
            f'{rep["duration_s"]:.2f} s; planning {1000 * (T.get("planning") or 0):.0f} ms, whole answer '
            f'{1000 * (T.get("total") or 0):.0f} ms</td></tr>')
    return f'<table class="sum"><caption>Stages</caption>{head}{rows}</table>'


def build_task_html(res: Any, rep: dict[str, Any], *, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES,  # noqa: ANN401
                    title: str | None = None) -> str:
    """The HTML text that :func:`write_task_html` writes (the task must have solved)."""
    if not res.ok or not res.stages:
        raise ValueError(f"the task did not solve ({res.status.value}): nothing to play")
    notes: list[str] = []
    scene = task_scene_data(res, fps=fps, max_frames=max_frames, notes=notes)
    scene["notes"] = notes
    three = _three_js(notes)
    viewer_js = (STATIC / "viewer.js").read_text(encoding="utf-8")
    css = (STATIC / "viewer.css").read_text(encoding="utf-8")
    heading = title or f"manipplan task — {rep['task']} ({rep['robot']})"

    legend = "".join(f'<span class="li"><i style="background:{c}"></i>{_e(t)}</span>' for c, t in (
        ("#ec9a5c", "robot (collision geometry)"), (ATTACHED_COLOR, "object of the task (carried or placed)"),
        ("#7d98c0", "obstacle"), ("#2a7ae2", "tool-tip path")))
    return page_html(heading=heading, status="solved", ok=True,
                     message=f"{len(res.stages)} stages, {res.duration:.2f} s", css=css, legend=legend,
                     summary=_stage_table(rep), plots=_plots(res), rep=rep, scene=scene, three=three,
                     viewer_js=viewer_js, hint="The buttons under the view jump to the start of each stage.")
