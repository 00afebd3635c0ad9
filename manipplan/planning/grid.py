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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._arrays import unique_sorted
from ..errors import PlanningError
from .grid_search import (  # the search over a built grid (also importable from here, as before)
    GridSearchResult,  # noqa: F401
    cell_costs,  # noqa: F401
    grid_search,
    heuristic,  # noqa: F401
)
from .problem import Status
from .protocol import PlannerOutput

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ..collision.base import CollisionChecker
    from ..robot import Robot
    from .problem import PlanningProblem

DEFAULT_CELLS: dict[int, int] = {1: 1024, 2: 128, 3: 48}  # cells per joint, by grid dimension
MAX_DOF = 3
MAX_CELLS = 1 << 22  # ~4.2 M cells: ~12 s of collision checks at ~3 us/state
_BATCH = 1 << 15  # states per is_valid_batch call while building (bounds memory, lets us check time)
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
        cells = unique_sorted(np.ravel_multi_index(np.array(cand).T, self.shape))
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
    r = grid_search(grid, checker, problem.q_start, goals, algorithm=algorithm, resolution=problem.dense_resolution,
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
