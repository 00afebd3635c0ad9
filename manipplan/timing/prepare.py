"""Input validation and path preparation: de-duplication, resampling, rest-to-rest pieces, grids."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from manipplan._arrays import unique_sorted
from manipplan.errors import TimingError
from manipplan.timing.limits import _vector
from manipplan.timing.options import TimingOptions, TorqueFn

_MAX_GRID_INTERVALS = 20000


def _validate_path(path: Any, n_expected: int | None = None) -> np.ndarray:
    try:
        p = np.array(path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TimingError(f"path must be an (N, n) array of joint positions: {exc}") from exc
    if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 1:
        raise TimingError(f"path must be an (N, n) array with N >= 1, got shape {p.shape}")
    if n_expected is not None and p.shape[1] != n_expected:
        raise TimingError(f"path has {p.shape[1]} columns but {n_expected} joints were given")
    bad = ~np.isfinite(p)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise TimingError(
            f"path waypoint {i} has a non-finite value ({p[i, j]!r}) at joint index {j}"
        )
    return p


def _dedupe(path: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Drop consecutive waypoints within ``tol`` of the previous kept one; keep the exact end.

    Returns the kept waypoints and their (float) indices in ``path``.
    """
    keep = [0]
    for i in range(1, len(path)):
        if np.linalg.norm(path[i] - path[keep[-1]]) > tol:
            keep.append(i)
    last = len(path) - 1
    if keep[-1] != last and len(keep) > 1:
        keep[-1] = last  # the end was within tol of the last kept point: end exactly on it
    idx = np.array(keep, dtype=int)
    return path[idx], idx.astype(float)


def _turn_angles(knots: np.ndarray) -> np.ndarray:
    """(K,) [deg] angle between the incoming and outgoing segment at each knot (0 at the ends)."""
    out = np.zeros(len(knots))
    if len(knots) < 3:
        return out
    d = np.diff(knots, axis=0)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    cos = np.clip(np.sum(d[:-1] * d[1:], axis=1), -1.0, 1.0)
    out[1:-1] = np.degrees(np.arccos(cos))
    return out


