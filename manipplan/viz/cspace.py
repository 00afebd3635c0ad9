"""C-space pictures: the C-obstacles of two joints as a PNG (cf. Siciliano et al., Fig. 12.4).

:func:`cspace_slice` checks every cell of a grid over two joints (the other joints at the start
values) and labels each occupied cell by the obstacle it hits (the first in scene order), or
``self`` for self-collision. :func:`render_png` draws it: free space light, each C-obstacle in
its own dark colour, start and goal marked, and paths on top (a grid path, or any planner's path
projected on the two joints). With matplotlib (installed with toppra) the picture has axes, a
legend and, on the left, a top view of the robot and the obstacles; without it a minimal PNG
(zlib only) of the grid itself is written.
"""

from __future__ import annotations

import itertools
import math
import struct
import time
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..planning.grid import CSpaceGrid, build_grid

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ..robot import Robot
    from ..scene.model import Obstacle, Scene

FREE_RGB = (0.95, 0.95, 0.91)
SELF_RGB = (0.22, 0.22, 0.22)
OBSTACLE_RGB = [  # dark, tellable apart
    (0.55, 0.12, 0.12), (0.12, 0.25, 0.55), (0.15, 0.42, 0.18), (0.42, 0.22, 0.52),
    (0.52, 0.36, 0.10), (0.08, 0.42, 0.42), (0.50, 0.15, 0.35), (0.30, 0.30, 0.10),
]
PATH_RGB = (1.0, 0.55, 0.0)
FINAL_RGB = (0.0, 0.75, 0.95)
START_RGB = (0.1, 0.8, 0.2)
GOAL_RGB = (0.95, 0.1, 0.1)


@dataclass
class CSpaceSlice:
    """The occupancy of two joints' C-space, each occupied cell labelled.

    ``labels[i, j]``: -1 free; ``k`` < len(obstacles): collides with ``label_names[k]`` (first
    in scene order); the last label is ``self`` (robot/attached vs robot). Axis 0 is
    ``grid.joint_names[0]``.
    """

    grid: CSpaceGrid
    labels: np.ndarray
    label_names: list[str]
    scene: Scene
    time_s: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def occupied_fraction(self) -> float:
        return float((self.labels >= 0).mean())


def cspace_slice(
    robot: Robot,
    scene: Scene,
    joints: Sequence[str],
    q_base: np.ndarray,
    *,
    cells_per_joint: int = 256,
    backend: str = "coal",
    label: bool = True,
) -> CSpaceSlice:
    """Occupancy of ``joints`` (2 of the group) with the others at ``q_base``, labelled by obstacle.

    Labelling costs one batch check per obstacle over the still-unlabelled occupied cells (a
    checker per obstacle), not a contact query per cell. ``label=False``: one label for all.
    """
    from ..collision import make_checker
    from ..errors import PlanningError

    if len(joints) != 2:
        raise PlanningError(f"a C-space picture shows 2 joints; got {len(joints)} ({', '.join(joints) or 'none'})")
    t0 = time.perf_counter()
    checker = make_checker(robot, scene, backend)
    grid = build_grid(robot, checker, joints=list(joints), q_base=q_base, cells_per_joint=cells_per_joint, max_dof=2)
    occ = np.flatnonzero(~grid.free.reshape(-1))
    labels = np.full(grid.n_cells, -1, dtype=np.int16)
    if not label:
        names = ["occupied"]
        labels[occ] = 0
    else:
        names = [o.name for o in scene.obstacles] + ["self"]
        # per-obstacle checkers see that obstacle only, and no self pairs (all allowed)
        own = list(robot.link_names) + [a.name for a in scene.attached]
        world_only = scene.allowed_pairs | {frozenset(p) for p in itertools.combinations(own, 2)}
        todo = occ
        for k, o in enumerate(scene.obstacles):
            if not len(todo):
                break
            c = make_checker(robot, replace(scene, obstacles=(o,), allowed_pairs=frozenset(world_only)), backend)
            hit = ~c.is_valid_batch(grid.to_full(grid.centres(todo)))
            labels[todo[hit]] = k
            todo = todo[~hit]
        labels[todo] = len(names) - 1  # self-collision (or attached objects vs the robot)
    labels = labels.reshape(grid.shape)
    counts = {n: int((labels == k).sum()) for k, n in enumerate(names) if (labels == k).any()}
    return CSpaceSlice(grid, labels, names, scene, time.perf_counter() - t0, counts)


