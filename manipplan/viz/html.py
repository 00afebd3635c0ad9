"""A self-contained HTML page of one planned motion: :func:`write_html`.

The page works opened from disk with no network: three.js (vendored, ``static/three.min.js``)
and the viewer script are inlined, the robot's collision geometry and the obstacles are
embedded as base64 float32 arrays, and the plots are inline SVG drawn here in Python.

* 3D view: the robot's collision geometry (what the checker used: coal's BVH meshes and
  primitives) and the scene's obstacles and attached objects, animated from per-frame world
  poses of every geometry object computed with Pinocchio; play/pause, time slider, speed,
  orbit/pan/zoom, the tool-tip path, and the closest robot–obstacle pair highlighted.
* Plots, all sharing the time cursor of the animation (click a plot to seek): clearance,
  manipulability and sigma_min against their thresholds, then per joint position, velocity and
  acceleration (and torque when torque limits were enforced) against the limits.
* The summary table of the report dict (:func:`manipplan.report.build_report`) and the full
  report as JSON.

Design notes: docs/html.md.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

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
#: points per plotted curve at most
MAX_PLOT_POINTS = 600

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
    plots = _plots_html(out, rep)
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
        '<div class="legend">' + _legend(rep) + "</div>",
        "</div>",
        '<div class="summary">' + _summary_table(rep, out) + "</div>",
        "</section>",
        plots,
        '<details class="raw"><summary>full report (JSON)</summary><pre>'
        + _e(json.dumps(_json_safe(rep), indent=1, ensure_ascii=False)) + "</pre></details>",
        "<footer>generated by manipplan " + _e(__version__) + f"; 3D view: three.js {THREE_REVISION} (MIT license), "
        "embedded. Drag to orbit, right-drag or shift-drag to pan, wheel to zoom, double-click to reset the view; "
        "click a plot to jump to that time.</footer>",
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


def _b64(a: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _mesh_entry(V: np.ndarray, F: np.ndarray) -> dict[str, Any]:
    V = np.asarray(V, dtype=float).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    idx = "<u2" if len(V) < 65536 else "<u4"
    return {"kind": "mesh", "v": _b64(V, "<f4"), "f": _b64(F, idx), "index": "u16" if idx == "<u2" else "u32",
            "ntris": int(len(F))}


def decimate(V: np.ndarray, F: np.ndarray, max_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a triangle mesh to at most ``max_triangles`` by vertex clustering.

    Vertices are snapped to a grid (coarser until the budget holds), each cell's vertices merge
    into their mean, and triangles that collapse or repeat are dropped. Crude but robust and
    dependency-free; good enough for a viewer (the checker keeps the full mesh).
    """
    V = np.asarray(V, dtype=float).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) <= max_triangles or len(V) == 0:
        return V, F
    lo = V.min(axis=0)
    ext = float(np.max(V.max(axis=0) - lo)) or 1.0
    best = None
    for cells in (512, 384, 256, 192, 128, 96, 64, 48, 32, 24, 16, 12, 8, 6, 4, 3, 2):
        h = ext / cells
        key = np.floor((V - lo) / h).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = np.asarray(inv).reshape(-1)
        G = inv[F]
        keep = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])
        G = G[keep]
        if len(G):
            _, first = np.unique(np.sort(G, axis=1), axis=0, return_index=True)
            G = G[np.sort(first)]
        best = (inv, G)
        if len(G) <= max_triangles:
            break
    assert best is not None
    inv, G = best
    n = int(inv.max()) + 1
    Vn = np.zeros((n, 3))
    np.add.at(Vn, inv, V)
    Vn /= np.bincount(inv, minlength=n)[:, None]
    used = np.unique(G.reshape(-1))
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Vn[used], remap[G]


