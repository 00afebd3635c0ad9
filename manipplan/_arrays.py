"""Small array helpers that keep heavy numpy submodules out of a one-shot process, and the
thread count of a batched compiled call."""

from __future__ import annotations

import os

import numpy as np


def batch_threads(m: int, per_thread: int, max_threads: int) -> int:
    """Threads for a batch of ``m`` rows of a compiled call that splits rows between threads: one
    per ``per_thread`` rows (below, another thread costs more than it saves), at most the cores
    this process may use and ``max_threads``; at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(m // max(1, per_thread), cores, max_threads))


def unique_sorted(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` of an array of numbers without NaN (flattened): its distinct values in
    increasing order. numpy 2's ``np.unique`` asks ``np.ma.is_masked``, which imports
    ``numpy.ma`` (40-60 ms of a ``manipplan plan`` process's start-up) on first use."""
    s = np.sort(np.asarray(a).ravel())
    if s.size < 2:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def unique_rows(a: np.ndarray) -> np.ndarray:
    """``np.unique(a, axis=0)`` of a 2-D array of numbers without NaN: its distinct rows in
    lexicographic order (first column first), without ``numpy.ma`` (see :func:`unique_sorted`)."""
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"unique_rows: expected a 2-D array, got shape {a.shape}")
    if len(a) < 2:
        return a.copy()
    s = a[np.lexsort(a.T[::-1])]
    keep = np.empty(len(s), dtype=bool)
    keep[0] = True
    np.any(s[1:] != s[:-1], axis=1, out=keep[1:])
    return s[keep]


def median(a: np.ndarray) -> float:
    """``float(np.median(a))`` of a non-empty array of numbers without NaN (the mean of the two
    middle values for an even count), without ``numpy.ma`` (see :func:`unique_sorted`)."""
    s = np.sort(np.asarray(a, dtype=float).ravel())
    n = len(s)
    if n == 0:
        raise ValueError("median of an empty array")
    return float(s[n // 2]) if n % 2 else float((s[n // 2 - 1] + s[n // 2]) / 2.0)


class Recent(dict):  # type: ignore[type-arg]
    """The last ``size`` answers by key (the oldest dropped first): for results recomputed from
    the same arrays within one answer (keys from their bytes); values must not be changed."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def keep(self, key: object, value: object) -> None:
        if key not in self and len(self) >= self.size:
            del self[next(iter(self))]
        self[key] = value
