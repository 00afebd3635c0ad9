"""TOPP-RA's two passes with toppra's own stage solver, without its per-stage Python overhead.

toppra's ``TOPPRA.compute_parameterization`` runs, per grid point, a backward step (two stage LPs:
the controllable set) and a forward step (one LP: the greedy path acceleration); each step is a
Python method that allocates its objective vector, tests its inputs with numpy and logs, around
the Cython seidel LP. Measured on a random 7-joint piece on 100 grid points: 4.7 ms a solve, of
which the 297 LPs are 1.2 ms. :func:`lean_toppra_class` is toppra's ``TOPPRA`` with those two passes written as
plain loops: **the same LPs, with the same arguments, in the same order, and the same arithmetic
between them** (toppra 0.6's ``compute_controllable_sets`` and ``compute_parameterization``,
including its nudges of a numerically infeasible forward step), so the same path velocities bit
for bit (``tests/test_toppra_passes.py`` compares them with toppra's on random, torque-limited
and uncontrollable pieces). The constraints, their discretisation, the solver wrapper and the result's
interpretation stay toppra's.

It also takes a ``gate`` (``() -> bool``) asked every ``GATE_EVERY`` stages of both passes:
:class:`~manipplan.timing.prepare.GeometryRefused` when it says no (the piece's geometry was
refused meanwhile: its timing would be thrown away).
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from manipplan.timing.prepare import GeometryRefused

GATE_EVERY = 4  # stages between two polls of the gate (toppra solves 2 LPs a stage backwards, 1 forwards)

_log = logging.getLogger(__name__)


def _expected_interface(talgo: Any, sw_module: Any) -> bool:  # noqa: ANN401
    """Whether the installed toppra has the internals the lean passes use (toppra 0.6.x)."""
    cls = getattr(talgo, "TOPPRA", None)
    return (
        cls is not None
        and all(hasattr(cls, m) for m in ("compute_controllable_sets", "compute_parameterization", "_forward_step"))
        and hasattr(sw_module, "seidelWrapper")
    )


@functools.cache
def lean_toppra_class() -> type | None:
    """toppra's ``TOPPRA`` with the lean passes (None when the installed toppra is not the 0.6
    layout they follow: then toppra's own class is used)."""
    try:
        import toppra.algorithm as talgo
        import toppra.solverwrapper.cy_seidel_solverwrapper as cy
        from toppra.algorithm.algorithm import ParameterizationReturnCode
        from toppra.constants import MAX_TRIES, SMALL, TINY
    except ImportError:
        return None
    if not _expected_interface(talgo, cy):
        return None

    class LeanTOPPRA(talgo.TOPPRA):  # type: ignore[misc,name-defined]
        """toppra's TOPPRA; its two passes as plain loops (the same stage LPs; see the module)."""

        gate: Callable[[], bool] | None = None  # asked every GATE_EVERY stages (None: never)

        def compute_controllable_sets(self, sdmin: float, sdmax: float) -> np.ndarray:
            assert sdmin <= sdmax and 0 <= sdmin
            N = self._N
            lows = [0.0] * (N + 1)  # K[:, 0] and K[:, 1], as Python floats (the same doubles)
            highs = [0.0] * (N + 1)
            lo, hi = float(sdmin**2), float(sdmax**2)
            lows[N], highs[N] = lo, hi
            sw = self.solver_wrapper
            sw.setup_solver()
            solve = sw.solve_stagewise_optim
            g_upper = np.zeros(sw.get_no_vars())
            g_upper[0] = 1e-9
            g_upper[1] = -1
            g_lower = -g_upper
            nan = np.nan
            gate = self.gate
            for i in range(N - 1, -1, -1):
                if gate is not None and (N - i) % GATE_EVERY == 0 and not gate():
                    raise GeometryRefused
                # K[i] from K[i + 1] (lo, hi): the highest, then the lowest controllable x (toppra's
                # order: the seidel solver starts each LP from the constraints active in the last)
                x_upper = float(solve(i, None, g_upper, nan, nan, lo, hi)[1])
                lo, hi = float(solve(i, None, g_lower, nan, nan, lo, hi)[1]), x_upper
                if lo < 0:
                    lo = 0.0
                lows[i], highs[i] = lo, hi
                if lo != lo or hi != hi:  # NaN: this stage's controllable set cannot be computed
                    _log.warning("TOPP-RA: the controllable set at stage %d of %d cannot be computed", i, N + 1)
                    return np.column_stack([lows, highs])
            sw.close_solver()
            return np.column_stack([lows, highs])

        def compute_parameterization(self, sd_start: float, sd_end: float, return_data: bool = False) -> Any:  # noqa: ANN401
            import toppra.exceptions as exceptions

            if sd_end < 0 or sd_start < 0:
                raise exceptions.BadInputVelocities(
                    f"Negative path velocities: path velocities must be positive: ({sd_start}, {sd_end})"
                )
            K = self.compute_controllable_sets(sd_end, sd_end)
            if np.isnan(K).any():
                self._problem_data.return_code = ParameterizationReturnCode.FailUncontrollable
                return (None, None, None, K) if return_data else (None, None, None)
            self._problem_data.K = K
            x_start = sd_start**2
            if x_start + SMALL < K[0, 0] or K[0, 1] + SMALL < x_start:
                self._problem_data.return_code = ParameterizationReturnCode.FailUncontrollable
                return (None, None, None, K) if return_data else (None, None, None)
            sw = self.solver_wrapper
            N = sw.get_no_stages()
            deltas = np.asarray(sw.get_deltas(), dtype=float).tolist()
            nV = sw.get_no_vars()
            lows, highs = K[:, 0].tolist(), K[:, 1].tolist()
            xs = [0.0] * (N + 1)
            xs[0] = float(x_start)
            us = [0.0] * N
            v_vec = np.zeros((N, nV - 2))
            g_upper = np.zeros(nV)
            g_upper[1] = -1
            solve = sw.solve_stagewise_optim
            gate = self.gate
            tries = 0
            sw.setup_solver()
            i = 0
            n_steps = 0
            while i < self._N:
                n_steps += 1
                if gate is not None and n_steps % GATE_EVERY == 0 and not gate():
                    raise GeometryRefused
                x = xs[i]
                optim_res = None
                if x == x:  # toppra's forward step refuses a NaN velocity
                    g_upper[0] = -2 * deltas[i]
                    optim_res = solve(i, None, g_upper, x, x, lows[i + 1], highs[i + 1])
                u = float(optim_res[0]) if optim_res is not None else math.nan
                if u != u:
                    # toppra's remedy: the step is just infeasible numerically; lower x a little
                    if tries < MAX_TRIES:
                        xs[i] = max(x - TINY, 0.999 * x)
                        tries += 1
                    else:
                        xs[i + 1 :] = [math.nan] * (N - i)
                        break
                else:
                    tries = 0
                    us[i] = u
                    x_next = x + 2 * deltas[i] * u
                    x_next = max(x_next - TINY, 0.9999 * x_next)
                    xs[i + 1] = min(highs[i + 1], max(lows[i + 1], x_next))
                    if nV > 2:
                        v_vec[i] = optim_res[2:]  # type: ignore[index]
                    i += 1
            sw.close_solver()
            sd_vec = np.sqrt(np.array(xs))
            sdd_vec = np.array(us)
            self._problem_data.sd_vec = sd_vec
            self._problem_data.sdd_vec = sdd_vec
            if np.isnan(sd_vec).any():
                self._problem_data.return_code = ParameterizationReturnCode.ErrUnknown
            else:
                self._problem_data.return_code = ParameterizationReturnCode.Ok
            return (sdd_vec, sd_vec, v_vec, K) if return_data else (sdd_vec, sd_vec, v_vec)

    return LeanTOPPRA
