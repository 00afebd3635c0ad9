"""A backend-free checker for tests: obstacles are balls and axis-aligned boxes in joint space.

No robot model, no geometry library: a configuration is invalid when it lies inside an obstacle
(closed sets), distances are joint-space signed distances [rad], and the segment check is exact
for the straight segment (continuous: closest point of the segment to a ball, slab test for a
box), so tests can know the right answer in closed form.

    chk = AnalyticChecker(2, balls=[((0.0, 0.0), 0.5)], boxes=[((1.0, -1.0), (1.5, 1.0))])
    chk.is_valid([0.7, 0.0])            # True
    chk.segment_valid([-1, 0], [1, 0], 0.1)   # False: the segment crosses the ball
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .base import Capabilities, CheckerProtocol, Contact


class AnalyticChecker(CheckerProtocol):
    """Joint-space balls ``(centre, radius)`` and boxes ``(lower corner, upper corner)``."""

    backend = "analytic"
    capabilities = Capabilities(segment=True, batch=True, distance=True, contacts=True, exact=True)

    def __init__(self, dof: int, *, balls: Sequence[tuple[Sequence[float], float]] = (),
                 boxes: Sequence[tuple[Sequence[float], Sequence[float]]] = ()) -> None:
        if not (isinstance(dof, int) and dof >= 1):
            raise ValueError(f"dof must be a positive integer, got {dof!r}")
        self.dof = dof
        self.centres = np.array([np.asarray(c, dtype=float) for c, _r in balls]).reshape(-1, dof)
        self.radii = np.array([float(r) for _c, r in balls], dtype=float)
        self.lo = np.array([np.asarray(a, dtype=float) for a, _b in boxes]).reshape(-1, dof)
        self.hi = np.array([np.asarray(b, dtype=float) for _a, b in boxes]).reshape(-1, dof)
        if np.any(self.radii < 0) or np.any(self.hi < self.lo):
            raise ValueError("ball radii must be >= 0 and box corners ordered (lower <= upper)")
        self.n_checks = 0

    # ------------------------------------------------------------------ distances
    def _signed(self, Q: np.ndarray) -> np.ndarray:
        """(M, n_obstacles) signed distances [rad], balls then boxes (<= 0 inside)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        parts = []
        if len(self.radii):
            parts.append(np.linalg.norm(Q[:, None, :] - self.centres[None], axis=2) - self.radii[None])
        if len(self.lo):
            c, h = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo)
            d = np.abs(Q[:, None, :] - c[None]) - h[None]
            outside = np.linalg.norm(np.maximum(d, 0.0), axis=2)
            parts.append(outside + np.minimum(d.max(axis=2), 0.0))
        return np.hstack(parts) if parts else np.full((len(Q), 0), np.inf)

    def min_distance(self, q: np.ndarray, *, include_self: bool = False) -> float:
        d = self._signed(q)
        return float(d.min()) if d.size else float("inf")

    # ------------------------------------------------------------------ validity
    def is_valid(self, q: np.ndarray) -> bool:
        self.n_checks += 1
        d = self._signed(q)
        return bool(not d.size or d.min() > 0.0)

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        self.n_checks += len(Q)
        d = self._signed(Q)
        return np.ones(len(Q), dtype=bool) if not d.shape[1] else d.min(axis=1) > 0.0

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float | None = None) -> bool:
        """Exact for the continuous segment a→b (``resolution`` ignored)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        self.n_checks += 1
        d = b - a
        dd = float(d @ d)
        for c, r in zip(self.centres, self.radii, strict=True):
            t = 0.0 if dd == 0.0 else float(np.clip((c - a) @ d / dd, 0.0, 1.0))
            if np.linalg.norm(a + t * d - c) <= r:
                return False
        for lo, hi in zip(self.lo, self.hi, strict=True):
            t0, t1 = 0.0, 1.0
            hit = True
            for i in range(self.dof):
                if d[i] == 0.0:
                    if not lo[i] <= a[i] <= hi[i]:
                        hit = False
                        break
                    continue
                u, v = (lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]
                t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
                if t0 > t1:
                    hit = False
                    break
            if hit:
                return False
        return True

    def contacts(self, q: np.ndarray) -> list[Contact]:
        d = self._signed(q)[0]
        names = [f"ball{i}" for i in range(len(self.radii))] + [f"box{i}" for i in range(len(self.lo))]
        out = [Contact("configuration", n, float(-v)) for n, v in zip(names, d, strict=True) if v <= 0.0]
        return sorted(out, key=lambda c: -c.depth)