def _resample(
    knots: np.ndarray, src: np.ndarray, stop: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every segment into equal pieces no longer than ``spacing`` (points stay on the polyline)."""
    new_k: list[np.ndarray] = [knots[:1]]
    new_src: list[np.ndarray] = [src[:1]]
    new_stop: list[np.ndarray] = [stop[:1]]
    for i in range(len(knots) - 1):
        length = float(np.linalg.norm(knots[i + 1] - knots[i]))
        m = max(1, int(math.ceil(length / spacing - 1e-9)))
        f = np.arange(1, m + 1) / m
        new_k.append(knots[i] + f[:, None] * (knots[i + 1] - knots[i])[None, :])
        new_src.append(src[i] + f * (src[i + 1] - src[i]))
        st = np.zeros(m, dtype=bool)
        st[-1] = stop[i + 1]
        new_stop.append(st)
    k = np.concatenate(new_k)
    k[-1] = knots[-1]
    return k, np.concatenate(new_src), np.concatenate(new_stop)


def _arc_length(knots: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])


def _pieces(stop: np.ndarray) -> list[tuple[int, int]]:
    """Knot index ranges ``(a, b)`` between consecutive stop knots."""
    idx = np.flatnonzero(stop)
    return [(int(a), int(b)) for a, b in zip(idx[:-1], idx[1:], strict=True)]


def _make_grid(s_knots: np.ndarray, opts: TimingOptions, total: int | None) -> np.ndarray:
    """Grid over one piece: every knot, plus intervals distributed by segment length.

    ``total`` is the number of intervals wanted (None = auto from ``opts.grid_step``).
    """
    length = float(s_knots[-1] - s_knots[0])
    seg = np.diff(s_knots)
    n_seg = len(seg)
    if total is not None:
        total = max(int(total), n_seg)
        k = np.maximum(1, np.floor(seg / length * total)).astype(int)
        while k.sum() < total:  # hand out the rest to the segments with the longest intervals
            k[np.argmax(seg / k)] += 1
    else:
        total = max(int(math.ceil(length / opts.grid_step)), 20)
        k = np.maximum(opts.min_intervals_per_segment, np.ceil(seg / length * total)).astype(int)
    if k.sum() > _MAX_GRID_INTERVALS:
        raise TimingError(
            f"TOPP-RA grid would need {k.sum()} intervals (> {_MAX_GRID_INTERVALS}); "
            "use fewer waypoints, a larger grid_step or fewer grid_points"
        )
    # each segment's np.linspace(s_i, s_i+1, k_i + 1) without its end, all at once (the same
    # arithmetic: j * (delta / k_i) + s_i)
    seg_of = np.repeat(np.arange(n_seg), k)
    j = np.arange(len(seg_of)) - np.repeat(np.cumsum(k) - k, k)
    step = seg / k
    grid = np.concatenate([j * step[seg_of] + s_knots[:-1][seg_of], s_knots[-1:]])
    if opts.end_refinement > 0 and len(grid) > 2:
        # The piece starts and ends at rest: the speed ramps up within the first interval or
        # two, and a coarse first interval caps the acceleration (measured: up to 3 % slower on
        # a straight segment at grid_step 0.2). Halve the first and last intervals repeatedly.
        frac = 0.5 ** np.arange(1, opts.end_refinement + 1)
        head = grid[0] + (grid[1] - grid[0]) * frac
        tail = grid[-1] - (grid[-1] - grid[-2]) * frac
        grid = unique_sorted(np.concatenate([grid, head, tail]))
    return grid


def _refine_grid(grid: np.ndarray) -> np.ndarray:
    """Halve every grid interval (keeps all knots)."""
    if 2 * len(grid) - 2 > _MAX_GRID_INTERVALS:
        return grid
    mid = 0.5 * (grid[:-1] + grid[1:])
    out = np.empty(len(grid) + len(mid))
    out[0::2] = grid
    out[1::2] = mid
    return out


@dataclass
class _Problem:
    """A prepared retiming problem (arrays only; no toppra objects)."""

    names: tuple[str, ...]
    source: np.ndarray  # (N, n) the path as given
    knots: np.ndarray  # (K, n) spline knots (de-duplicated, resampled, densified)
    knot_source_index: np.ndarray  # (K,) float position of each knot on the source path
    knot_stop: np.ndarray  # (K,) bool: the trajectory comes to rest at this knot
    s_knots: np.ndarray  # (K,) [rad] cumulative arc length
    vlim: np.ndarray
    alim: np.ndarray
    torque_fn: TorqueFn | None
    effort: np.ndarray | None
    opts: TimingOptions
    # asked by each TOPP-RA solve once its constraints are set up, then every few stages, and
    # before each 1 kHz limit check of the timed pieces: False stops the timing (GeometryRefused;
    # retime_validated: the geometry's certificate, begun beside it, has refused it)
    gate: Callable[[], bool] | None = None


class GeometryRefused(Exception):
    """A TOPP-RA solve stopped by its problem's ``gate`` (not an error: nothing is returned)."""


def _prepare(
    path: Any,
    vmax: Any,
    amax: Any,
    joint_names: Sequence[str],
    options: TimingOptions,
    torque_fn: TorqueFn | None,
    effort_max: Any,
) -> _Problem:
    if not isinstance(options, TimingOptions):
        raise TimingError(f"options must be a TimingOptions, got {type(options).__name__}")
    if isinstance(joint_names, str):
        raise TimingError("joint_names must be a sequence of names, not a single string")
    names = tuple(str(x) for x in joint_names)
    n = len(names)
    if n == 0:
        raise TimingError("joint_names is empty")
    if len(set(names)) != n:
        raise TimingError(f"joint_names has duplicates: {list(names)}")
    p = _validate_path(path, n)
    vlim = _vector(vmax, n, "vmax", positive=True) * options.velocity_scaling
    alim = _vector(amax, n, "amax", positive=True) * options.acceleration_scaling
    effort = None
    if options.use_torque:
        if torque_fn is None or effort_max is None:
            raise TimingError("TimingOptions.use_torque=True needs both torque_fn and effort_max")
        if not callable(torque_fn):
            raise TimingError("torque_fn must be callable as torque_fn(q, qd, qdd) -> tau (n,)")
        effort = _vector(effort_max, n, "effort_max", positive=True)
    knots, src = _dedupe(p, options.duplicate_tolerance)
    stop = np.zeros(len(knots), dtype=bool)
    stop[0] = stop[-1] = True
    if options.stop_angle_deg is not None:
        stop |= _turn_angles(knots) > options.stop_angle_deg
    if options.max_knot_spacing is not None and len(knots) > 1:
        knots, src, stop = _resample(knots, src, stop, options.max_knot_spacing)
    return _Problem(
        names=names,
        source=p,
        knots=knots,
        knot_source_index=src,
        knot_stop=stop,
        s_knots=_arc_length(knots),
        vlim=vlim,
        alim=alim,
        torque_fn=torque_fn if options.use_torque else None,
        effort=effort,
        opts=options,
    )



def _source_location(prob: _Problem, s: float) -> str:
    src = float(np.interp(s, prob.s_knots, prob.knot_source_index))
    i = int(math.floor(src))
    nearest = int(round(src))
    if abs(src - nearest) < 1e-9:
        return f"at waypoint {nearest}"
    return f"between waypoints {i} and {i + 1} (nearest {nearest})"