def _coal_shape(geom: Any, gobj: Any) -> tuple[dict[str, Any] | None, tuple[np.ndarray, np.ndarray] | None]:
    """(primitive description, None) or (None, (V, F)) of a coal geometry, or (None, None)."""
    kind = type(geom).__name__
    if kind == "Box":
        return {"kind": "box", "size": (2.0 * np.asarray(geom.halfSide, dtype=float)).tolist()}, None
    if kind == "Sphere":
        return {"kind": "sphere", "radius": float(geom.radius)}, None
    if kind in ("Cylinder", "Capsule", "Cone"):
        return {"kind": kind.lower(), "radius": float(geom.radius), "length": 2.0 * float(geom.halfLength)}, None
    if kind == "Ellipsoid":
        return {"kind": "ellipsoid", "radii": np.asarray(geom.radii, dtype=float).tolist()}, None
    if hasattr(geom, "num_tris") and hasattr(geom, "vertices") and int(geom.num_tris) > 0:
        V = np.asarray(geom.vertices(), dtype=float).reshape(-1, 3)
        n = int(geom.num_tris)
        F = np.empty((n, 3), dtype=np.int64)
        for i in range(n):
            tr = geom.tri_indices(i)
            F[i] = (tr[0], tr[1], tr[2])
        return None, (V, F)
    if hasattr(geom, "points"):  # ConvexBase
        try:
            import trimesh

            hull = trimesh.convex.convex_hull(np.asarray(geom.points(), dtype=float).reshape(-1, 3))
            return None, (np.asarray(hull.vertices), np.asarray(hull.faces))
        except Exception:  # noqa: BLE001 - fall through to the mesh file
            pass
    mesh_path = str(getattr(gobj, "meshPath", "") or "")
    if mesh_path and Path(mesh_path).is_file():
        try:
            import trimesh

            m: Any = trimesh.load(mesh_path, force="mesh")
            scale = np.asarray(getattr(gobj, "meshScale", (1.0, 1.0, 1.0)), dtype=float)
            return None, (np.asarray(m.vertices) * scale, np.asarray(m.faces))
        except Exception:  # noqa: BLE001
            pass
    return None, None


def _scene_shape(shape: Any) -> tuple[dict[str, Any] | None, tuple[np.ndarray, np.ndarray] | None]:
    """A :class:`manipplan.scene.model.Shape` as a primitive description or a mesh."""
    if shape.kind == "box":
        return {"kind": "box", "size": [float(v) for v in shape.size]}, None
    if shape.kind == "sphere":
        return {"kind": "sphere", "radius": float(shape.radius)}, None
    if shape.kind in ("cylinder", "capsule"):
        return {"kind": shape.kind, "radius": float(shape.radius), "length": float(shape.length)}, None
    from ..collision.meshes import mesh_arrays

    return None, mesh_arrays(shape)


