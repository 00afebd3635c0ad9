"""A self-contained HTML page of one planned motion: :func:`write_html`.

The page works opened from disk with no network: three.js (vendored, ``static/three.min.js``)
and the viewer script are inlined, the robot's collision geometry and the obstacles are
embedded as base64 float32 arrays (:mod:`.viewer_geometry`), and the plots are inline SVG drawn
in Python (:mod:`.svg_plots`). This module assembles the page.

* 3D view: the robot's collision geometry (what the checker used: coal's BVH meshes and
  primitives) and the scene's obstacles and attached objects, animated from per-frame world
  poses of every geometry object computed with Pinocchio; play/pause, time slider, speed,
  orbit/pan/zoom, the tool-tip path, and the closest robot–obstacle pair highlighted.
* Plots, all sharing the time cursor of the animation (click a plot to seek): clearance,
  manipulability and sigma_min against their thresholds, then per joint position, velocity and
  acceleration (and torque, whenever the robot has effort limits) against the limits.
* The summary table of the report dict (:func:`manipplan.report.build_report`) and the full
  report as JSON.

Design notes: docs/html.md.
"""

from __future__ import annotations

import html
import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .svg_plots import plots_html
from .viewer_geometry import (
    b64,
    budgeted,
    coal_shape,
    corners,
    decimate,  # noqa: F401  (public here before the split)
    local_box,
    mesh_entry,
    pose7,
    scene_shape,
    world_box,
    xyzquat,
)

STATIC = Path(__file__).with_name("static")
THREE_JS = STATIC / "three.min.js"
THREE_REVISION = "r159"

#: animation frames per second of trajectory time (poses are interpolated between frames)
DEFAULT_FPS = 30.0
#: cap on the number of animation frames (long trajectories get a lower frame rate)
MAX_FRAMES = 1500
#: triangle budget for all robot meshes together, and for all obstacle meshes together
MAX_ROBOT_TRIANGLES = 60_000
MAX_SCENE_TRIANGLES = 60_000

ROBOT_COLORS = ("#ec9a5c", "#f5bd8c")  # alternate per link
OBSTACLE_COLOR = "#7d98c0"
ATTACHED_COLOR = "#8fbf7a"
HIGHLIGHT_COLOR = "#d6455d"  # the closest robot-world pair at the minimum clearance


# ---------------------------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------------------------


def write_html(out: Any, rep: dict[str, Any], path: str | Path, **options: Any) -> Path:
    """Write the viewer of ``out`` (a :class:`~manipplan.pipeline.Outcome`) and its report
    ``rep`` to ``path`` as one self-contained HTML file, atomically; returns the path.

    ``options`` go to :func:`build_html` (``fps``, ``max_frames``, ``title``).
    """
    return _atomic_write(Path(path), build_html(out, rep, **options))


def build_html(
    out: Any,
    rep: dict[str, Any],
    *,
    fps: float = DEFAULT_FPS,
    max_frames: int = MAX_FRAMES,
    title: str | None = None,
) -> str:
    """The HTML text that :func:`write_html` writes."""
    if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    if not (isinstance(max_frames, int) and max_frames >= 2):
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    notes: list[str] = []
    scene = _scene_data(out, rep, fps=float(fps), max_frames=max_frames, notes=notes)
    plots = plots_html(out, rep)
    three = _three_js(notes)
    viewer_js = (STATIC / "viewer.js").read_text(encoding="utf-8")
    css = (STATIC / "viewer.css").read_text(encoding="utf-8")
    P, R = rep.get("problem", {}), rep.get("result", {})
    robot = P.get("robot") or out.problem.robot.name
    scene_name = getattr(out.problem.scene, "name", None) or "scene"
    source = P.get("source")
    heading = title or f"manipplan — {robot} in {Path(str(source)).name if source else scene_name}"
    status = str(R.get("status", getattr(out.status, "value", out.status)))
    ok = status == "solved"
    message = R.get("message") or ""
    scene["notes"] = notes
    return page_html(heading=heading, status=status, ok=ok, message=message, css=css, legend=_legend(rep),
                     summary=_summary_table(rep, out), plots=plots, rep=rep, scene=scene, three=three,
                     viewer_js=viewer_js, hint="Drag to orbit, right-drag or shift-drag to pan, wheel to zoom, "
                     "double-click to reset the view; click a plot to jump to that time.")