# ------------------------------------------------------------------------------ drawing helpers


def label_rgb(sl: CSpaceSlice) -> np.ndarray:
    """(n0, n1, 3) float colours of the cells."""
    pal = np.array([FREE_RGB] + [OBSTACLE_RGB[k % len(OBSTACLE_RGB)] for k in range(len(sl.label_names) - 1)]
                   + [SELF_RGB])
    idx = sl.labels.astype(np.int64) + 1
    idx[sl.labels == len(sl.label_names) - 1] = len(pal) - 1
    return pal[idx]


def _polylines(sl: CSpaceSlice, path_sub: np.ndarray) -> list[np.ndarray]:
    """Split a grid-coordinate path where it wraps at +-pi, running each piece out past the border."""
    g = sl.grid
    out: list[list[np.ndarray]] = [[path_sub[0]]]
    for a, b in zip(path_sub[:-1], path_sub[1:], strict=True):
        d = g.sub_distance(a, b)
        if np.allclose(a + d, b, atol=1e-9):
            out[-1].append(b)
        else:  # crosses the seam: a -> a+d leaves the picture, b-d -> b enters on the other side
            out[-1].append(a + d)
            out.append([b - d, b])
    return [np.array(p) for p in out]


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _hull(P: np.ndarray) -> np.ndarray:
    """Convex hull (monotone chain) of 2D points, counter-clockwise."""
    P = np.unique(np.round(P, 12), axis=0)
    if len(P) < 3:
        return P

    def half(pts: np.ndarray) -> list[np.ndarray]:
        h: list[np.ndarray] = []
        for p in pts:
            while len(h) >= 2 and _cross2(h[-1] - h[-2], p - h[-2]) <= 0:
                h.pop()
            h.append(p)
        return h

    lower, upper = half(P), half(P[::-1])
    return np.array(lower[:-1] + upper[:-1])


def footprint(o: Obstacle) -> np.ndarray:
    """Top view (x, y) outline of an obstacle: the convex hull of its projection."""
    s = o.shape
    T = o.pose.matrix()
    ang = np.linspace(0, 2 * math.pi, 32, endpoint=False)
    if s.kind == "box":
        hx, hy, hz = (0.5 * np.asarray(s.size)).tolist()
        local = np.array([[x, y, z] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)])
    elif s.kind == "sphere":
        c = T[:3, 3]
        return c[:2] + float(s.radius) * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    elif s.kind in ("cylinder", "capsule"):
        r, hl = float(s.radius), 0.5 * float(s.length)
        if s.kind == "capsule":
            hl += r
        ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
        local = np.vstack([np.c_[ring, np.full(len(ring), z)] for z in (-hl, hl)])
    else:
        from ..collision.meshes import mesh_arrays

        local, _F = mesh_arrays(s)
    W = local @ T[:3, :3].T + T[:3, 3]
    return _hull(W[:, :2])


