"""A checker wrapper that also refuses near-singular configurations.

Used by the ``replan`` singularity policy: the plan is redone with configurations whose
manipulability is below the threshold treated as invalid (a hard manipulability constraint).
(An OMPL state-cost objective would be the soft version, but the ompl 2.0.1 wheel does not call
a Python ``StateCostIntegralObjective.stateCost`` override: measured, 0 calls.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..paths import walk_segment
from ..robot import manipulability_of


class SingularityGuard:
    """Proxy of a collision checker: valid = collision-free and manipulability ≥ ``w_min``."""

    def __init__(self, checker: Any, w_min: float, frame: str | None = None) -> None:
        self._inner = checker
        self.w_min = float(w_min)
        self.frame = frame
        self.robot = checker.robot
        self.n_rejected = 0

    def __getattr__(self, name: str) -> Any:  # everything else is the inner checker's
        return getattr(self._inner, name)

    def manipulability_ok(self, q: np.ndarray) -> bool:
        ok = manipulability_of(self.robot.jacobian(q, self.frame)) >= self.w_min
        self.n_rejected += not ok
        return bool(ok)

    def is_valid(self, q: np.ndarray) -> bool:
        return self.manipulability_ok(q) and bool(self._inner.is_valid(q))

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        Q = np.atleast_2d(Q)
        w_ok = np.array([self.manipulability_ok(q) for q in Q], dtype=bool)
        out = np.zeros(len(Q), dtype=bool)
        if w_ok.any():
            out[w_ok] = self._inner.is_valid_batch(Q[w_ok])
        return out

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
        if not walk_segment(self.robot, self.manipulability_ok, a, b, resolution):
            return False
        inner = getattr(self._inner, "segment_valid", None)
        if inner is not None:
            return bool(inner(a, b, resolution))
        return walk_segment(self.robot, self._inner.is_valid, a, b, resolution)