def page_html(*, heading: str, status: str, ok: bool, message: str, css: str, legend: str, summary: str,
              plots: str, rep: dict[str, Any], scene: dict[str, Any], three: str, viewer_js: str, hint: str) -> str:
    """The one page layout of a plan and a task: header with the status badge, the 3D view and
    its controls, the summary, the plots, the raw report, the data and the scripts."""
    from .. import __version__

    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        '<meta name="generator" content="manipplan ' + _e(__version__) + '">',
        f"<title>{_e(heading)}</title>",
        f"<style>{css}</style>",
        "</head><body>",
        '<header><h1>' + _e(heading) + "</h1>",
        f'<span class="badge {"ok" if ok else "bad"}">{_e(status)}</span>',
        f'<span class="msg">{_e(message)}</span></header>',
        '<section class="top">',
        '<div class="viewer">',
        '<div id="mp-view" class="view"><div id="mp-view-msg" class="view-msg">loading 3D view…</div></div>',
        '<div class="controls">',
        '<button id="mp-play" type="button" title="play / pause (space)">❚❚</button>',
        '<input id="mp-slider" type="range" min="0" max="1000" step="1" value="0" aria-label="time">',
        '<span id="mp-time" class="time">t = 0.000 s</span>',
        '<label>speed <select id="mp-speed"><option value="0.1">0.1×</option><option value="0.25">0.25×</option>'
        '<option value="0.5">0.5×</option><option value="1" selected>1×</option><option value="2">2×</option></select></label>',
        '<label><input id="mp-loop" type="checkbox" checked> loop</label>',
        "</div>",
        '<div class="controls jumps" id="mp-jumps"></div>',
        '<div class="legend">' + legend + "</div>",
        "</div>",
        '<div class="summary">' + summary + "</div>",
        "</section>",
        plots,
        '<details class="raw"><summary>full report (JSON)</summary><pre>'
        + _e(json.dumps(_json_safe(rep), indent=1, ensure_ascii=False)) + "</pre></details>",
        "<footer>generated by manipplan " + _e(__version__) + f"; 3D view: three.js {THREE_REVISION} (MIT license), "
        "embedded. " + hint + "</footer>",
        '<script type="application/json" id="mp-data">' + _json_for_script(scene) + "</script>",
        f"<script>{three}</script>" if three else "",
        f"<script>{_safe_script(viewer_js)}</script>",
        "</body></html>",
    ]
    return "\n".join(p for p in parts if p) + "\n"


# ---------------------------------------------------------------------------------------------
# small helpers
# ---------------------------------------------------------------------------------------------