def arm_polyline(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(m, 3) world positions of the joint origins from the base to the tip frame at ``q``."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_pin(q))
    pts = [np.zeros(3)] + [np.asarray(data.oMi[j].translation).copy() for j in range(1, robot.model.njoints)]
    pts.append(robot.fk(q)[:3, 3])
    return np.array(pts)


# ------------------------------------------------------------------------------ PNG output


def write_png_rgb(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an (h, w, 3) uint8 image as PNG with zlib only (no image library needed)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    p = Path(path)
    p.write_bytes(png)
    return p


def _raster(sl: CSpaceSlice, start: np.ndarray | None, goals: Sequence[np.ndarray], paths: Sequence[np.ndarray],
            px: int) -> np.ndarray:
    """The grid as an image (joint 0 to the right, joint 1 up), paths and markers drawn in."""
    g = sl.grid
    img = np.repeat(np.repeat(label_rgb(sl), px, axis=0), px, axis=1)  # (n0*px, n1*px, 3)
    img = np.transpose(img, (1, 0, 2))[::-1].copy()  # rows = joint 1, top = upper limit
    H, W = img.shape[:2]
    lo = g.lower
    span = g.step * np.array(g.shape)

    def pix(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = (np.asarray(q)[..., 0] - lo[0]) / span[0] * W
        v = H - (np.asarray(q)[..., 1] - lo[1]) / span[1] * H
        return u, v

    def dot(q: np.ndarray, rgb: tuple[float, float, float], r: int) -> None:
        u, v = pix(q)
        yy, xx = np.ogrid[:H, :W]
        img[(xx - u) ** 2 + (yy - v) ** 2 <= r * r] = rgb

    for k, p in enumerate(paths):
        col = PATH_RGB if k == 0 else FINAL_RGB
        for line in _polylines(sl, p):
            for a, b in zip(line[:-1], line[1:], strict=True):
                ua, va = pix(a)
                ub, vb = pix(b)
                m = int(max(abs(ub - ua), abs(vb - va), 1) * 2)
                t = np.linspace(0, 1, m + 1)
                u = np.rint(ua + t * (ub - ua)).astype(int)
                v = np.rint(va + t * (vb - va)).astype(int)
                for du in (-1, 0, 1):
                    for dv in (-1, 0, 1):
                        ok = (u + du >= 0) & (u + du < W) & (v + dv >= 0) & (v + dv < H)
                        img[v[ok] + dv, u[ok] + du] = col
    r = max(3, H // 90)
    if start is not None:
        dot(start, START_RGB, r)
    for q in goals:
        dot(q, GOAL_RGB, r)
    return np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)


def render_png(
    sl: CSpaceSlice,
    path_png: str | Path,
    *,
    q_start: np.ndarray | None = None,
    q_goals: Sequence[np.ndarray] = (),
    paths: Sequence[np.ndarray] = (),
    path_labels: Sequence[str] = (),
    title: str = "",
    workspace: bool = True,
    engine: str = "auto",
) -> Path:
    """Write the picture. ``q_start``/``q_goals``/``paths`` are group configurations (projected on
    the slice's joints). ``engine``: ``auto`` (matplotlib if importable), ``matplotlib`` or
    ``raw`` (zlib PNG of the grid, 2+ pixels per cell, no axes or legend)."""
    g = sl.grid
    proj = (lambda Q: g.project(np.atleast_2d(np.asarray(Q, dtype=float))))  # noqa: E731
    start = None if q_start is None else proj(q_start)[0]
    goals = [proj(q)[0] for q in q_goals]
    psub = [proj(p) for p in paths if p is not None and len(p)]
    if engine == "auto":
        try:
            import matplotlib  # noqa: F401
        except ImportError:  # pragma: no cover
            engine = "raw"
        else:
            engine = "matplotlib"
    if engine == "raw":
        px = max(2, int(math.ceil(512 / max(g.shape))))
        return write_png_rgb(path_png, _raster(sl, start, goals, psub, px))
    if engine != "matplotlib":
        from ..errors import ManipplanError

        raise ManipplanError(f"render_png: engine must be auto, matplotlib or raw, got {engine!r}")
    return _render_mpl(sl, Path(path_png), start, goals, psub, list(path_labels), title,
                       [np.atleast_2d(np.asarray(p, dtype=float)) for p in paths if p is not None and len(p)],
                       q_start, list(q_goals), workspace)


def _render_mpl(sl: CSpaceSlice, out: Path, start: np.ndarray | None, goals: list[np.ndarray],
                psub: list[np.ndarray], labels: list[str], title: str, full_paths: list[np.ndarray],
                q_start: np.ndarray | None, q_goals: list[np.ndarray], workspace: bool) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    g = sl.grid
    robot = g.robot
    ws = workspace and q_start is not None
    fig = Figure(figsize=(12.5 if ws else 7.0, 6.6), dpi=110)
    FigureCanvasAgg(fig)
    if ws:
        ax_w, ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.15]})
    else:
        ax = fig.subplots(1, 1)
    lo = g.lower
    hi = g.lower + g.step * np.array(g.shape)
    img = np.transpose(label_rgb(sl), (1, 0, 2))
    ax.imshow(img, origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]), aspect="auto", interpolation="nearest")
    for k, p in enumerate(psub):
        col = PATH_RGB if k == 0 else FINAL_RGB
        lab = labels[k] if k < len(labels) else f"path {k + 1}"
        for i, line in enumerate(_polylines(sl, p)):
            ax.plot(line[:, 0], line[:, 1], color=col, lw=2.2 if k == 0 else 1.6, ls="-" if k == 0 else "--",
                    label=lab if i == 0 else None, zorder=3 + k)
    if start is not None:
        ax.plot(*start, "o", ms=10, mfc=START_RGB, mec="k", label="start", zorder=6)
    for i, q in enumerate(goals):
        ax.plot(*q, "*", ms=15, mfc=GOAL_RGB, mec="k", label="goal" if i == 0 else None, zorder=6)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    unit = ["rad" if j.kind != "prismatic" else "m" for j in (robot.joints[i] for i in g.joint_indices)]
    wrapn = ["  (wraps at ±π)" if w else "" for w in g.wrap]
    ax.set_xlabel(f"{g.joint_names[0]} [{unit[0]}]{wrapn[0]}")
    ax.set_ylabel(f"{g.joint_names[1]} [{unit[1]}]{wrapn[1]}")
    handles, labs = ax.get_legend_handles_labels()
    for k, n in enumerate(sl.label_names):
        if n in sl.counts:
            col = SELF_RGB if k == len(sl.label_names) - 1 else OBSTACLE_RGB[k % len(OBSTACLE_RGB)]
            handles.append(Patch(color=col))
            labs.append(f"C-obstacle: {n} ({100 * sl.counts[n] / g.n_cells:.1f}%)")
    ax.legend(handles, labs, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=3, fontsize=7.5, frameon=False)
    fixed = [n for i, n in enumerate(robot.joint_names) if i not in set(g.joint_indices.tolist())]
    sub = f"{g.shape[0]} x {g.shape[1]} cells; {100 * sl.occupied_fraction:.1f}% occupied"
    if fixed:
        sub += f"; {len(fixed)} other joints at the start values"
    ax.set_title((title + "\n" if title else "") + sub, fontsize=9)
    if ws:
        _draw_workspace(ax_w, sl, q_start, q_goals, full_paths)
    fig.tight_layout()
    fig.savefig(out, format="png")
    return out