def _budgeted(meshes: list[tuple[int, np.ndarray, np.ndarray]], budget: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Decimate meshes (index, V, F) so that their triangles add up to about ``budget``."""
    total = sum(len(F) for _, _, F in meshes)
    res = {}
    for i, V, F in meshes:
        if total > budget:
            share = max(200, int(budget * len(F) / total))
            V, F = decimate(V, F, share)
        res[i] = (V, F)
    return res


def _xyzquat(M: Any) -> np.ndarray:
    import pinocchio as pin

    return np.asarray(pin.SE3ToXYZQUAT(M), dtype=float)


def _pose7(pose: Any) -> list[float]:
    return [*map(float, pose.position), *map(float, pose.quat_xyzw)]


def _local_box(shape: dict[str, Any] | None, mesh: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lo, hi) of a shape in its own frame."""
    if mesh is not None:
        V = np.asarray(mesh[0], dtype=float).reshape(-1, 3)
        return (V.min(axis=0), V.max(axis=0)) if len(V) else (np.zeros(3), np.zeros(3))
    assert shape is not None
    k = shape["kind"]
    if k == "box":
        h = 0.5 * np.asarray(shape["size"], dtype=float)
    elif k == "sphere":
        h = np.full(3, float(shape["radius"]))
    elif k == "ellipsoid":
        h = np.asarray(shape["radii"], dtype=float)
    else:
        r, half = float(shape["radius"]), 0.5 * float(shape["length"])
        h = np.array([r, r, half + (r if k == "capsule" else 0.0)])
    return -h, h


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions x, y, z, w → (..., 3, 3) rotation matrices."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _world_box(corners: np.ndarray, X7: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of local ``corners`` (8, 3) under poses ``X7`` (M, 7) (position, quaternion xyzw)."""
    X7 = np.atleast_2d(X7)
    P = np.einsum("mij,cj->mci", _quat_matrix(X7[:, 3:]), corners) + X7[:, None, :3]
    P = P.reshape(-1, 3)
    return P.min(axis=0), P.max(axis=0)


# ---------------------------------------------------------------------------------------------
# the 3D scene
# ---------------------------------------------------------------------------------------------


def _scene_data(out: Any, rep: dict[str, Any], *, fps: float, max_frames: int, notes: list[str]) -> dict[str, Any]:
    import pinocchio as pin

    prob = out.problem
    robot, scene = prob.robot, prob.scene
    model, gm = robot.model, robot.collision_model
    traj = out.trajectory

    # animation times and configurations
    if traj is not None and traj.duration > 0:
        T = float(traj.duration)
        n_frames = int(min(max_frames, max(2, math.ceil(T * fps) + 1)))
        times = np.linspace(0.0, T, n_frames)
        Q = np.asarray(traj.sample(times)[0], dtype=float)
    else:
        T = 0.0
        times = np.zeros(1)
        q0 = out.plan.path[0] if getattr(out.plan, "path", None) is not None else prob.q_start
        Q = np.asarray(q0, dtype=float).reshape(1, -1)
        notes.append("no timed trajectory: the 3D view shows the start configuration only")

    between = [str(x) for x in ((rep.get("clearance") or {}).get("between") or [])]

    geoms: list[dict[str, Any]] = []
    dyn_robot: list[int] = []  # geometry object index per robot slot
    robot_meshes: list[tuple[int, np.ndarray, np.ndarray]] = []
    link_color: dict[int, str] = {}
    for gi, go in enumerate(gm.geometryObjects):
        shape, mesh = _coal_shape(go.geometry, go)
        if shape is None and mesh is None:
            notes.append(f"robot geometry {go.name} ({type(go.geometry).__name__}) is not drawn")
            continue
        link = robot.geometry_links[gi]
        if go.parentJoint not in link_color:
            link_color[go.parentJoint] = ROBOT_COLORS[len(link_color) % 2]
        entry = {"name": go.name, "group": "robot", "link": link, "slot": len(dyn_robot),
                 "color": HIGHLIGHT_COLOR if link in between else link_color[go.parentJoint], "opacity": 1.0,
                 "shape": shape, "box": _local_box(shape, mesh)}
        if mesh is not None:
            robot_meshes.append((len(geoms), *mesh))
        geoms.append(entry)
        dyn_robot.append(gi)
    n_robot_slots = len(dyn_robot)

    attached = list(scene.attached)
    att_frames: list[tuple[int, Any] | None] = []
    scene_meshes: list[tuple[int, np.ndarray, np.ndarray]] = []
    for k, a in enumerate(attached):
        try:
            shape, mesh = _scene_shape(a.shape)
        except Exception as exc:  # noqa: BLE001 - draw what can be drawn
            notes.append(f"attached object {a.name} is not drawn: {exc}")
            att_frames.append(None)
            continue
        att_frames.append((robot.frame_id(a.link), pin.SE3(a.pose.rotation, np.asarray(a.pose.position, dtype=float))))
        entry = {"name": a.name, "group": "attached", "link": a.link, "slot": n_robot_slots + k,
                 "color": HIGHLIGHT_COLOR if a.name in between else ATTACHED_COLOR, "opacity": 1.0, "shape": shape,
                 "box": _local_box(shape, mesh)}
        if mesh is not None:
            scene_meshes.append((len(geoms), *mesh))
        geoms.append(entry)
    n_slots = n_robot_slots + len(attached)

    lo_obs, hi_obs = [], []
    for o in scene.obstacles:
        try:
            shape, mesh = _scene_shape(o.shape)
        except Exception as exc:  # noqa: BLE001
            notes.append(f"obstacle {o.name} is not drawn: {exc}")
            continue
        entry = {"name": o.name, "group": "obstacle", "slot": -1, "pose": _pose7(o.pose),
                 "color": HIGHLIGHT_COLOR if o.name in between else OBSTACLE_COLOR, "opacity": 0.9, "shape": shape}
        olo, ohi = _world_box(_corners(*_local_box(shape, mesh)), np.array(_pose7(o.pose)))
        lo_obs.append(olo)
        hi_obs.append(ohi)
        if mesh is not None:
            scene_meshes.append((len(geoms), *mesh))
        geoms.append(entry)

    for i, (V, F) in _budgeted(robot_meshes, MAX_ROBOT_TRIANGLES).items():
        geoms[i]["shape"] = _mesh_entry(V, F)
    for i, (V, F) in _budgeted(scene_meshes, MAX_SCENE_TRIANGLES).items():
        geoms[i]["shape"] = _mesh_entry(V, F)

    # per-frame world poses of every moving geometry, and the tip path
    data = model.createData()
    gdata = pin.GeometryData(gm)
    tip_id = robot.frame_id(robot.tip_frame)
    X = np.zeros((len(Q), max(n_slots, 1), 7))
    tip = np.zeros((len(Q), 3))
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(model, data, robot.to_pin(q))
        pin.updateGeometryPlacements(model, data, gm, gdata)
        for s, gi in enumerate(dyn_robot):
            X[k, s] = _xyzquat(gdata.oMg[gi])
        for j, af in enumerate(att_frames):
            if af is not None:
                X[k, n_robot_slots + j] = _xyzquat(data.oMf[af[0]] * af[1])
        tip[k] = data.oMf[tip_id].translation

    # framing: the robot's swept volume, and the obstacles near it
    boxes = [_world_box(_corners(*g["box"]), X[:, g["slot"]]) for g in geoms if g["group"] != "obstacle"]
    if boxes:
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    else:
        lo, hi = np.full(3, -0.5), np.full(3, 0.5)
    if lo_obs:
        olo = np.maximum(np.min(lo_obs, axis=0), lo - 1.0)
        ohi = np.minimum(np.max(hi_obs, axis=0), hi + 1.0)
        lo, hi = np.minimum(lo, olo), np.maximum(hi, ohi)
    center = 0.5 * (lo + hi)
    radius = max(0.2, 0.5 * float(np.linalg.norm(hi - lo)))

    events = []
    cl = rep.get("clearance") or {}
    if cl.get("at_time_s") is not None and cl.get("min_m") is not None:
        events.append({"t": cl["at_time_s"], "label": f"min clearance {1000 * cl['min_m']:.1f} mm"})
    sg = rep.get("singularity") or {}
    if sg.get("at_time_s") is not None and sg.get("min_manipulability") is not None:
        events.append({"t": sg["at_time_s"], "label": f"min manipulability {sg['min_manipulability']:.4g}"})

    for g in geoms:
        g.pop("box", None)
    return {
        "duration": T,
        "nframes": len(times),
        "nslots": n_slots,
        "times_uniform": True,
        "frames": _b64(X[:, :max(n_slots, 1)], "<f4"),
        "tip": _b64(tip, "<f4"),
        "geoms": geoms,
        "view": {"center": center.tolist(), "radius": radius, "floor": float(min(0.0, lo[2]))},
        "events": events,
        "between": between,
    }


# ---------------------------------------------------------------------------------------------
# plots (inline SVG)
# ---------------------------------------------------------------------------------------------


def _nice_ticks(lo: float, hi: float, n: int = 4) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo] if math.isfinite(lo) else []
    raw = (hi - lo) / max(1, n)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step - 1e-9) * step
    ticks: list[float] = []
    v = start
    while v <= hi + 1e-9 * step and len(ticks) < 20:
        ticks.append(0.0 if abs(v) < 1e-12 * step else v)
        v += step
    return ticks