def _atomic_write(path: Path, text: str) -> Path:
    """Write whole or not at all: a temp file in the same folder, then ``os.replace``.

    The file gets the mode a plain ``open()`` would give it (an existing file's mode, else
    0666 less the umask), not mkstemp's 0600, so the page can be shared or served.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = path.stat().st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _json_safe(x: Any) -> Any:
    """Plain JSON data: NaN/inf → None, numpy scalars/arrays → Python, tuples → lists."""
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, bool | int | float | str):
        return x
    return str(x)


def _json_for_script(data: Any) -> str:
    """JSON that cannot end its <script> element early (``<``, ``>``, ``&`` as \\u escapes)."""
    s = json.dumps(_json_safe(data), separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return s.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _safe_script(js: str) -> str:
    low = js.lower()
    if "</script" in low or "<!--" in low:
        raise ValueError("script text contains '</script' or '<!--' and cannot be inlined")
    return js


def _three_js(notes: list[str]) -> str:
    try:
        return _safe_script(THREE_JS.read_text(encoding="utf-8"))
    except OSError as exc:  # an install without the package data
        msg = (f"three.js is not installed with manipplan ({THREE_JS}: {exc.strerror}); the 3D view is "
               "disabled, the plots below still work")
        warnings.warn(msg, stacklevel=3)
        notes.append(msg)
        return ""


# ---------------------------------------------------------------------------------------------
# the 3D scene
# ---------------------------------------------------------------------------------------------


def _scene_data(out: Any, rep: dict[str, Any], *, fps: float, max_frames: int, notes: list[str]) -> dict[str, Any]:
    """What the viewer script animates: geometry entries, per-frame poses, tip path, framing."""
    prob = out.problem
    T, times, Q = _frames(out, fps, max_frames, notes)
    between = [str(x) for x in ((rep.get("clearance") or {}).get("between") or [])]
    geoms: list[dict[str, Any]] = []
    robot_meshes: list[tuple[int, np.ndarray, np.ndarray]] = []
    scene_meshes: list[tuple[int, np.ndarray, np.ndarray]] = []
    dyn_robot = _robot_geoms(prob.robot, between, geoms, robot_meshes, notes)
    att_frames = _attached_geoms(prob.robot, prob.scene, between, len(dyn_robot), geoms, scene_meshes, notes)
    obstacle_boxes = _obstacle_geoms(prob.scene, between, geoms, scene_meshes, notes)
    for meshes, budget in ((robot_meshes, MAX_ROBOT_TRIANGLES), (scene_meshes, MAX_SCENE_TRIANGLES)):
        for i, (V, F) in budgeted(meshes, budget).items():
            geoms[i]["shape"] = mesh_entry(V, F)
    n_slots = len(dyn_robot) + len(att_frames)
    X, tip = _poses(prob.robot, Q, dyn_robot, att_frames)
    lo, hi = _framing(geoms, X, obstacle_boxes)
    for g in geoms:
        g.pop("box", None)
    return {
        "duration": T,
        "nframes": len(times),
        "nslots": n_slots,
        "times_uniform": True,
        "frames": b64(X[:, :max(n_slots, 1)], "<f4"),
        "tip": b64(tip, "<f4"),
        "geoms": geoms,
        "view": {"center": (0.5 * (lo + hi)).tolist(), "radius": max(0.2, 0.5 * float(np.linalg.norm(hi - lo))),
                 "floor": float(min(0.0, lo[2]))},
        "events": _events(rep),
        "between": between,
    }


def _frames(out: Any, fps: float, max_frames: int, notes: list[str]) -> tuple[float, np.ndarray, np.ndarray]:  # noqa: ANN401
    """Animation duration [s], frame times and configurations (the start only when untimed)."""
    traj = out.trajectory
    if traj is not None and traj.duration > 0:
        T = float(traj.duration)
        n_frames = int(min(max_frames, max(2, math.ceil(T * fps) + 1)))
        times = np.linspace(0.0, T, n_frames)
        return T, times, np.asarray(traj.sample(times)[0], dtype=float)
    q0 = out.plan.path[0] if getattr(out.plan, "path", None) is not None else out.problem.q_start
    notes.append("no timed trajectory: the 3D view shows the start configuration only")
    return 0.0, np.zeros(1), np.asarray(q0, dtype=float).reshape(1, -1)


def _robot_geoms(robot: Any, between: list[str], geoms: list[dict[str, Any]],  # noqa: ANN401
                 meshes: list[tuple[int, np.ndarray, np.ndarray]], notes: list[str]) -> list[int]:
    """Entries of the robot's collision geometry (one animated slot each); their geometry indices."""
    dyn_robot: list[int] = []
    link_color: dict[int, str] = {}
    for gi, go in enumerate(robot.collision_model.geometryObjects):
        shape, mesh = coal_shape(go.geometry, go)
        if shape is None and mesh is None:
            notes.append(f"robot geometry {go.name} ({type(go.geometry).__name__}) is not drawn")
            continue
        link = robot.geometry_links[gi]
        if go.parentJoint not in link_color:
            link_color[go.parentJoint] = ROBOT_COLORS[len(link_color) % 2]
        if mesh is not None:
            meshes.append((len(geoms), *mesh))
        geoms.append({"name": go.name, "group": "robot", "link": link, "slot": len(dyn_robot),
                      "color": HIGHLIGHT_COLOR if link in between else link_color[go.parentJoint], "opacity": 1.0,
                      "shape": shape, "box": local_box(shape, mesh)})
        dyn_robot.append(gi)
    return dyn_robot