def _draw_workspace(ax, sl: CSpaceSlice, q_start: np.ndarray, q_goals: list[np.ndarray],  # noqa: ANN001
                    paths: list[np.ndarray]) -> None:
    """Top view (world x-y): obstacle outlines in their C-obstacle colours, the arm at start, goal
    and along the first path."""
    from matplotlib.patches import Polygon

    robot = sl.grid.robot
    pts_all = []
    for k, o in enumerate(sl.scene.obstacles):
        P = footprint(o)
        pts_all.append(P)
        ax.add_patch(Polygon(P, closed=True, fc=OBSTACLE_RGB[k % len(OBSTACLE_RGB)], ec="k", lw=0.6, alpha=0.9))
        c = P.mean(axis=0)
        ax.text(c[0], c[1], o.name, ha="center", va="center", fontsize=7, color="w")
    if paths:
        p = paths[0]
        from ..paths import densify

        dense = densify(robot, p, 0.05)
        for q in dense[:: max(1, len(dense) // 25)]:
            a = arm_polyline(robot, q)
            ax.plot(a[:, 0], a[:, 1], "-", color=PATH_RGB, lw=1, alpha=0.35)
            pts_all.append(a[:, :2])
    for q, col, lab in [(q_start, START_RGB, "start")] + [(q, GOAL_RGB, "goal") for q in q_goals[:1]]:
        a = arm_polyline(robot, q)
        ax.plot(a[:, 0], a[:, 1], "-o", color=col, lw=3, ms=4, mec="k", label=lab)
        pts_all.append(a[:, :2])
    P = np.vstack(pts_all)
    c = 0.5 * (P.min(axis=0) + P.max(axis=0))
    r = 0.55 * float((P.max(axis=0) - P.min(axis=0)).max()) + 0.05
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.set_title(f"{robot.name}: top view of the world (obstacles as outlines)", fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=7.5, frameon=False)
