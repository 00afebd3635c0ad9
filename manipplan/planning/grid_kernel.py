"""The compiled search kernel of :mod:`manipplan.planning.grid_search`: A* / Dijkstra over the
flat cells of a C-space grid, and its helpers (strides, coordinates, goal tables, the heuristic,
neighbour generation, the heap order).

Plain loops over arrays so that numba can compile them (they also run, slowly, as Python):
:func:`_kernel` registers the helpers with numba and compiles the kernel (cached on disk)."""

from __future__ import annotations

import math
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Callable


def _strides(shape):  # noqa: ANN001, ANN202
    """Row-major strides of a grid of ``shape``: flat index = sum of coordinate * stride."""
    d = shape.shape[0]
    stride = np.ones(d, dtype=np.int64)
    for i in range(d - 2, -1, -1):
        stride[i] = stride[i + 1] * shape[i + 1]
    return stride


def _unravel(cell, stride, out):  # noqa: ANN001, ANN202
    """The grid coordinates of the flat index ``cell``, into ``out``."""
    rem = cell
    for i in range(stride.shape[0]):
        out[i] = rem // stride[i]
        rem -= out[i] * stride[i]


def _goal_tables(n, goal_cells, goal_extra, stride):  # noqa: ANN001, ANN202
    """The goal cells' coordinates (G, d), and for each of the n cells the goal entry with the
    smallest extra cost there (-1: no goal)."""
    G = goal_cells.shape[0]
    gc = np.zeros((G, stride.shape[0]), dtype=np.int64)
    for j in range(G):
        _unravel(goal_cells[j], stride, gc[j])
    goal_of = np.full(n, -1, dtype=np.int64)
    for j in range(G):
        c = goal_cells[j]
        if goal_of[c] < 0 or goal_extra[j] < goal_extra[goal_of[c]]:
            goal_of[c] = j
    return gc, goal_of


def _heuristic_at(cc, gc, goal_extra, shape, wrap, step):  # noqa: ANN001, ANN202
    """A*'s heuristic at the cell of coordinates ``cc``: min over the goals of the distance
    between cell centres (the short way round wrapping axes) plus the goal's extra cost."""
    best = np.inf
    for j in range(gc.shape[0]):
        s2 = 0.0
        for i in range(cc.shape[0]):
            dc = abs(cc[i] - gc[j, i])
            if wrap[i] and shape[i] - dc < dc:
                dc = shape[i] - dc
            s2 += (dc * step[i]) ** 2
        hj = math.sqrt(s2) + goal_extra[j]
        if hj < best:
            best = hj
    return best


def _neighbour(cu, offsets, k, shape, wrap, stride, cv):  # noqa: ANN001, ANN202, PLR0913
    """The flat index of the cell at ``cu + offsets[k]`` (wrapping axes wrap round), its
    coordinates into ``cv``; -1 when it is off the grid."""
    v = 0
    for i in range(cu.shape[0]):
        c = cu[i] + offsets[k, i]
        if c < 0 or c >= shape[i]:
            if wrap[i]:
                c = c % shape[i]
            else:
                return -1
        cv[i] = c
        v += c * stride[i]
    return v


def _before(fa, ga, fb, gb):  # noqa: ANN001, ANN202
    """The heap's order: a cell of keys (fa, ga) comes before one of (fb, gb): lower f, on a tie
    the larger g (scalars: a compiled call with array arguments pays their reference counts)."""
    return fa < fb or (fa == fb and ga > gb)


def _search_state(n, start, stride, gc, goal_extra, shape, wrap, step, use_h):  # noqa: ANN001, ANN202, PLR0913
    """The search's arrays for n cells (g, f, parent, closed, heap, pos) with ``start`` in the heap
    (g = 0, f = its heuristic when ``use_h``), and the coordinate scratch arrays cu, cv."""
    d = stride.shape[0]
    g = np.full(n, np.inf)
    f = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.uint8)
    heap = np.empty(n, dtype=np.int64)
    pos = np.full(n, -1, dtype=np.int64)
    cu = np.zeros(d, dtype=np.int64)
    cv = np.zeros(d, dtype=np.int64)
    g[start] = 0.0
    f[start] = 0.0
    if use_h:
        _unravel(start, stride, cu)
        f[start] = _heuristic_at(cu, gc, goal_extra, shape, wrap, step)
    heap[0] = start
    pos[start] = 0
    return g, f, parent, closed, heap, pos, cu, cv


def _search_kernel(free, shape, wrap, step, offsets, ocost, blocked, start, goal_cells, goal_extra, use_h):  # noqa: ANN001, ANN202, PLR0913
    """A* (use_h) or Dijkstra from ``start`` to the cheapest of ``goal_cells`` (+ goal_extra).

    ``blocked[u]`` bit k: the edge from u along offset k is known to collide. No goals: Dijkstra
    to exhaustion. Returns (parent, g, closed, best goal cell or -1, best total cost, expanded).
    The heap's pop and push are written out: as helpers, each cost 10-15 % (array refcounts)."""
    n = free.shape[0]
    use_h = use_h and goal_cells.shape[0] > 0
    stride = _strides(shape)
    gc, goal_of = _goal_tables(n, goal_cells, goal_extra, stride)
    g, f, parent, closed, heap, pos, cu, cv = _search_state(n, start, stride, gc, goal_extra, shape, wrap, step, use_h)
    size = 1
    best_total = np.inf
    best_goal = -1
    expanded = 0
    while size > 0:
        u = heap[0]
        if f[u] >= best_total:
            break
        size -= 1  # pop the root: the last leaf sifts down from the top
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
                if r < size and _before(f[heap[r]], g[heap[r]], f[heap[l]], g[heap[l]]):
                    c = r
                y = heap[c]
                if _before(f[y], g[y], f[x], g[x]):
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
        _unravel(u, stride, cu)
        bu = blocked[u]
        for k in range(offsets.shape[0]):
            if (bu >> k) & 1:  # this edge is known to collide
                continue
            v = _neighbour(cu, offsets, k, shape, wrap, stride, cv)
            if v < 0 or not free[v] or closed[v]:
                continue
            ng = g[u] + ocost[k]
            if ng >= g[v]:
                continue
            g[v] = ng
            parent[v] = u
            hv = 0.0
            if use_h:
                hv = _heuristic_at(cv, gc, goal_extra, shape, wrap, step)
            f[v] = ng + hv
            i0 = pos[v]  # insert v or move it up (its key decreased): sift up
            if i0 < 0:
                i0 = size
                size += 1
            while i0 > 0:
                p = (i0 - 1) // 2
                y = heap[p]
                if _before(f[v], g[v], f[y], g[y]):
                    heap[i0] = y
                    pos[y] = i0
                    i0 = p
                else:
                    break
            heap[i0] = v
            pos[v] = i0
    return parent, g, closed, best_goal, best_total, expanded


_HELPERS = (_strides, _unravel, _goal_tables, _heuristic_at, _neighbour, _before, _search_state)


@cache
def _kernel() -> Callable[..., Any]:
    """The compiled search kernel (numba, cached on disk), or the Python one without numba. The
    helpers stay Python functions, registered with numba so that the compiled kernel calls
    compiled copies of them."""
    try:
        from .._numba import njit

        jit = njit(cache=True, nogil=True)  # imports numba (after manipplan's cache set-up)
        from numba.extending import register_jitable
    except ImportError:  # pragma: no cover - numba is a dependency of the fast checker
        return _search_kernel
    for fn in _HELPERS:
        register_jitable(fn)
    return jit(_search_kernel)
