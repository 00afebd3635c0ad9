"""Piecewise cubic paths q(s) in numpy: the timing's geometric path, without scipy.interpolate.

``import scipy.interpolate`` costs ~0.3 s of a one-shot ``manipplan plan`` (it brings in
scipy.linalg, scipy.optimize, scipy.special); the timing needs only a not-a-knot cubic spline and
the evaluation of its pieces and their derivatives, which is what this module does:

* :func:`not_a_knot` fits the interpolating cubic spline with not-a-knot end conditions, with the
  conventions of ``scipy.interpolate.CubicSpline(x, y)`` (2 points: the straight line; 3 points: the
  parabola through them; the tests check it against scipy to rounding).
* :class:`PiecewiseCubic` holds the pieces as ``scipy.interpolate.PPoly`` does (``c`` (4, K, dof),
  ``x`` (K + 1,) breakpoints, ``c[0] u^3 + c[1] u^2 + c[2] u + c[3]`` with ``u = s - x[k]``,
  extrapolating with the end pieces) and evaluates ``q``, ``q'``, ``q''``, ``q'''``. It also
  answers toppra's geometric-path interface (``dof``, ``path_interval``, ``__call__(s, order)``,
  ``eval``/``evald``/``evaldd``), so TOPP-RA runs on it directly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from manipplan._arrays import Recent


class PiecewiseCubic:
    """A C^2 (or merely piecewise) cubic curve in R^dof over breakpoints ``x``."""

    __slots__ = ("c", "x")

    def __init__(self, c: np.ndarray, x: np.ndarray) -> None:
        c = np.asarray(c, dtype=float)
        x = np.asarray(x, dtype=float)
        if c.ndim != 3 or c.shape[0] != 4 or x.ndim != 1 or len(x) != c.shape[1] + 1 or len(x) < 2:
            raise ValueError(f"PiecewiseCubic: expected c (4, K, dof) and x (K+1,), got {c.shape} and {x.shape}")
        if not np.all(np.diff(x) > 0):
            raise ValueError("PiecewiseCubic: breakpoints must be strictly increasing")
        self.c = c
        self.x = x

    @property
    def dof(self) -> int:
        return int(self.c.shape[2])

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.x[0], self.x[-1]])

    def __call__(self, s: Any, order: int = 0) -> np.ndarray:  # noqa: ANN401
        """The ``order``-th derivative at ``s`` (scalar: (dof,); array of shape S: S + (dof,))."""
        s_arr = np.asarray(s, dtype=float)
        flat = s_arr.reshape(-1)
        k = np.searchsorted(self.x, flat, side="right") - 1
        np.clip(k, 0, len(self.x) - 2, out=k)
        c = self.c
        if order == 0:
            rows = (c[0], c[1], c[2], c[3])
        elif order == 1:
            rows = (3.0 * c[0], 2.0 * c[1], c[2])
        elif order == 2:
            rows = (6.0 * c[0], 2.0 * c[1])
        elif order == 3:
            rows = (6.0 * c[0],)
        elif order > 3:
            rows = (np.zeros_like(c[0]),)
        else:
            raise ValueError(f"PiecewiseCubic: derivative order must be >= 0, got {order}")
        out = np.take(rows[0], k, axis=0)  # Horner on the pieces' rows gathered once each
        if len(rows) > 1:
            u = (flat - self.x[k])[:, None]
            for r in rows[1:]:
                out *= u
                out += np.take(r, k, axis=0)
        return out.reshape(s_arr.shape + (self.dof,))

    def derivatives(self, s: np.ndarray, positions: bool = True) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """``(q, q', q'')`` at the 1-D ``s`` (each (S, dof); ``q`` None unless ``positions``): the
        values of ``self(s, 0)``, ``self(s, 1)``, ``self(s, 2)`` (the same arithmetic), with one
        search of the breakpoints and one gather of the pieces' coefficients."""
        flat = np.asarray(s, dtype=float).reshape(-1)
        k = np.searchsorted(self.x, flat, side="right") - 1
        np.clip(k, 0, len(self.x) - 2, out=k)
        c = np.take(self.c, k, axis=1)  # (4, S, dof)
        u = (flat - self.x[k])[:, None]
        d1 = 3.0 * c[0]
        d1 *= u
        d1 += 2.0 * c[1]
        d1 *= u
        d1 += c[2]
        d2 = 6.0 * c[0]
        d2 *= u
        d2 += 2.0 * c[1]
        if not positions:
            return None, d1, d2
        q = c[0] * u
        q += c[1]
        q *= u
        q += c[2]
        q *= u
        q += c[3]
        return q, d1, d2

    def eval(self, s: Any) -> np.ndarray:  # noqa: ANN401 - toppra's interface
        return self(s, 0)

    def evald(self, s: Any) -> np.ndarray:  # noqa: ANN401
        return self(s, 1)

    def evaldd(self, s: Any) -> np.ndarray:  # noqa: ANN401
        return self(s, 2)

    @classmethod
    def join(cls, parts: list[PiecewiseCubic]) -> PiecewiseCubic:
        """Consecutive curves (each starting where the previous one's breakpoints end) as one."""
        if len(parts) == 1:
            return parts[0]
        x = np.concatenate([parts[0].x] + [p.x[1:] for p in parts[1:]])
        return cls(np.concatenate([p.c for p in parts], axis=1), x)


def not_a_knot(x: Any, y: Any) -> PiecewiseCubic:  # noqa: ANN401
    """The cubic spline through ``y`` (N, dof) at the strictly increasing ``x`` (N,), N >= 2,
    with not-a-knot end conditions (scipy's ``CubicSpline(x, y)`` default). The last few are kept
    (their arrays read-only): retiming fits the same knots for the geometry's certificate and for
    TOPP-RA."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    key = (x.shape, x.tobytes(), y.shape, y.tobytes())
    hit = _FITTED.get(key)
    if hit is not None:
        return hit
    sp = _not_a_knot(x.copy(), y)  # its own breakpoints: they are made read-only here
    sp.c.setflags(write=False)
    sp.x.setflags(write=False)
    _FITTED.keep(key, sp)
    return sp


_FITTED = Recent(8)


def _not_a_knot(x: np.ndarray, y: np.ndarray) -> PiecewiseCubic:
    n = len(x)
    if x.ndim != 1 or y.ndim != 2 or len(y) != n or n < 2:
        raise ValueError(f"not_a_knot: expected x (N,) and y (N, dof) with N >= 2, got {x.shape} and {y.shape}")
    dx = np.diff(x)
    if not np.all(dx > 0):
        raise ValueError("not_a_knot: x must be strictly increasing")
    dxr = dx[:, None]
    slope = np.diff(y, axis=0) / dxr
    if n == 2:  # the straight line
        s = np.vstack([slope[0], slope[0]])
    elif n == 3:  # both conditions coincide: the parabola through the three points
        A = np.array([[1.0, 1.0, 0.0], [dx[1], 2.0 * (dx[0] + dx[1]), dx[0]], [0.0, 1.0, 1.0]])
        b = np.vstack([2.0 * slope[0], 3.0 * (dx[0] * slope[1] + dx[1] * slope[0]), 2.0 * slope[1]])
        s = np.linalg.solve(A, b)
    else:
        s = _slopes(x, dx, dxr, slope)
    t = (s[:-1] + s[1:] - 2.0 * slope) / dxr
    c = np.empty((4, n - 1, y.shape[1]))
    c[0] = t / dxr
    c[1] = (slope - s[:-1]) / dxr - t
    c[2] = s[:-1]
    c[3] = y[:-1]
    return PiecewiseCubic(c, x)


def _slopes(x: np.ndarray, dx: np.ndarray, dxr: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """The knot derivatives of the not-a-knot spline (N >= 4): the tridiagonal system
    ``lower[i] s[i-1] + diag[i] s[i] + upper[i] s[i+1] = b[i]`` solved by elimination (no pivoting
    needed: after the first row every pivot exceeds its row's off-diagonals)."""
    n = len(x)
    diag = np.empty(n)
    upper = np.zeros(n)
    lower = np.zeros(n)
    diag[1:-1] = 2.0 * (dx[:-1] + dx[1:])
    upper[1:-1] = dx[:-1]
    lower[1:-1] = dx[1:]
    b = np.empty((n, slope.shape[1]))
    b[1:-1] = 3.0 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    d0 = x[2] - x[0]
    diag[0], upper[0] = dx[1], d0
    b[0] = ((dx[0] + 2.0 * d0) * dx[1] * slope[0] + dx[0] ** 2 * slope[1]) / d0
    d1 = x[-1] - x[-3]
    diag[-1], lower[-1] = dx[-2], d1
    b[-1] = (dx[-1] ** 2 * slope[-2] + (2.0 * d1 + dx[-1]) * dx[-2] * slope[-1]) / d1
    # forward elimination (scalars in Python floats, the right-hand sides as rows)
    dg = diag.tolist()
    up = upper.tolist()
    lo = lower.tolist()
    for i in range(1, n):
        m = lo[i] / dg[i - 1]
        dg[i] -= m * up[i - 1]
        b[i] -= m * b[i - 1]
    s = np.empty_like(b)
    s[-1] = b[-1] / dg[-1]
    for i in range(n - 2, -1, -1):
        s[i] = (b[i] - up[i] * s[i + 1]) / dg[i]
    return s
