"""Joint-space path tools: interpolation, densification, validation, length, shortcutting.

A path is an (M, dof) array of group configurations. Straight segments are interpolated in
joint space, the short way round continuous joints. *Resolution* is the largest joint-space
step [rad, Euclidean norm over the group] between two checked configurations of a segment.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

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


def bisection_order(n: int) -> np.ndarray:
    """Indices 1..n-1 of a segment's interior points, coarse to fine (van der Corput style).

    Checking a segment in this order finds a collision in its middle early.
    """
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
    return np.array(order, dtype=int)


def segment_valid(
    robot: Robot,
    is_valid: Callable[[np.ndarray], bool],
    a: np.ndarray,
    b: np.ndarray,
    resolution: float,
) -> bool:
    """True iff every configuration on a→b at ``resolution`` is valid (ends not re-checked)."""
    pts = segment_points(robot, a, b, resolution)
    for i in bisection_order(len(pts) - 1):
        if not is_valid(pts[i]):
            return False
    return True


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
    for s in range(max(1, len(path) - 1)):
        pts = path[s : s + 1] if len(path) == 1 else segment_points(robot, path[s], path[s + 1], resolution)
        start = 0 if s == 0 else 1
        for i in range(start, len(pts)):
            n += 1
            if not checker.is_valid(pts[i]):
                return PathCheck(False, n, resolution, n - 1, pts[i], s, evidence=checker.explain(pts[i]))
    return PathCheck(True, n, resolution)


def shortcut(
    robot: Robot,
    is_valid: Callable[[np.ndarray], bool],
    path: np.ndarray,
    *,
    resolution: float,
    time_limit: float,
    rng: np.random.Generator,
    max_failures: int = 60,
) -> np.ndarray:
    """Budgeted shortcutting that keeps validity.

    First a greedy pass removes every waypoint that can be skipped (connect i to the farthest
    j reachable in a straight valid segment); then random shortcuts between points *on* the
    path (not only waypoints) until ``time_limit`` [s] or ``max_failures`` tries in a row fail.
    Every new segment is checked at ``resolution`` before it is accepted.
    """
    t_end = time.perf_counter() + time_limit
    path = np.atleast_2d(np.asarray(path, dtype=float)).copy()
    if len(path) <= 2:
        return path

    # greedy vertex reduction from the start
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1:
            if time.perf_counter() > t_end:
                break
            if segment_valid(robot, is_valid, path[i], path[j], resolution):
                break
            j -= 1
        out.append(path[j])
        i = j
    path = np.array(out)

    fails = 0
    while fails < max_failures and time.perf_counter() < t_end and len(path) > 2:
        seg_len = np.linalg.norm(robot.distance(path[:-1], path[1:]), axis=1)
        total = seg_len.sum()
        if total <= 0:
            break
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        u, v = np.sort(rng.uniform(0.0, total, size=2))
        ia = int(np.searchsorted(cum, u, side="right") - 1)
        ib = int(np.searchsorted(cum, v, side="right") - 1)
        ia, ib = min(ia, len(seg_len) - 1), min(ib, len(seg_len) - 1)
        if ib - ia < 1:
            fails += 1
            continue
        qa = path[ia] + (u - cum[ia]) / max(seg_len[ia], 1e-12) * robot.distance(path[ia], path[ia + 1])
        qb = path[ib] + (v - cum[ib]) / max(seg_len[ib], 1e-12) * robot.distance(path[ib], path[ib + 1])
        qa, qb = robot.wrap(qa), robot.wrap(qb)
        old = (
            np.linalg.norm(robot.distance(qa, path[ia + 1]))
            + cum[ib] - cum[ia + 1]
            + np.linalg.norm(robot.distance(path[ib], qb))
        )
        new = float(np.linalg.norm(robot.distance(qa, qb)))
        if new >= old - 1e-6 or not segment_valid(robot, is_valid, qa, qb, resolution):
            fails += 1
            continue
        path = np.vstack([path[: ia + 1], qa, qb, path[ib + 1 :]])
        # drop duplicates created at segment ends
        keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9]
        path = path[keep]
        fails = 0
    return path
