"""Joint-space path tools: interpolation, densification, validation, length, shortcutting.

A path is an (M, dof) array of group configurations. Straight segments are interpolated in
joint space, the short way round continuous joints. *Resolution* is the largest joint-space
step [rad, Euclidean norm over the group] between two checked configurations of a segment.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

from .robot import Robot

DEFAULT_VALIDATION_RESOLUTION = 0.01  # [rad] final checks of returned paths


def segment_points(robot: Robot, a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray:
    """Configurations on the segment a→b, both ends included, spaced ≤ ``resolution`` apart."""
    d = robot.distance(a, b)
    n = max(1, math.ceil(float(np.linalg.norm(d)) / resolution))
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    return robot.wrap(a + s * d) if robot.continuous.any() else a + s * d


def densify(robot: Robot, path: np.ndarray, resolution: float) -> np.ndarray:
    """The same path with waypoints inserted so consecutive ones are ≤ ``resolution`` apart."""
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if len(path) < 2:
        return path.copy()
    parts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        parts.append(segment_points(robot, a, b, resolution)[1:])
    return np.vstack(parts)


def path_length(robot: Robot, path: np.ndarray) -> float:
    """Joint-space length [rad]: sum of Euclidean segment lengths."""
    path = np.atleast_2d(path)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(robot.distance(path[:-1], path[1:]), axis=1).sum())


@cache
def _bisection_order(n: int) -> np.ndarray:
    if n <= 1:
        return np.zeros(0, dtype=int)
    order, seen = [], set()
    step = 1 << max(0, (n - 1).bit_length())
    while step >= 1:
        for i in range(step, n, step):
            if i not in seen:
                seen.add(i)
                order.append(i)
        step >>= 1
    out = np.array(order, dtype=int)
    out.setflags(write=False)
    return out


def bisection_order(n: int) -> np.ndarray:
    """Indices 1..n-1 of a segment's interior points, coarse to fine (van der Corput style).

    Checking a segment in this order finds a collision in its middle early. Cached per n.
    """
    return _bisection_order(int(n))


@cache
def _segment_order(n: int) -> np.ndarray:
    out = np.concatenate([_bisection_order(n), [n, 0]]).astype(int)
    out.setflags(write=False)
    return out


def segment_order(n: int) -> np.ndarray:
    """The one walk of a segment of ``n`` steps (points 0..n): the interior coarse to fine
    (:func:`bisection_order`), then the end n, then the start 0: both ends are checked. Every
    segment check walks in this order (the fallbacks here, in the OMPL bridge, the singularity
    guard, the checker base class and the broadphase kernel). Cached per n."""
    return _segment_order(int(n))


def walk_segment(robot: Robot, ok: Callable[[np.ndarray], bool], a: np.ndarray, b: np.ndarray,
                 resolution: float) -> bool:
    """True iff ``ok(q)`` for every configuration on a→b at ``resolution`` (both ends included),
    asked in :func:`segment_order`; stops at the first False."""
    pts = segment_points(robot, a, b, resolution)
    return all(ok(pts[i]) for i in segment_order(len(pts) - 1))


def segment_valid(
    robot: Robot,
    is_valid: Callable[[np.ndarray], bool],
    a: np.ndarray,
    b: np.ndarray,
    resolution: float,
) -> bool:
    """True iff every configuration on a→b at ``resolution`` is valid (both ends included).

    ``is_valid`` may be a checker's bound ``is_valid``; when that checker declares a native
    segment check (``capabilities.segment``: the sphere broadphase, the certified checker), the
    whole segment is checked in one call.
    """
    owner = getattr(is_valid, "__self__", None)
    caps = getattr(owner, "capabilities", None)
    native = caps.segment if caps is not None else hasattr(owner, "segment_valid")
    if native:
        return bool(owner.segment_valid(a, b, resolution))  # type: ignore[union-attr]
    return walk_segment(robot, is_valid, a, b, resolution)


@dataclass(frozen=True)
class PathCheck:
    """Result of :func:`validate_path`."""

    ok: bool
    n_checked: int
    resolution: float
    first_invalid_index: int | None = None  # index into the densified path
    first_invalid_q: np.ndarray | None = None
    segment: int | None = None  # the original segment it lies on
    evidence: str = ""
    limit_violation: str = ""


def validate_path(
    robot: Robot,
    checker,  # noqa: ANN001 - CollisionChecker
    path: np.ndarray,
    resolution: float = DEFAULT_VALIDATION_RESOLUTION,
) -> PathCheck:
    """Check joint limits at every waypoint and collisions at ``resolution`` along every segment."""
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if not np.all(np.isfinite(path)):
        return PathCheck(False, 0, resolution, evidence="path has non-finite values")
    for k, q in enumerate(path):
        v = robot.limit_violations(q, tol=1e-9)
        if v:
            return PathCheck(False, 0, resolution, k, q, k, limit_violation="; ".join(v))
    n = 0
    caps = getattr(checker, "capabilities", None)
    batch = bool(caps.batch) if caps is not None else False
    for s in range(max(1, len(path) - 1)):
        pts = path[s : s + 1] if len(path) == 1 else segment_points(robot, path[s], path[s + 1], resolution)
        pts = pts if s == 0 else pts[1:]
        if batch:
            ok = checker.is_valid_batch(pts)
            if ok.all():
                n += len(pts)
                continue
            i = int(np.argmin(ok))
            return PathCheck(False, n + i + 1, resolution, n + i, pts[i], s, evidence=checker.explain(pts[i]))
        for i in range(len(pts)):
            n += 1
            if not checker.is_valid(pts[i]):
                return PathCheck(False, n, resolution, n - 1, pts[i], s, evidence=checker.explain(pts[i]))
    return PathCheck(True, n, resolution)


def _segment_check(robot: Robot, is_valid: Callable[[np.ndarray], bool]) -> Callable[[np.ndarray, np.ndarray, float], bool]:
    """``(a, b, resolution) -> bool``: :func:`segment_valid` with ``is_valid``'s capabilities looked
    up once (the native segment check of its checker when it declares one)."""
    owner = getattr(is_valid, "__self__", None)
    caps = getattr(owner, "capabilities", None)
    native = caps.segment if caps is not None else hasattr(owner, "segment_valid")
    if native:
        return owner.segment_valid  # type: ignore[union-attr, no-any-return]
    return lambda a, b, resolution: walk_segment(robot, is_valid, a, b, resolution)


def _reduce_vertices(robot: Robot, is_valid: Callable[[np.ndarray], bool], path: np.ndarray,
                     resolution: float, t_end: float,
                     seg_ok: Callable[[np.ndarray, np.ndarray, float], bool] | None = None) -> np.ndarray:
    """Greedy: from each kept waypoint jump to the farthest one reachable in a straight valid line.
    ``seg_ok``: the segment check (default: :func:`segment_valid` with ``is_valid``)."""
    seg_ok = seg_ok or _segment_check(robot, is_valid)
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1:
            if time.perf_counter() > t_end:
                j = i + 1
                break
            if seg_ok(path[i], path[j], resolution):
                break
            j -= 1
        out.append(path[j])
        i = j
    return np.array(out)


def _norm(d: np.ndarray) -> float:
    """``float(np.linalg.norm(d))`` of a 1-D float array (the same arithmetic), without its overhead."""
    return math.sqrt(float(d.dot(d)))


def shortcut(
    robot: Robot,
    is_valid: Callable[[np.ndarray], bool],
    path: np.ndarray,
    *,
    resolution: float,
    time_limit: float,
    rng: np.random.Generator,
    max_attempts: int | None = None,
    patience: int = 25,
    min_gain: float = 1e-3,
) -> np.ndarray:
    """Budgeted shortcutting that keeps validity.

    1. Greedy vertex reduction (connect each kept waypoint to the farthest reachable one).
    2. Random shortcuts between points *on* the path (not only waypoints), accepted when they
       shorten it and the new segment is valid at ``resolution``; stops after ``max_attempts``
       (default 10 per waypoint, at least 60), after ``patience`` attempts in a row that gain
       less than ``min_gain`` of the length, or at ``time_limit`` [s].
    3. Greedy vertex reduction again.
    Every new segment is checked before it is accepted, so the result is valid whenever the
    input was. Attempt k reads draws 2k and 2k + 1 of ``rng.random(2 n)``, drawn up front (n:
    ``max_attempts``, or 10 per input waypoint and at least 60).
    When ``is_valid`` is the method of a checker whose class has a compiled shortcut
    (``shortcut_path``: the sphere broadphase checker with its library; not a proxy that forwards
    to one, such as a singularity guard or certified edges, whose own checks must run), all three
    steps run there in one call: the same arithmetic and draws, so the same path
    (``MANIPPLAN_NATIVE_SHORTCUT=0``: this loop).
    """
    path = np.atleast_2d(np.asarray(path, dtype=float)).copy()
    if len(path) <= 2:
        return path
    # the reduced path has at most len(path) waypoints: enough draws for its default attempts
    draws = rng.random(2 * (max_attempts if max_attempts is not None else max(60, 10 * len(path))))
    owner = getattr(is_valid, "__self__", None)
    compiled = getattr(type(owner), "shortcut_path", None) if owner is not None else None
    if compiled is not None and os.environ.get("MANIPPLAN_NATIVE_SHORTCUT", "").strip() != "0":
        out = compiled(owner, path, resolution, draws, -1 if max_attempts is None else max_attempts, patience,
                       min_gain, time_limit)
        if out is not None:
            return out  # type: ignore[no-any-return]
    t_end = time.perf_counter() + time_limit
    seg_ok = _segment_check(robot, is_valid)
    path = _reduce_vertices(robot, is_valid, path, resolution, t_end, seg_ok)
    attempts = max_attempts if max_attempts is not None else max(60, 10 * len(path))
    cyclic = bool(robot.continuous.any())
    d = robot.distance if cyclic else _diff
    stale = 0
    cum = seg_len = None  # the path's segment lengths and their running sum, per path
    for k in range(attempts):
        if stale >= patience or time.perf_counter() >= t_end or len(path) <= 2:
            break
        if cum is None:
            seg_len = np.linalg.norm(robot.distance(path[:-1], path[1:]), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        assert seg_len is not None
        total = float(cum[-1])
        if total <= 0:
            break
        u, v = sorted((total * float(draws[2 * k]), total * float(draws[2 * k + 1])))
        ia = min(int(np.searchsorted(cum, u, side="right") - 1), len(seg_len) - 1)
        ib = min(int(np.searchsorted(cum, v, side="right") - 1), len(seg_len) - 1)
        if ib - ia < 1:
            stale += 1
            continue
        qa = _point_on(robot, path, ia, (u - cum[ia]) / max(seg_len[ia], 1e-12), cyclic)
        qb = _point_on(robot, path, ib, (v - cum[ib]) / max(seg_len[ib], 1e-12), cyclic)
        old = _norm(d(qa, path[ia + 1])) + float(cum[ib] - cum[ia + 1]) + _norm(d(path[ib], qb))
        new = _norm(d(qa, qb))
        if old - new <= min_gain * total or not seg_ok(qa, qb, resolution):
            stale += 1
            continue
        stale = 0
        path = np.vstack([path[: ia + 1], qa, qb, path[ib + 1 :]])
        keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9]
        path = path[keep]
        cum = None
    return _reduce_vertices(robot, is_valid, path, resolution, t_end + 0.05 * time_limit, seg_ok)


def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``robot.distance(a, b)`` of a robot without continuous joints: ``b - a``."""
    return b - a


def _point_on(robot: Robot, path: np.ndarray, i: int, f: float, cyclic: bool) -> np.ndarray:
    """The point a fraction ``f`` along segment ``i`` of ``path`` (wrapped when ``cyclic``)."""
    if cyclic:
        return robot.wrap(path[i] + f * robot.distance(path[i], path[i + 1]))
    return path[i] + f * (path[i + 1] - path[i])
