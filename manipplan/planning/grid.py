"""Grid search in C-space: A* and Dijkstra on a discretised configuration space of 1-3 joints.

The C-space of the chosen joints (every other joint held at ``q_base``) is cut into cells;
a cell is *free* when the collision checker accepts its centre (one batch call over all cells).
Cells are joined to their 8 (2 joints) or 26 (3 joints) neighbours; an edge costs the
joint-space distance between the cell centres [rad]. A continuous joint's axis wraps at ±π
(the grid is a torus along it); other joints span their limits, cells tiling [lower, upper].

Edges are checked lazily at the planner's ``resolution``: the search runs on cell occupancy,
then every edge of the path it found is checked at ``resolution`` (one batch call); edges that
fail are removed from the graph and the search is repeated until the path's edges all pass.
Removing edges only raises costs, so the first fully checked path is the cheapest path of the
graph of checked edges: the same optimum as checking every edge first, at a small fraction of
the checks. When a step between neighbouring centres is not longer than ``resolution``, the
edge has no interior states to check and occupancy alone decides it.

A* uses the Euclidean distance to the goal cell (wrapped for continuous joints) plus the cost
of the final segment to the goal: admissible and consistent, so A* and Dijkstra return paths
of the same cost and A* expands fewer cells. The start and goal are snapped to the nearest free
cells whose connecting segment passes the same check.

No path in the grid is *not* a timeout: the search was exhaustive. It is reported as
``no_path`` (proven: no path in the grid) with the message "no path in the C-space grid at
this resolution" and the closest distance reached. A finer grid may find a gap narrower than a
cell, which the message says.
"""

from __future__ import annotations

import difflib
import itertools
import math
import time
from dataclasses import dataclass, field
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from .problem import Status
from .protocol import PlannerOutput

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from ..collision.base import CollisionChecker
    from ..robot import Robot
    from .problem import PlanningProblem

DEFAULT_CELLS: dict[int, int] = {1: 1024, 2: 128, 3: 48}  # cells per joint, by grid dimension
MAX_DOF = 3
MAX_CELLS = 1 << 22  # ~4.2 M cells: ~12 s of collision checks at ~3 us/state
_BATCH = 1 << 15  # states per is_valid_batch call while building (bounds memory, lets us check time)
ALGORITHMS = ("astar", "dijkstra")
PARAMS = ("cells_per_joint", "max_dof", "joints", "max_cells", "max_searches")


class _Timeout(Exception):
    pass


# --------------------------------------------------------------------------------- options