def _attached_geoms(robot: Any, scene: Any, between: list[str], first_slot: int, geoms: list[dict[str, Any]],  # noqa: ANN401
                    meshes: list[tuple[int, np.ndarray, np.ndarray]], notes: list[str]) -> list[tuple[int, Any] | None]:
    """Entries of the attached objects (animated with their link); (frame id, placement) per object."""
    import pinocchio as pin

    att_frames: list[tuple[int, Any] | None] = []
    for k, a in enumerate(scene.attached):
        try:
            shape, mesh = scene_shape(a.shape)
        except Exception as exc:  # noqa: BLE001 - draw what can be drawn
            notes.append(f"attached object {a.name} is not drawn: {exc}")
            att_frames.append(None)
            continue
        att_frames.append((robot.frame_id(a.link), pin.SE3(a.pose.rotation, np.asarray(a.pose.position, dtype=float))))
        if mesh is not None:
            meshes.append((len(geoms), *mesh))
        geoms.append({"name": a.name, "group": "attached", "link": a.link, "slot": first_slot + k,
                      "color": HIGHLIGHT_COLOR if a.name in between else ATTACHED_COLOR, "opacity": 1.0,
                      "shape": shape, "box": local_box(shape, mesh)})
    return att_frames


def _obstacle_geoms(scene: Any, between: list[str], geoms: list[dict[str, Any]],  # noqa: ANN401
                    meshes: list[tuple[int, np.ndarray, np.ndarray]], notes: list[str]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Entries of the (static) obstacles; their world bounding boxes."""
    boxes = []
    for o in scene.obstacles:
        try:
            shape, mesh = scene_shape(o.shape)
        except Exception as exc:  # noqa: BLE001
            notes.append(f"obstacle {o.name} is not drawn: {exc}")
            continue
        boxes.append(world_box(corners(*local_box(shape, mesh)), np.array(pose7(o.pose))))
        if mesh is not None:
            meshes.append((len(geoms), *mesh))
        geoms.append({"name": o.name, "group": "obstacle", "slot": -1, "pose": pose7(o.pose),
                      "color": HIGHLIGHT_COLOR if o.name in between else OBSTACLE_COLOR, "opacity": 0.9,
                      "shape": shape})
    return boxes


def _poses(robot: Any, Q: np.ndarray, dyn_robot: list[int],  # noqa: ANN401
           att_frames: list[tuple[int, Any] | None]) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame world poses (position, quaternion xyzw) of every animated slot, and the tip path."""
    import pinocchio as pin

    model, gm = robot.model, robot.collision_model
    data, gdata = model.createData(), pin.GeometryData(gm)
    tip_id = robot.frame_id(robot.tip_frame)
    n_robot = len(dyn_robot)
    X = np.zeros((len(Q), max(n_robot + len(att_frames), 1), 7))
    tip = np.zeros((len(Q), 3))
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(model, data, robot.to_pin(q))
        pin.updateGeometryPlacements(model, data, gm, gdata)
        for s, gi in enumerate(dyn_robot):
            X[k, s] = xyzquat(gdata.oMg[gi])
        for j, af in enumerate(att_frames):
            if af is not None:
                X[k, n_robot + j] = xyzquat(data.oMf[af[0]] * af[1])
        tip[k] = data.oMf[tip_id].translation
    return X, tip


def _framing(geoms: list[dict[str, Any]], X: np.ndarray,
             obstacle_boxes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Bounds to frame: the robot's swept volume, and the obstacles within 1 m of it."""
    boxes = [world_box(corners(*g["box"]), X[:, g["slot"]]) for g in geoms if g["group"] != "obstacle"]
    if boxes:
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    else:
        lo, hi = np.full(3, -0.5), np.full(3, 0.5)
    if obstacle_boxes:
        olo = np.maximum(np.min([b[0] for b in obstacle_boxes], axis=0), lo - 1.0)
        ohi = np.minimum(np.max([b[1] for b in obstacle_boxes], axis=0), hi + 1.0)
        lo, hi = np.minimum(lo, olo), np.maximum(hi, ohi)
    return lo, hi


def _events(rep: dict[str, Any]) -> list[dict[str, Any]]:
    """Time marks of the report's minima (clearance, manipulability)."""
    events = []
    cl = rep.get("clearance") or {}
    if cl.get("at_time_s") is not None and cl.get("min_m") is not None:
        events.append({"t": cl["at_time_s"], "label": f"min clearance {1000 * cl['min_m']:.1f} mm"})
    sg = rep.get("singularity") or {}
    if sg.get("at_time_s") is not None and sg.get("min_manipulability") is not None:
        events.append({"t": sg["at_time_s"], "label": f"min manipulability {sg['min_manipulability']:.4g}"})
    return events




# ---------------------------------------------------------------------------------------------
# summary table
# ---------------------------------------------------------------------------------------------


def _n(x: Any, nd: int = 3, unit: str = "", scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int | float):
        return f"{x * scale:.{nd}f}{(' ' + unit) if unit else ''}"
    return str(x)


def _legend(rep: dict[str, Any]) -> str:
    between = (rep.get("clearance") or {}).get("between") or []
    items = [(ROBOT_COLORS[0], "robot (collision geometry)"), (OBSTACLE_COLOR, "obstacle"),
             ("#2a7ae2", "tool-tip path")]
    if (rep.get("problem") or {}).get("attached"):
        items.insert(1, (ATTACHED_COLOR, "attached object"))
    if any(between):
        items.append((HIGHLIGHT_COLOR, "closest pair: " + " – ".join(str(b) for b in between if b)))
    return "".join(f'<span class="li"><i style="background:{c}"></i>{_e(t)}</span>' for c, t in items)


def _summary_table(rep: dict[str, Any], out: Any) -> str:
    P = rep.get("problem") or {}
    A = rep.get("algorithm") or {}
    R = rep.get("result") or {}
    K = rep.get("collision_checking") or {}
    S = rep.get("simplification") or {}
    Tm = rep.get("time_parameterization") or {}
    G = rep.get("singularity") or {}
    L = rep.get("clearance") or {}
    C = rep.get("cspace") or {}
    rows: list[tuple[str, str]] = []
    rows.append(("status", f"{R.get('status', '—')}" + (f" — {R['message']}" if R.get("message") else "")))
    if P.get("source"):
        rows.append(("scene", str(P["source"])))
    rows.append(("robot", f"{P.get('robot', '—')} ({P.get('dof', '—')} DOF, tip {P.get('tip_frame', '—')})"))
    obs = P.get("obstacles") or []
    rows.append(("obstacles", f"{len(obs)}" + (": " + ", ".join(str(o.get("name")) for o in obs[:10]) if obs else "")
                 + (" …" if len(obs) > 10 else "")))
    g = P.get("goal") or {}
    rows.append(("goal", f"pose of {g.get('frame')} ({P.get('goal_set_size', 1)} IK solutions)" if g.get("type") == "pose"
                 else "joint configuration"))
    if A:
        rows.append(("planner", f"{A.get('planner')} (seed {A.get('seed')}, budget {_n(A.get('time_limit_s'), 1, 's')}) — {A.get('why', '')}"))
    rows.append(("planning", f"{_n(R.get('planning_time_s'), 1, 'ms', 1e3)}, {R.get('nodes', '—')} nodes, "
                 f"{R.get('waypoints', '—')} waypoints"))
    if S:
        rows.append(("path length", f"{_n(S.get('length_before_rad'))} → {_n(S.get('length_after_rad'))} rad after simplification"))
    if K:
        rows.append(("collision checking", f"{K.get('backend')}; {K.get('collision_objects')} objects, "
                     f"{K.get('checked_pairs')} pairs, {K.get('checks')} checks ({_n(K.get('check_rate_khz'), 1, 'kHz')})"))
    if Tm:
        sv = Tm.get("saving_pct")
        cmp = "" if sv is None else (f": {abs(sv):.1f} % faster" if sv >= 0.05 else
                                     f": {abs(sv):.1f} % slower" if sv <= -0.05 else ": the same")
        rows.append(("duration", f"{_n(Tm.get('duration_s'), 3, 's')} (TOPP-RA) vs "
                     f"{_n(Tm.get('trapezoidal_duration_s'), 3, 's')} trapezoidal{cmp}"))
        rows.append(("peak utilisation", f"velocity {_n(Tm.get('peak_velocity_pct'), 0, '%')}, acceleration "
                     f"{_n(Tm.get('peak_acceleration_pct'), 0, '%')}, torque {_n(Tm.get('peak_torque_pct'), 0, '%')}"))
        rows.append(("scaling", f"velocity × {Tm.get('velocity_scaling')}, acceleration × {Tm.get('acceleration_scaling')}"
                     + {"constrained": ", timed under torque limits (--torque)",
                        "retimed": ", re-timed under torque limits (the velocity/acceleration-only timing "
                                   f"reached {_n(Tm.get('torque_before_retime_pct'), 0, '%')})",
                        "not_checked": ", torque not checked (no effort limits)"}.get(Tm.get("torque", ""), "")))
    if G:
        rows.append(("manipulability", f"min {_n(G.get('min_manipulability'), 4)} at t = {_n(G.get('at_time_s'), 2, 's')} "
                     f"(σ_min {_n(G.get('min_sigma'), 3)}); "
                     + (f"near a {G.get('kind')} singularity ({', '.join(G.get('implicated_joints') or []) or '—'}); "
                        if G.get("below_threshold") else "no joint near a singularity; ")
                     + f"mitigation: {G.get('mitigation')}"))
    if L:
        rows.append(("clearance", f"min {_n(L.get('min_m'), 1, 'mm', 1e3)} at t = {_n(L.get('at_time_s'), 2, 's')} "
                     f"({' – '.join(str(b) for b in (L.get('between') or []))})"))
    if C.get("key_obstacles"):
        rows.append(("closest obstacles", ", ".join(f"{k.get('name')} ({_n(k.get('min_distance_m'), 0, 'mm', 1e3)})"
                                                     for k in C["key_obstacles"])))
    for w in rep.get("warnings") or []:
        rows.append(("warning", str(w)))
    for n in P.get("notes") or []:
        rows.append(("note", str(n)))
    body = "".join(f'<tr class="{"warn" if k == "warning" else ""}"><th>{_e(k)}</th><td>{_e(v)}</td></tr>' for k, v in rows)
    return f'<table class="sum"><caption>Summary</caption>{body}</table>'


def write_task_html(res: Any, rep: dict[str, Any], path: str | Path, **options: Any) -> Path:
    """The viewer of a whole task (:mod:`manipplan.viz.task_html`): the combined timeline, carried
    objects moving with the hand, stage boundaries as jump buttons and dashed plot lines."""
    from .task_html import write_task_html as _write_task_html

    return _write_task_html(res, rep, path, **options)