def _fmt_tick(v: float) -> str:
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e4 or a < 1e-3:
        return f"{v:.0e}"
    return f"{v:.4g}"


class _Plot:
    """One small line plot against time, as an SVG string."""

    W, H = 360, 150
    ML, MR, MT, MB = 48, 10, 20, 22

    def __init__(self, title: str, unit: str, duration: float) -> None:
        self.title, self.unit, self.T = title, unit, duration
        self.series: list[tuple[np.ndarray, np.ndarray, str, str]] = []
        self.hlines: list[tuple[float, str, str]] = []
        self.marks: list[tuple[float, float, str]] = []
        self.empty_note = ""

    def line(self, t: np.ndarray, y: np.ndarray, cls: str = "s0", label: str = "") -> None:
        self.series.append((np.asarray(t, float), np.asarray(y, float), cls, label))

    def hline(self, y: float, cls: str, label: str) -> None:
        if y is not None and math.isfinite(y):
            self.hlines.append((float(y), cls, label))

    def mark(self, t: float, y: float, label: str) -> None:
        if math.isfinite(t) and math.isfinite(y):
            self.marks.append((float(t), float(y), label))

    def svg(self) -> str:
        W, H, ML, MR, MT, MB = self.W, self.H, self.ML, self.MR, self.MT, self.MB
        T = self.T if self.T > 0 else 1.0
        ys = [y[np.isfinite(y)] for _, y, _, _ in self.series]
        vals = np.concatenate(ys + [np.array([h for h, _, _ in self.hlines])]) if ys or self.hlines else np.array([])
        vals = vals[np.isfinite(vals)]
        parts = [f'<svg class="plot" viewBox="0 0 {W} {H}" data-x0="{ML}" data-x1="{W - MR}" data-t1="{T:.9g}" '
                 f'role="img" aria-label="{_e(self.title)}">',
                 f'<text class="ttl" x="{ML}" y="13">{_e(self.title)}'
                 + (f' <tspan class="unit">[{_e(self.unit)}]</tspan>' if self.unit else "") + "</text>"]
        if len(vals) == 0:
            parts.append(f'<text class="empty" x="{W / 2}" y="{H / 2}">{_e(self.empty_note or "no data")}</text></svg>')
            return "".join(parts)
        lo, hi = float(vals.min()), float(vals.max())
        if hi - lo < 1e-12 * max(1.0, abs(hi)):
            lo, hi = lo - max(1.0, abs(lo)) * 0.1 - 1e-9, hi + max(1.0, abs(hi)) * 0.1 + 1e-9
        pad = 0.06 * (hi - lo)
        lo, hi = lo - pad, hi + pad
        x0, x1, y0, y1 = ML, W - MR, H - MB, MT  # y0 = bottom pixel

        def X(t: np.ndarray | float) -> Any:
            return x0 + (x1 - x0) * np.asarray(t) / T

        def Y(v: np.ndarray | float) -> Any:
            return y0 + (y1 - y0) * (np.asarray(v) - lo) / (hi - lo)

        parts.append(f'<rect class="frame" x="{x0}" y="{y1}" width="{x1 - x0}" height="{y0 - y1}"/>')
        for v in _nice_ticks(lo, hi, 4):
            py = float(Y(v))
            parts.append(f'<line class="grid" x1="{x0}" x2="{x1}" y1="{py:.1f}" y2="{py:.1f}"/>'
                         f'<text class="yt" x="{x0 - 4}" y="{py + 3.5:.1f}">{_fmt_tick(v)}</text>')
        for v in _nice_ticks(0.0, T, 5):
            px = float(X(v))
            parts.append(f'<line class="grid" x1="{px:.1f}" x2="{px:.1f}" y1="{y1}" y2="{y0}"/>'
                         f'<text class="xt" x="{px:.1f}" y="{y0 + 13}">{_fmt_tick(v)}</text>')
        parts.append(f'<text class="xl" x="{x1}" y="{H - 1}">t [s]</text>')
        if lo < 0 < hi:
            parts.append(f'<line class="zero" x1="{x0}" x2="{x1}" y1="{float(Y(0)):.1f}" y2="{float(Y(0)):.1f}"/>')
        for h, cls, label in self.hlines:
            py = float(Y(h))
            parts.append(f'<line class="{cls}" x1="{x0}" x2="{x1}" y1="{py:.1f}" y2="{py:.1f}"><title>{_e(label)}</title></line>')
        for ts, y, cls, label in self.series:
            ok = np.isfinite(y)
            pts = np.column_stack([X(ts[ok]), Y(y[ok])])
            s = " ".join(f"{a:.1f},{b:.1f}" for a, b in pts)
            parts.append(f'<polyline class="{cls}" points="{s}">' + (f"<title>{_e(label)}</title>" if label else "") + "</polyline>")
        for tm, ym, label in self.marks:
            px, py = float(X(tm)), float(Y(ym))
            anchor = "end" if px > x1 - 60 else "start"
            dx = -5 if anchor == "end" else 5
            ty = py - 5 if py > y1 + 12 else py + 12
            parts.append(f'<circle class="mk" cx="{px:.1f}" cy="{py:.1f}" r="3"/>'
                         f'<text class="mkl" x="{px + dx:.1f}" y="{ty:.1f}" text-anchor="{anchor}">{_e(label)}</text>')
        parts.append(f'<line class="cur" x1="{x0}" x2="{x0}" y1="{y1}" y2="{y0}"/></svg>')
        return "".join(parts)