@dataclass(frozen=True, kw_only=True)
class GridOptions:
    """How to discretise and search. ``cells_per_joint``: one number for every grid joint, one
    per joint, or None for :data:`DEFAULT_CELLS` (128 for 2 joints, 48 for 3). ``joints``: the
    group joints to search over (None: all of them); the others stay at the start values."""

    cells_per_joint: int | tuple[int, ...] | None = None
    joints: tuple[str, ...] | None = None
    max_dof: int = MAX_DOF
    max_cells: int = MAX_CELLS
    max_searches: int = 1000  # lazy edge-check rounds before giving up (each removes >= 1 edge)

    def __post_init__(self) -> None:
        c = self.cells_per_joint
        cs = (c,) if isinstance(c, int) else (c or ())
        if any(isinstance(x, bool) or not isinstance(x, int | np.integer) or x < 2 for x in cs):
            raise PlanningError(f"grid: cells_per_joint must be integers >= 2, got {c!r}")
        for k in ("max_dof", "max_cells", "max_searches"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise PlanningError(f"grid: {k} must be a positive integer, got {v!r}")

    @staticmethod
    def from_params(params: dict[str, Any]) -> GridOptions:
        """Options from planner parameters (numbers or the strings the CLI passes)."""
        unknown = [k for k in params if k not in PARAMS]
        if unknown:
            close = difflib.get_close_matches(unknown[0], PARAMS, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise PlanningError(f"grid planner: unknown parameter {unknown[0]!r}.{hint} Parameters: {', '.join(PARAMS)}")

        def ints(k: str, v: Any) -> tuple[int, ...]:
            items = v if isinstance(v, list | tuple) else str(v).replace(",", " ").split()
            try:
                out = tuple(int(str(x).strip()) for x in items)
            except ValueError:
                raise PlanningError(f"grid planner: {k} must be an integer or a comma-separated list, got {v!r}") from None
            if not out:
                raise PlanningError(f"grid planner: {k} is empty")
            return out

        kw: dict[str, Any] = {}
        v = params.get("cells_per_joint", "auto")
        if not (isinstance(v, str) and v.strip().lower() in ("auto", "")):
            t = ints("cells_per_joint", v)
            kw["cells_per_joint"] = t[0] if len(t) == 1 else t
        for k in ("max_dof", "max_cells", "max_searches"):
            if k in params:
                t = ints(k, params[k])
                if len(t) != 1:
                    raise PlanningError(f"grid planner: {k} takes one integer, got {params[k]!r}")
                kw[k] = t[0]
        j = params.get("joints", "all")
        if isinstance(j, list | tuple):
            kw["joints"] = tuple(str(x) for x in j)
        elif str(j).strip().lower() not in ("all", ""):
            kw["joints"] = tuple(x.strip() for x in str(j).split(",") if x.strip())
        return GridOptions(**kw)


# --------------------------------------------------------------------------------- the grid


@dataclass
class CSpaceGrid:
    """Occupancy of a discretised C-space slice.

    ``free[i, j(, k)]`` is True when the centre of that cell is collision-free. Grid
    coordinates are the joints ``joint_names`` (indices ``joint_indices`` into the robot's
    group); every other group joint is at ``q_base``.
    """

    robot: Robot
    joint_indices: np.ndarray  # (d,) into robot.joint_names
    joint_names: list[str]
    q_base: np.ndarray  # (robot.dof,)
    lower: np.ndarray  # (d,) centre of cell 0 minus half a cell (continuous: -pi, centre of cell 0)
    step: np.ndarray  # (d,) cell size [rad or m]
    wrap: np.ndarray  # (d,) bool: the axis wraps at +-pi
    free: np.ndarray  # bool, shape = cells per joint
    build_time_s: float = 0.0
    n_checked: int = 0

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(int(s) for s in self.free.shape)

    @property
    def dim(self) -> int:
        return len(self.joint_names)

    @property
    def n_cells(self) -> int:
        return int(self.free.size)

    def axis_values(self, i: int) -> np.ndarray:
        """Cell centres along grid axis ``i``."""
        n = self.shape[i]
        off = 0.0 if self.wrap[i] else 0.5
        return self.lower[i] + (np.arange(n) + off) * self.step[i]

    def centres(self, cells: np.ndarray | Sequence[int] | int) -> np.ndarray:
        """(m, d) grid coordinates of flat cell indices."""
        idx = np.stack(np.unravel_index(np.asarray(cells, dtype=np.int64).reshape(-1), self.shape), axis=1)
        off = np.where(self.wrap, 0.0, 0.5)
        return self.lower + (idx + off) * self.step

    def to_full(self, Q_sub: np.ndarray) -> np.ndarray:
        """(m, d) grid coordinates → (m, robot.dof) group configurations."""
        Q_sub = np.atleast_2d(Q_sub)
        Q = np.repeat(self.q_base[None, :], len(Q_sub), axis=0)
        Q[:, self.joint_indices] = Q_sub
        return Q

    def project(self, Q: np.ndarray) -> np.ndarray:
        """Group configurations → grid coordinates (the grid joints' values)."""
        return np.atleast_2d(Q)[:, self.joint_indices]

    def sub_distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """b - a in grid coordinates, the short way round wrapping axes."""
        d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        return np.where(self.wrap, (d + math.pi) % (2 * math.pi) - math.pi, d)

    def wrap_sub(self, Q_sub: np.ndarray) -> np.ndarray:
        return np.where(self.wrap, (Q_sub + math.pi) % (2 * math.pi) - math.pi, Q_sub)

    def nearest_cells(self, q_sub: np.ndarray, k: int | None = None) -> np.ndarray:
        """Flat indices of the 3^d cells around ``q_sub``, nearest centre first."""
        q_sub = np.asarray(q_sub, dtype=float)
        shape = np.array(self.shape)
        off = np.where(self.wrap, 0.0, 0.5)
        base = np.rint((q_sub - self.lower) / self.step - off).astype(np.int64)
        cand = []
        for o in itertools.product((-1, 0, 1), repeat=self.dim):
            c = base + np.array(o)
            c = np.where(self.wrap, c % shape, c)
            if np.any(c < 0) or np.any(c >= shape):
                continue
            cand.append(c)
        cells = np.unique(np.ravel_multi_index(np.array(cand).T, self.shape))
        d = np.linalg.norm(self.sub_distance(self.centres(cells), q_sub[None, :]), axis=1)
        order = np.argsort(d, kind="stable")
        return cells[order][: k or None]


def choose_joints(robot: Robot, joints: Sequence[str] | None) -> np.ndarray:
    """Group indices of ``joints`` (None: every group joint), with a clear error for bad names."""
    if joints is None:
        return np.arange(robot.dof)
    out = []
    for j in joints:
        if j not in robot.joint_names:
            close = difflib.get_close_matches(j, robot.joint_names, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            what = " (it is held fixed by the robot config)" if j in robot.fixed_joint_names else ""
            raise PlanningError(f"grid: {j!r} is not a planning-group joint of {robot.name!r}{what}.{hint} "
                                f"Group joints: {', '.join(robot.joint_names)}")
        out.append(robot.joint_names.index(j))
    if len(set(out)) != len(out):
        raise PlanningError(f"grid: joints repeated in {list(joints)}")
    return np.array(out, dtype=np.int64)


def _too_many_joints(robot: Robot, d: int, max_dof: int, picked: bool) -> PlanningError:
    """The error for a grid of more than ``max_dof`` joints, saying what to do instead."""
    what = f"{d} joints were chosen" if picked else f"robot {robot.name!r} has {d} ({', '.join(robot.joint_names)})"
    how = "" if picked else (", or choose 2-3 joints with the parameter joints=NAME,NAME "
                             "(the others stay at the start values)")
    return PlanningError(
        f"grid search plans at most max_dof={max_dof} joints; {what}. A grid of 48 cells per joint would have "
        f"{48 ** d:.3g} cells: use a sampling planner (RRTConnect, BITstar, PRM, ...){how}."
    )


def build_grid(
    robot: Robot,
    checker: CollisionChecker,
    *,
    joints: Sequence[str] | None = None,
    q_base: np.ndarray | None = None,
    cells_per_joint: int | Sequence[int] | None = None,
    max_dof: int = MAX_DOF,
    max_cells: int = MAX_CELLS,
    time_limit: float = math.inf,
) -> CSpaceGrid:
    """Occupancy grid of ``joints`` (others at ``q_base``, default the robot's home), checked
    with ``checker.is_valid_batch`` over all cell centres. Raises PlanningError for bad input
    (unknown joint, more than ``max_dof`` joints, more than ``max_cells`` cells)."""
    t0 = time.perf_counter()
    idx = choose_joints(robot, joints)
    d = len(idx)
    if d > max_dof:
        raise _too_many_joints(robot, d, max_dof, joints is not None)
    if cells_per_joint is None:
        cells = (DEFAULT_CELLS.get(d, 32),) * d
    elif isinstance(cells_per_joint, int | np.integer):
        cells = (int(cells_per_joint),) * d
    else:
        cells = tuple(int(c) for c in cells_per_joint)
        if len(cells) != d:
            raise PlanningError(f"grid: cells_per_joint has {len(cells)} values for {d} joints")
    if any(c < 2 for c in cells):
        raise PlanningError(f"grid: cells_per_joint must be >= 2, got {cells}")
    n = math.prod(cells)
    if n > max_cells:
        raise PlanningError(f"grid: {' x '.join(map(str, cells))} = {n:,} cells exceeds max_cells={max_cells:,}; "
                            "use fewer cells per joint")
    q_base = robot.home if q_base is None else np.asarray(q_base, dtype=float).copy()
    wrap = robot.continuous[idx].copy()
    lo = np.where(wrap, -math.pi, robot.lower[idx])
    hi = np.where(wrap, math.pi, robot.upper[idx])
    step = (hi - lo) / np.array(cells, dtype=float)
    grid = CSpaceGrid(robot, idx, [robot.joint_names[i] for i in idx], q_base, lo, step, wrap,
                      np.zeros(cells, dtype=bool))
    flat = grid.free.reshape(-1)
    for s in range(0, n, _BATCH):
        if time.perf_counter() - t0 > time_limit:
            raise _Timeout(f"building the {' x '.join(map(str, cells))} grid took longer than the time limit "
                           f"({time_limit:g} s; {s:,} of {n:,} cells checked)")
        cells_idx = np.arange(s, min(n, s + _BATCH))
        flat[cells_idx] = checker.is_valid_batch(grid.to_full(grid.centres(cells_idx)))
        grid.n_checked += len(cells_idx)
    grid.build_time_s = time.perf_counter() - t0
    return grid


# --------------------------------------------------------------------------------- neighbourhood


@cache
def _offsets(d: int) -> np.ndarray:
    """The 3^d - 1 neighbour offsets (8 in 2D, 26 in 3D), opposite pairs at k and K-1-k."""
    offs = [o for o in itertools.product((-1, 0, 1), repeat=d) if any(o)]
    out = np.array(offs, dtype=np.int64)
    out.setflags(write=False)
    return out


def _offset_costs(grid: CSpaceGrid) -> np.ndarray:
    return np.linalg.norm(_offsets(grid.dim) * grid.step, axis=1)


def heuristic(grid: CSpaceGrid, cells: np.ndarray | Sequence[int], goal_cells: np.ndarray | Sequence[int],
              goal_extra: np.ndarray | Sequence[float] | None = None) -> np.ndarray:
    """A*'s heuristic at ``cells``: min over goal cells of the Euclidean distance between cell
    centres [rad] (the short way round wrapping axes), plus each goal's ``goal_extra`` cost."""
    a = np.stack(np.unravel_index(np.asarray(cells, dtype=np.int64).reshape(-1), grid.shape), axis=1)
    b = np.stack(np.unravel_index(np.asarray(goal_cells, dtype=np.int64).reshape(-1), grid.shape), axis=1)
    shape = np.array(grid.shape)
    dc = np.abs(a[:, None, :] - b[None, :, :])
    dc = np.where(grid.wrap, np.minimum(dc, shape - dc), dc)
    dist = np.linalg.norm(dc * grid.step, axis=2)
    if goal_extra is not None:
        dist = dist + np.asarray(goal_extra, dtype=float)[None, :]
    return dist.min(axis=1)


# --------------------------------------------------------------------------------- search kernel


def _search_kernel(free, shape, wrap, step, offsets, ocost, blocked, start, goal_cells, goal_extra, use_h):  # noqa: ANN001, ANN202, C901, PLR0912, PLR0915
    """A* (use_h) or Dijkstra from ``start`` to the cheapest of ``goal_cells`` (+ goal_extra).

    Plain loops over arrays so that numba can compile it (it also runs, slowly, as Python).
    ``blocked[u]`` bit k: the edge from u along offset k is known to collide. An empty goal
    set runs Dijkstra to exhaustion (costs to every reachable cell). Returns (parent, g,
    closed, best goal cell or -1, best total cost, expanded cells).
    """
    n = free.shape[0]
    d = shape.shape[0]
    K = offsets.shape[0]
    G = goal_cells.shape[0]
    inf = np.inf
    stride = np.ones(d, dtype=np.int64)
    for i in range(d - 2, -1, -1):
        stride[i] = stride[i + 1] * shape[i + 1]
    gc = np.zeros((G, d), dtype=np.int64)
    for j in range(G):
        rem = goal_cells[j]
        for i in range(d):
            gc[j, i] = rem // stride[i]
            rem -= gc[j, i] * stride[i]
    goal_of = np.full(n, -1, dtype=np.int64)
    for j in range(G):
        c = goal_cells[j]
        if goal_of[c] < 0 or goal_extra[j] < goal_extra[goal_of[c]]:
            goal_of[c] = j
    g = np.full(n, inf)
    f = np.full(n, inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.uint8)
    heap = np.empty(n, dtype=np.int64)
    pos = np.full(n, -1, dtype=np.int64)
    cu = np.zeros(d, dtype=np.int64)
    cv = np.zeros(d, dtype=np.int64)

    def_h = 0.0
    g[start] = 0.0
    if use_h and G > 0:
        best = inf
        for j in range(G):
            s2 = 0.0
            rem = start
            for i in range(d):
                c = rem // stride[i]
                rem -= c * stride[i]
                dc = abs(c - gc[j, i])
                if wrap[i] and shape[i] - dc < dc:
                    dc = shape[i] - dc
                s2 += (dc * step[i]) ** 2
            hj = math.sqrt(s2) + goal_extra[j]
            if hj < best:
                best = hj
        def_h = best
    f[start] = def_h
    heap[0] = start
    pos[start] = 0
    size = 1
    best_total = inf
    best_goal = -1
    expanded = 0
    while size > 0:
        u = heap[0]
        if f[u] >= best_total:
            break
        # pop the root
        size -= 1
        pos[u] = -1
        if size > 0:
            x = heap[size]
            i0 = 0
            while True:
                l = 2 * i0 + 1  # noqa: E741
                if l >= size:
                    break
                c = l
                r = l + 1
                if r < size and (f[heap[r]] < f[heap[l]] or (f[heap[r]] == f[heap[l]] and g[heap[r]] > g[heap[l]])):
                    c = r
                y = heap[c]
                if f[y] < f[x] or (f[y] == f[x] and g[y] > g[x]):
                    heap[i0] = y
                    pos[y] = i0
                    i0 = c
                else:
                    break
            heap[i0] = x
            pos[x] = i0
        closed[u] = 1
        expanded += 1
        j = goal_of[u]
        if j >= 0 and g[u] + goal_extra[j] < best_total:
            best_total = g[u] + goal_extra[j]
            best_goal = u
        rem = u
        for i in range(d):
            cu[i] = rem // stride[i]
            rem -= cu[i] * stride[i]
        bu = blocked[u]
        for k in range(K):
            if (bu >> k) & 1:
                continue
            v = 0
            ok = True
            for i in range(d):
                c = cu[i] + offsets[k, i]
                if c < 0 or c >= shape[i]:
                    if wrap[i]:
                        c = c % shape[i]
                    else:
                        ok = False
                        break
                cv[i] = c
                v += c * stride[i]
            if not ok or not free[v] or closed[v]:
                continue
            ng = g[u] + ocost[k]
            if ng >= g[v]:
                continue
            g[v] = ng
            parent[v] = u
            hv = 0.0
            if use_h and G > 0:
                hv = inf
                for jj in range(G):
                    s2 = 0.0
                    for i in range(d):
                        dc = abs(cv[i] - gc[jj, i])
                        if wrap[i] and shape[i] - dc < dc:
                            dc = shape[i] - dc
                        s2 += (dc * step[i]) ** 2
                    hj = math.sqrt(s2) + goal_extra[jj]
                    if hj < hv:
                        hv = hj
            f[v] = ng + hv
            # insert or decrease key: sift up
            i0 = pos[v]
            if i0 < 0:
                i0 = size
                size += 1
            while i0 > 0:
                p = (i0 - 1) // 2
                y = heap[p]
                if f[v] < f[y] or (f[v] == f[y] and g[v] > g[y]):
                    heap[i0] = y
                    pos[y] = i0
                    i0 = p
                else:
                    break
            heap[i0] = v
            pos[v] = i0
    return parent, g, closed, best_goal, best_total, expanded


@cache
def _kernel() -> Callable[..., Any]:
    """The compiled search kernel (numba, cached on disk), or the Python one without numba."""
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is a dependency of the fast checker
        return _search_kernel
    return njit(cache=True, nogil=True)(_search_kernel)


def _run_kernel(grid: CSpaceGrid, blocked: np.ndarray, start: int, goal_cells: np.ndarray,
                goal_extra: np.ndarray, use_h: bool) -> tuple[Any, ...]:
    offs = _offsets(grid.dim)
    return _kernel()(
        np.ascontiguousarray(grid.free.reshape(-1)), np.array(grid.shape, dtype=np.int64),
        np.ascontiguousarray(grid.wrap, dtype=np.bool_), np.ascontiguousarray(grid.step, dtype=float),
        np.ascontiguousarray(offs), _offset_costs(grid), blocked, int(start),
        np.ascontiguousarray(goal_cells, dtype=np.int64), np.ascontiguousarray(goal_extra, dtype=float), bool(use_h),
    )


def cell_costs(grid: CSpaceGrid, source: int) -> np.ndarray:
    """Cost of the cheapest grid path [rad] from ``source`` to every cell over free cells (inf
    where unreachable), by exhaustive Dijkstra on occupancy (edges not checked): the ground
    truth the heuristic is compared with."""
    blocked = np.zeros(grid.n_cells, dtype=np.uint32)
    _p, g, *_ = _run_kernel(grid, blocked, source, np.zeros(0, np.int64), np.zeros(0), False)
    return g.reshape(grid.shape)


# --------------------------------------------------------------------------------- search


@dataclass
class GridSearchResult:
    """What :func:`grid_search` found. ``status``: solved, approximate (no path in the grid),
    or timeout. ``path`` (group configurations, start and goal included) only when solved."""

    status: Status
    message: str = ""
    path: np.ndarray | None = None
    cells: list[int] = field(default_factory=list)  # grid path, flat cell indices
    cost: float = math.nan  # [rad] length of the path, start and goal segments included
    goal_index: int = -1  # which of q_goals was reached
    expanded: int = 0  # cells expanded, over all searches
    searches: int = 0
    edges_checked: int = 0
    edges_rejected: int = 0
    states_checked: int = 0  # interior edge states + connection segments
    closest: float = math.nan  # [rad] closest reachable cell centre to a goal (when no path)
    search_time_s: float = 0.0


def _interior(grid: CSpaceGrid, a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray:
    """Grid-coordinate states strictly between a and b, <= resolution apart (may be empty)."""
    dlt = grid.sub_distance(a, b)
    m = max(1, math.ceil(float(np.linalg.norm(dlt)) / resolution - 1e-9))
    t = (np.arange(1, m) / m)[:, None]
    return grid.wrap_sub(a + t * dlt)


def _connect(grid: CSpaceGrid, checker: CollisionChecker, q: np.ndarray, resolution: float) -> tuple[int, float, int]:
    """Nearest free cell joined to ``q`` by a valid segment: (cell or -1, segment cost, states checked)."""
    q_sub = grid.project(q)[0]
    free = grid.free.reshape(-1)
    n = 0
    for c in grid.nearest_cells(q_sub):
        if not free[c]:
            continue
        ctr = grid.centres(c)[0]
        pts = _interior(grid, q_sub, ctr, resolution)
        n += len(pts)
        if len(pts) == 0 or checker.is_valid_batch(grid.to_full(pts)).all():
            return int(c), float(np.linalg.norm(grid.sub_distance(q_sub, ctr))), n
    return -1, math.inf, n


def _fmt_shape(grid: CSpaceGrid) -> str:
    return (" x ".join(map(str, grid.shape)) + " cells of "
            + " x ".join(f"{s:.3g}" for s in grid.step) + " rad")


def grid_search(
    grid: CSpaceGrid,
    checker: CollisionChecker,
    q_start: np.ndarray,
    q_goals: Sequence[np.ndarray],
    *,
    algorithm: str = "astar",
    resolution: float = 0.01,
    time_limit: float = math.inf,
    max_searches: int = 1000,
) -> GridSearchResult:
    """Cheapest grid path from ``q_start`` to the nearest-cost member of ``q_goals``.

    ``q_start``/``q_goals`` are group configurations; their non-grid joints must equal the
    grid's ``q_base`` (the caller checks). Edges of each candidate path are checked at
    ``resolution`` with ``checker``; see the module docstring.
    """
    if algorithm not in ALGORITHMS:
        raise PlanningError(f"grid: algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    t0 = time.perf_counter()
    res = GridSearchResult(status=Status.NO_PATH)  # until found: every exit below is exhaustive
    shape = grid.shape
    s_cell, s_cost, n = _connect(grid, checker, q_start, resolution)
    res.states_checked += n
    if s_cell < 0:
        res.message = (f"no path in the C-space grid at this resolution ({_fmt_shape(grid)}): the start joins none "
                       "of its nearest free cells by a collision-free segment; try more cells_per_joint")
        res.closest = float(min(np.linalg.norm(grid.sub_distance(grid.project(q_start)[0], grid.project(g)[0]))
                                for g in q_goals))
        return res
    goal_cells, goal_extra, goal_ids = [], [], []
    for gi, qg in enumerate(q_goals):
        c, cost, n = _connect(grid, checker, qg, resolution)
        res.states_checked += n
        if c >= 0:
            goal_cells.append(c)
            goal_extra.append(cost)
            goal_ids.append(gi)
    if not goal_cells:
        res.message = (f"no path in the C-space grid at this resolution ({_fmt_shape(grid)}): the goal joins none "
                       "of its nearest free cells by a collision-free segment; try more cells_per_joint")
        return res
    gcells = np.array(goal_cells, dtype=np.int64)
    gextra = np.array(goal_extra)
    blocked = np.zeros(grid.n_cells, dtype=np.uint32)
    checked = np.zeros(grid.n_cells, dtype=np.uint32)  # edges known to be valid
    offs = _offsets(grid.dim)
    K = len(offs)
    ocost = _offset_costs(grid)
    needs_check = np.array([math.ceil(c / resolution - 1e-9) > 1 for c in ocost])
    q_start_sub = grid.project(q_start)[0]
    while True:
        if time.perf_counter() - t0 > time_limit:
            res.status = Status.TIMEOUT
            res.message = (f"grid search: time limit {time_limit:g} s reached after {res.searches} searches "
                           f"({res.edges_rejected} colliding edges removed)")
            break
        if res.searches >= max_searches:
            res.status = Status.TIMEOUT
            res.message = (f"grid search: gave up after max_searches={max_searches} rounds of lazy edge checks "
                           f"({res.edges_rejected} colliding edges removed); raise max_searches or use more cells")
            break
        parent, g, closed, goal, total, nexp = _run_kernel(grid, blocked, s_cell, gcells, gextra, algorithm == "astar")
        res.searches += 1
        res.expanded += int(nexp)
        if goal < 0:
            reach = np.flatnonzero(closed)
            res.closest = float(heuristic(grid, reach, gcells).min()) if len(reach) else math.nan
            res.message = (
                f"no path in the C-space grid at this resolution ({_fmt_shape(grid)}): all {len(reach):,} free cells "
                f"reachable from the start were expanded; the closest is {res.closest:.3g} rad from the goal cell. "
                "A finer grid (cells_per_joint) may pass a gap narrower than a cell; a sampling planner has no grid"
            )
            break
        cells = [int(goal)]
        while cells[-1] != s_cell:
            cells.append(int(parent[cells[-1]]))
        cells.reverse()
        # edges of the path that still need checking
        pending: list[tuple[int, int, int, int]] = []  # (u, k, v, first state row)
        pts: list[np.ndarray] = []
        row = 0
        for u, v in zip(cells[:-1], cells[1:], strict=True):
            cu = np.array(np.unravel_index(u, shape))
            cv = np.array(np.unravel_index(v, shape))
            o = cv - cu
            o = np.where(grid.wrap & (o > 1), o - np.array(shape), o)
            o = np.where(grid.wrap & (o < -1), o + np.array(shape), o)
            k = int(np.flatnonzero((offs == o).all(axis=1))[0])
            if not needs_check[k] or (checked[u] >> k) & 1:
                continue
            p = _interior(grid, grid.centres(u)[0], grid.centres(v)[0], resolution)
            pending.append((u, k, v, row))
            pts.append(p)
            row += len(p)
        bad = 0
        if pending:
            ok = checker.is_valid_batch(grid.to_full(np.vstack(pts)))
            res.states_checked += len(ok)
            res.edges_checked += len(pending)
            for (u, k, v, r0), p in zip(pending, pts, strict=True):
                bit_uv, bit_vu = np.uint32(1 << k), np.uint32(1 << (K - 1 - k))
                if ok[r0:r0 + len(p)].all():
                    checked[u] |= bit_uv
                    checked[v] |= bit_vu
                else:
                    blocked[u] |= bit_uv
                    blocked[v] |= bit_vu
                    bad += 1
        res.edges_rejected += bad
        if bad:
            continue
        gi = int(np.flatnonzero(gcells == goal)[np.argmin(gextra[gcells == goal])])
        res.goal_index = goal_ids[gi]
        q_goal = np.asarray(q_goals[res.goal_index], dtype=float)
        sub = grid.centres(np.array(cells))
        # drop cells inside straight runs (same step as the next one): the same polyline
        if len(cells) > 2:
            steps = np.array([grid.sub_distance(a, b) for a, b in zip(sub[:-1], sub[1:], strict=True)])
            keep = np.ones(len(cells), dtype=bool)
            keep[1:-1] = ~np.all(np.isclose(steps[:-1], steps[1:], atol=1e-12), axis=1)
            sub = sub[keep]
        mid = grid.to_full(sub)
        parts = [np.asarray(q_start, dtype=float)[None, :]]
        if np.linalg.norm(grid.sub_distance(q_start_sub, sub[0])) > 1e-12:
            parts.append(mid[:1])
        parts.append(mid[1:])
        path = np.vstack(parts)
        if np.linalg.norm(grid.sub_distance(path[-1, grid.joint_indices], grid.project(q_goal)[0])) > 1e-12:
            path = np.vstack([path, q_goal[None, :]])
        else:
            path[-1] = q_goal
        res.path = path
        res.cells = cells
        res.cost = float(s_cost + total)
        res.status = Status.SOLVED
        res.message = ""
        break
    res.search_time_s = time.perf_counter() - t0
    return res


# --------------------------------------------------------------------------------- the planner


def plan_grid(problem: PlanningProblem, algorithm: str = "astar") -> PlannerOutput:
    """The registered GridAstar / GridDijkstra planners.

    Parameters (``settings.params``): ``cells_per_joint`` (auto: 128 for 2 joints, 48 for 3;
    or ``N`` or ``N,M[,L]``), ``joints`` (comma-separated group joints to search; default all,
    the others are held at the start values and must equal in the goal), ``max_dof`` (3),
    ``max_cells``, ``max_searches``. More joints than ``max_dof`` raise a PlanningError.
    """
    from .registry import get_planner_spec

    t0 = time.perf_counter()
    s = problem.settings
    spec = get_planner_spec(s.name)
    opts = GridOptions.from_params({**spec.defaults, **s.params})
    robot = problem.robot
    checker = problem.planner_checker
    idx = choose_joints(robot, opts.joints)
    if len(idx) > opts.max_dof:
        raise _too_many_joints(robot, len(idx), opts.max_dof, opts.joints is not None)
    used = {"cells_per_joint": "auto" if opts.cells_per_joint is None else str(opts.cells_per_joint),
            "joints": ",".join(robot.joint_names[i] for i in idx), "max_dof": str(opts.max_dof)}
    # the non-grid joints stay at the start values: goals must agree on them
    others = np.setdiff1d(np.arange(robot.dof), idx)
    goals = [q for q in problem.q_goals if len(others) == 0 or
             np.abs(robot.distance(problem.q_start, q)[others]).max() <= 1e-9]
    if not goals:
        j = int(others[np.argmax(np.abs(robot.distance(problem.q_start, problem.q_goals[0])[others]))])
        return PlannerOutput(status=Status.INVALID_GOAL, params=used, message=(
            f"{spec.name} searches joints {used['joints']} with the others held at the start values, but the goal "
            f"moves {robot.joint_names[j]} ({problem.q_start[j]:.4f} -> {problem.q_goals[0][j]:.4f}); include it in "
            "joints or use a sampling planner"))
    try:
        grid = build_grid(robot, checker, joints=[robot.joint_names[i] for i in idx], q_base=problem.q_start,
                          cells_per_joint=opts.cells_per_joint, max_dof=opts.max_dof, max_cells=opts.max_cells,
                          time_limit=s.time_limit)
    except _Timeout as exc:
        return PlannerOutput(status=Status.TIMEOUT, message=f"{spec.name}: {exc}", params=used)
    used["cells_per_joint"] = ",".join(map(str, grid.shape))  # what "auto" became
    left = max(1e-3, s.time_limit - (time.perf_counter() - t0))
    r = grid_search(grid, checker, problem.q_start, goals, algorithm=algorithm, resolution=s.resolution,
                    time_limit=left, max_searches=opts.max_searches)
    extra: dict[str, Any] = {
        "grid_shape": list(grid.shape),
        "grid_cells": grid.n_cells,
        "grid_free_fraction": round(float(grid.free.mean()), 4),
        "grid_cell_size": [round(float(x), 5) for x in grid.step],
        "grid_build_s": round(grid.build_time_s, 4),
        "search_s": round(r.search_time_s, 4),
        "expanded": r.expanded,
        "searches": r.searches,
        "edges_checked": r.edges_checked,
        "edges_rejected": r.edges_rejected,
    }
    if r.status is Status.SOLVED:
        extra["grid_cost"] = round(r.cost, 6)
        return PlannerOutput(status=Status.SOLVED, path=r.path, params=used, vertices=r.expanded, extra=extra)
    return PlannerOutput(status=r.status, message=f"{spec.name}: {r.message}", params=used, vertices=r.expanded,
                         extra=extra)
