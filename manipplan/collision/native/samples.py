"""The library's per-sample kernels (``mpn_samples.hpp``; no model needed): a TOPP-RA
trajectory's samples (:func:`sample_timed`, the values of ``Trajectory.path_state`` and
``_at_state`` to the bit). Used only where this process has already loaded the library
(:func:`loaded`: the compiled checker loads it), so timing a trajectory never starts a build or
imports coal for it; ``MANIPPLAN_NATIVE_SAMPLES=0`` turns it off (numpy then)."""

from __future__ import annotations

import ctypes
import os

import numpy as np


class SamplesUnavailable(RuntimeError):
    """The library refused the call (its message says why)."""


def loaded() -> ctypes.CDLL | None:
    """The library when this process has loaded it and the kernels are on, else None (never
    loads or builds it)."""
    from . import _STATE

    lib = _STATE.get("lib")
    if lib is None or os.environ.get("MANIPPLAN_NATIVE_SAMPLES", "").strip() == "0":
        return None
    return lib  # type: ignore[return-value]


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _ok(lib: ctypes.CDLL, r: int) -> None:
    if r < 0:
        raise SamplesUnavailable(lib.mpn_last_error().decode(errors="replace"))


def sample_timed(lib: ctypes.CDLL, t_grid: np.ndarray, sd: np.ndarray, u: np.ndarray, grid: np.ndarray,
                 c: np.ndarray, x: np.ndarray, ts: np.ndarray, duration: float,
                 positions: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    """``(s, q, qd, qdd)`` at the times ``ts`` (M,) of the trajectory with grid times ``t_grid``,
    path velocities ``sd``, interval accelerations ``u`` and grid points ``grid`` on the piecewise
    cubic ``c`` (4, K, n) / ``x`` (K + 1,) (``q`` None unless ``positions``)."""
    tg, sdv, uu, g = _f64(t_grid), _f64(sd), _f64(u), _f64(grid)
    cc, xx, tt = _f64(c), _f64(x), _f64(ts).reshape(-1)
    N, (_, K, n), M = len(g), cc.shape, len(tt)
    if not (len(tg) == len(sdv) == N and len(uu) == N - 1 and len(xx) == K + 1):
        raise ValueError(f"sample_timed: inconsistent sizes: grid {N}, times {len(tg)}, sd {len(sdv)}, u {len(uu)}, "
                         f"breakpoints {len(xx)} for {K} pieces")
    s = np.empty(M)
    q = np.empty((M, n)) if positions else None
    qd, qdd = np.empty((M, n)), np.empty((M, n))
    _ok(lib, lib.mpn_sample_timed(tg.ctypes.data, sdv.ctypes.data, uu.ctypes.data, g.ctypes.data, N,
                                  cc.ctypes.data, xx.ctypes.data, K, n, tt.ctypes.data, M, float(duration),
                                  int(positions), s.ctypes.data, q.ctypes.data if q is not None else None,
                                  qd.ctypes.data, qdd.ctypes.data))
    return s, q, qd, qdd
