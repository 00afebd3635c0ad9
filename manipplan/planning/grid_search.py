"""A* / Dijkstra over a :class:`~manipplan.planning.grid.CSpaceGrid` (compiled kernel), with the
edges checked lazily at the planner's resolution and the start/goal connected to their cells.
See :mod:`manipplan.planning.grid` for the method and the planner."""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from .grid_kernel import _kernel
from .problem import Status

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ..collision.base import CollisionChecker
    from .grid import CSpaceGrid

ALGORITHMS = ("astar", "dijkstra")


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
# (the compiled kernel itself: grid_kernel.py)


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
    """What :func:`grid_search` found. ``status``: solved, no_path (no path in the grid),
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


def _connect_ends(grid: CSpaceGrid, checker: CollisionChecker, q_start: np.ndarray, q_goals: Sequence[np.ndarray],
                  resolution: float, res: GridSearchResult) -> tuple | None:
    """Join the start and each goal to a free cell: (start cell, its segment cost, goal cells,
    their segment costs, the goal index of each), or None with ``res.message`` saying which end
    joins no cell."""
    s_cell, s_cost, n = _connect(grid, checker, q_start, resolution)
    res.states_checked += n
    if s_cell < 0:
        res.message = (f"no path in the C-space grid at this resolution ({_fmt_shape(grid)}): the start joins none "
                       "of its nearest free cells by a collision-free segment; try more cells_per_joint")
        res.closest = float(min(np.linalg.norm(grid.sub_distance(grid.project(q_start)[0], grid.project(g)[0]))
                                for g in q_goals))
        return None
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
        return None
    return s_cell, s_cost, np.array(goal_cells, dtype=np.int64), np.array(goal_extra), goal_ids


def _search_rounds(grid: CSpaceGrid, checker: CollisionChecker, q_start: np.ndarray, q_goals: Sequence[np.ndarray],
                   ends: tuple, res: GridSearchResult, *, astar: bool, resolution: float, time_limit: float,
                   max_searches: int, t0: float) -> None:
    """Search, check the found path's edges lazily, remove the colliding ones, search again, until
    a path's edges are all free (SOLVED), no path is left (NO_PATH) or a budget runs out
    (TIMEOUT); the outcome goes into ``res``."""
    s_cell, s_cost, gcells, gextra, goal_ids = ends
    edges = _EdgeState(grid, resolution)
    while True:
        if time.perf_counter() - t0 > time_limit:
            res.status = Status.TIMEOUT
            res.message = (f"grid search: time limit {time_limit:g} s reached after {res.searches} searches "
                           f"({res.edges_rejected} colliding edges removed)")
            return
        if res.searches >= max_searches:
            res.status = Status.TIMEOUT
            res.message = (f"grid search: gave up after max_searches={max_searches} rounds of lazy edge checks "
                           f"({res.edges_rejected} colliding edges removed); raise max_searches or use more cells")
            return
        parent, _g, closed, goal, total, nexp = _run_kernel(grid, edges.blocked, s_cell, gcells, gextra, astar)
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
            return
        cells = [int(goal)]
        while cells[-1] != s_cell:
            cells.append(int(parent[cells[-1]]))
        cells.reverse()
        if _check_edges(grid, checker, cells, edges, resolution, res):  # colliding edges were removed
            continue
        gi = int(np.flatnonzero(gcells == goal)[np.argmin(gextra[gcells == goal])])
        res.goal_index = goal_ids[gi]
        res.path = _grid_path(grid, cells, q_start, np.asarray(q_goals[res.goal_index], dtype=float))
        res.cells = cells
        res.cost = float(s_cost + total)
        res.status = Status.SOLVED
        res.message = ""
        return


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
    ends = _connect_ends(grid, checker, q_start, q_goals, resolution, res)
    if ends is None:
        return res
    _search_rounds(grid, checker, q_start, q_goals, ends, res, astar=algorithm == "astar", resolution=resolution,
                   time_limit=time_limit, max_searches=max_searches, t0=t0)
    res.search_time_s = time.perf_counter() - t0
    return res


class _EdgeState:
    """Per-cell bit sets of the lazy edge checks: ``blocked`` (found colliding: the search skips
    them) and ``checked`` (found free), one bit per neighbour offset."""

    def __init__(self, grid: CSpaceGrid, resolution: float) -> None:
        self.blocked = np.zeros(grid.n_cells, dtype=np.uint32)
        self.checked = np.zeros(grid.n_cells, dtype=np.uint32)
        self.offs = _offsets(grid.dim)
        self.needs_check = np.array([math.ceil(c / resolution - 1e-9) > 1 for c in _offset_costs(grid)])


def _check_edges(grid: CSpaceGrid, checker: CollisionChecker, cells: list[int], edges: _EdgeState,
                 resolution: float, res: GridSearchResult) -> int:
    """Check the not yet checked edges along the grid path ``cells`` in one batch; mark them
    free or blocked (both directions). Returns the number of colliding edges."""
    shape = np.array(grid.shape)
    K = len(edges.offs)
    pending: list[tuple[int, int, int, int]] = []  # (u, k, v, first state row)
    pts: list[np.ndarray] = []
    row = 0
    for u, v in zip(cells[:-1], cells[1:], strict=True):
        o = np.array(np.unravel_index(v, grid.shape)) - np.array(np.unravel_index(u, grid.shape))
        o = np.where(grid.wrap & (o > 1), o - shape, o)
        o = np.where(grid.wrap & (o < -1), o + shape, o)
        k = int(np.flatnonzero((edges.offs == o).all(axis=1))[0])
        if not edges.needs_check[k] or (edges.checked[u] >> k) & 1:
            continue
        p = _interior(grid, grid.centres(u)[0], grid.centres(v)[0], resolution)
        pending.append((u, k, v, row))
        pts.append(p)
        row += len(p)
    if not pending:
        return 0
    ok = checker.is_valid_batch(grid.to_full(np.vstack(pts)))
    res.states_checked += len(ok)
    res.edges_checked += len(pending)
    bad = 0
    for (u, k, v, r0), p in zip(pending, pts, strict=True):
        bit_uv, bit_vu = np.uint32(1 << k), np.uint32(1 << (K - 1 - k))
        target = edges.checked if ok[r0:r0 + len(p)].all() else edges.blocked
        target[u] |= bit_uv
        target[v] |= bit_vu
        bad += target is edges.blocked
    res.edges_rejected += bad
    return bad


def _grid_path(grid: CSpaceGrid, cells: list[int], q_start: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    """The configuration path of a grid path: start, the cell centres (cells inside straight runs
    dropped: the same polyline), goal."""
    sub = grid.centres(np.array(cells))
    if len(cells) > 2:
        steps = np.array([grid.sub_distance(a, b) for a, b in zip(sub[:-1], sub[1:], strict=True)])
        keep = np.ones(len(cells), dtype=bool)
        keep[1:-1] = ~np.all(np.isclose(steps[:-1], steps[1:], atol=1e-12), axis=1)
        sub = sub[keep]
    mid = grid.to_full(sub)
    parts = [np.asarray(q_start, dtype=float)[None, :]]
    if np.linalg.norm(grid.sub_distance(grid.project(q_start)[0], sub[0])) > 1e-12:
        parts.append(mid[:1])
    parts.append(mid[1:])
    path = np.vstack(parts)
    if np.linalg.norm(grid.sub_distance(path[-1, grid.joint_indices], grid.project(q_goal)[0])) > 1e-12:
        path = np.vstack([path, q_goal[None, :]])
    else:
        path[-1] = q_goal
    return path