def _plots_html(out: Any, rep: dict[str, Any]) -> str:
    traj = out.trajectory
    if traj is None or not traj.duration > 0:
        return '<section class="plots"><p class="note">No timed trajectory: nothing to plot.</p></section>'
    robot = out.problem.robot
    T = float(traj.duration)
    rate = min(200.0, MAX_PLOT_POINTS / T)
    t, q, qd, qdd = traj.sample_uniform(rate)
    opts = out.options
    vmax, amax = np.asarray(robot.velocity_limits, float), np.asarray(robot.acceleration_limits, float)
    vs, as_ = float(opts.velocity_scaling), float(opts.acceleration_scaling)
    peaks = {(p.quantity, p.joint_index): p for p in (getattr(out.limit_report, "peaks", None) or ())}

    # clearance, manipulability, sigma_min
    top: list[str] = []
    p = _Plot("Clearance (robot – world)", "mm", T)
    if out.clearance is not None and out.clearance_t is not None and np.isfinite(out.clearance).any():
        p.line(out.clearance_t, 1000.0 * np.asarray(out.clearance, float), "s0", "minimum distance")
        p.hline(0.0, "lim", "contact")
        pad = (rep.get("algorithm") or {}).get("planning_padding_m")
        if pad:
            p.hline(1000.0 * pad, "phys", f"planning padding {1000 * pad:g} mm")
        if math.isfinite(out.min_clearance):
            p.mark(out.min_clearance_time, 1000.0 * out.min_clearance, f"min {1000 * out.min_clearance:.1f} mm")
    else:
        p.empty_note = "no robot–world pairs to measure"
    top.append(p.svg())
    sing = out.singularity
    prof = getattr(sing, "profile", None)
    if prof is not None and prof.t is not None:
        w = np.asarray(prof.manipulability, float)
        p = _Plot("Manipulability w = √det(J Jᵀ)", "", T)
        p.line(prof.t, w, "s0", "manipulability")
        p.hline(float(opts.min_manipulability), "lim", f"threshold {opts.min_manipulability:g}")
        if len(w):
            k = int(np.argmin(w))
            p.mark(float(prof.t[k]), float(w[k]), f"min {w[k]:.4g}")
        top.append(p.svg())
        s = np.asarray(prof.sigma_min, float)
        p = _Plot("Smallest singular value σ_min of J", "", T)
        p.line(prof.t, s, "s1", "sigma_min")
        p.hline(float(opts.min_sigma), "lim", f"threshold {opts.min_sigma:g}")
        if len(s):
            k = int(np.argmin(s))
            p.mark(float(prof.t[k]), float(s[k]), f"min {s[k]:.4g}")
        top.append(p.svg())

    # per joint: position, velocity, acceleration (torque when enforced)
    with_torque = bool(getattr(opts, "torque_limits", False)) and robot.model.nv > 0
    tau = None
    if with_torque:
        tau = np.array([robot.inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(len(t))])
    cols = ["position", "velocity", "acceleration"] + (["torque"] if with_torque else [])
    rows = []
    for j, name in enumerate(robot.joint_names):
        info = robot.joints[j]
        lin = info.kind == "prismatic"
        u = ("m", "m/s", "m/s²") if lin else ("rad", "rad/s", "rad/s²")
        cells = []
        p = _Plot(f"{name} position", u[0], T)
        p.line(t, q[:, j], "s0")
        if not info.continuous:
            p.hline(float(robot.lower[j]), "lim", f"lower limit {robot.lower[j]:.4g} {u[0]}")
            p.hline(float(robot.upper[j]), "lim", f"upper limit {robot.upper[j]:.4g} {u[0]}")
        cells.append(p.svg())
        for col, y, lim, scale, unit in (("velocity", qd[:, j], vmax[j], vs, u[1]),
                                          ("acceleration", qdd[:, j], amax[j], as_, u[2])):
            p = _Plot(f"{name} {col}", unit, T)
            p.line(t, y, "s0" if col == "velocity" else "s2")
            p.hline(lim * scale, "lim", f"limit {lim * scale:.4g} {unit}" + (f" ({100 * scale:g} % of {lim:.4g})" if scale < 1 else ""))
            p.hline(-lim * scale, "lim", f"limit −{lim * scale:.4g} {unit}")
            if scale < 1:
                p.hline(lim, "phys", f"robot limit {lim:.4g} {unit}")
                p.hline(-lim, "phys", f"robot limit −{lim:.4g} {unit}")
            pk = peaks.get((col, j))
            if pk is not None and pk.limit > 0:
                p.mark(pk.time, pk.value, f"{100 * abs(pk.value) / pk.limit:.0f} %")
            cells.append(p.svg())
        if with_torque and tau is not None:
            eff = float(robot.effort_limits[j])
            p = _Plot(f"{name} torque", "N" if lin else "N m", T)
            p.line(t, tau[:, j], "s1")
            p.hline(eff, "lim", f"effort limit {eff:.4g}")
            p.hline(-eff, "lim", f"effort limit −{eff:.4g}")
            pk = peaks.get(("torque", j))
            if pk is not None and pk.limit > 0:
                p.mark(pk.time, pk.value, f"{100 * abs(pk.value) / pk.limit:.0f} %")
            cells.append(p.svg())
        rows.append("".join(f'<div class="cell">{c}</div>' for c in cells))

    scale_note = (f"Limits drawn solid red are the ones the trajectory was timed and checked against "
                  f"(velocity × {vs:g}, acceleration × {as_:g} of the robot's limits); dotted grey lines are the robot's own limits. "
                  "Markers show each joint's peak from the 1 kHz limit check, in % of its limit.")
    return (
        '<section class="plots"><h2>Clearance and manipulability</h2><div class="row">'
        + "".join(f'<div class="cell">{s}</div>' for s in top) + "</div>"
        + f'<h2>Joints</h2><p class="note">{_e(scale_note)}</p>'
        + f'<div class="jgrid" style="grid-template-columns: repeat({len(cols)}, minmax(0, 1fr))">'
        + "".join(f'<div class="jhead">{c}</div>' for c in cols)
        + "".join(rows) + "</div></section>"
    )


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
                     + (", torque limits enforced" if Tm.get("torque_limits") else "")))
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
