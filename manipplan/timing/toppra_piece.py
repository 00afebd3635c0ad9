"""toppra's problem for one rest-to-rest piece of the path (the TOPP-RA stage of
:mod:`manipplan.timing.topp`): toppra itself (imported lazily, without matplotlib or
scipy.interpolate), the kinematic constraints (cached per limit set) with the interior-point
constraint, and the solve of one piece."""

from __future__ import annotations

import functools
import time
from typing import Any

import numpy as np

from manipplan.errors import TimingError
from manipplan.timing.prepare import GeometryRefused, _Problem, _source_location
from manipplan.timing.spline import not_a_knot


@functools.cache
def _toppra() -> Any:  # noqa: ANN401
    """``toppra`` (imported without matplotlib and scipy.interpolate: start-up time), with its
    solver-availability probe answered once per process: every ``TOPPRA(...)`` asks
    ``toppra.solverwrapper.available_solvers``, which runs ``importlib.util.find_spec`` for
    qpoases and cvxpy (a search of ``sys.path``, ~0.4 ms a call); we always pick the seidel
    solver, and what is installed does not change while the process runs."""
    from .._lazy import import_toppra

    toppra = import_toppra()
    import toppra.solverwrapper as sw

    probe = sw.available_solvers
    if not getattr(probe, "_manipplan_cached", False):
        answer = tuple(probe(output_msg=False))

        def available_solvers(output_msg: bool = True) -> tuple[tuple[str, bool], ...]:
            if output_msg:
                print(answer)
            return answer

        available_solvers._manipplan_cached = True  # type: ignore[attr-defined]
        sw.available_solvers = available_solvers
    return toppra


_VEL_INTERIOR = tuple(np.arange(1, 8) / 8.0)  # interior fractions for the velocity rows

_ACC_INTERIOR = (1.0 / 3.0, 2.0 / 3.0)  # interior fractions for the acceleration rows

@functools.cache
def _interval_constraint_class() -> type:
    """A toppra LinearConstraint enforcing vel/acc limits at interior points of each interval."""
    _toppra()
    from toppra.constraint.linear_constraint import LinearConstraint

    class _IntervalKinematicConstraint(LinearConstraint):
        """Velocity and acceleration limits at interior points of every grid interval.

        With constant path acceleration u_i on [s_i, s_i+1], x(s) = x_i + 2 (s - s_i) u_i, so
        q'(s)^2 x(s) <= vmax^2 and |q'(s) u_i + q''(s) x(s)| <= amax are linear in (u_i, x_i).
        """

        def __init__(self, vmax: np.ndarray, amax: np.ndarray) -> None:
            super().__init__()
            self.vmax = np.asarray(vmax, dtype=float)
            self.amax = np.asarray(amax, dtype=float)
            self.dof = len(self.vmax)
            self.identical = True
            self._format_string = "    Interior velocity/acceleration limits\n"

        def compute_constraint_params(
            self, path: Any, gridpoints: np.ndarray, *args: Any, **kwargs: Any
        ):  # noqa: ANN202
            g = np.asarray(gridpoints, dtype=float)
            n_int = len(g) - 1
            n = self.dof
            d = np.diff(g)
            fv = np.asarray(_VEL_INTERIOR)
            fa = np.asarray(_ACC_INTERIOR)
            sv = g[:-1, None] + d[:, None] * fv[None, :]
            dq2 = path(sv.ravel(), 1).reshape(n_int, len(fv), n) ** 2
            hv = 2.0 * (sv - g[:-1, None])
            a_v = (dq2 * hv[:, :, None]).reshape(n_int, -1)
            b_v = dq2.reshape(n_int, -1)
            sa = g[:-1, None] + d[:, None] * fa[None, :]
            dq = path(sa.ravel(), 1).reshape(n_int, len(fa), n)
            ddq = path(sa.ravel(), 2).reshape(n_int, len(fa), n)
            ha = 2.0 * (sa - g[:-1, None])
            a_a = (dq + ddq * ha[:, :, None]).reshape(n_int, -1)
            b_a = ddq.reshape(n_int, -1)
            a = np.hstack([a_v, a_a, -a_a])
            b = np.hstack([b_v, b_a, -b_a])
            a = np.vstack([a, np.zeros((1, a.shape[1]))])  # the last grid point has no interval
            b = np.vstack([b, np.zeros((1, b.shape[1]))])
            c = np.zeros_like(a)
            gvec = np.concatenate(
                [
                    np.tile(self.vmax**2, len(fv)),
                    np.tile(self.amax, len(fa)),
                    np.tile(self.amax, len(fa)),
                ]
            )
            F = np.eye(len(gvec))
            return a, b, c, F, gvec, None, None

    return _IntervalKinematicConstraint


def _kinematic_constraints(prob: _Problem) -> list[Any]:
    """toppra's velocity + acceleration constraints and the interior-point constraint.

    They depend only on the limits (the path and grid come in ``compute_constraint_params``),
    so they are cached per limit set: a robot's limits rarely change between calls, and each
    toppra constraint formats its limits into a string on construction (~0.7 ms for the two).
    """
    return list(
        _cached_kinematic_constraints(prob.vlim.tobytes(), prob.alim.tobytes(), len(prob.vlim))
    )


@functools.lru_cache(maxsize=32)
def _cached_kinematic_constraints(vbytes: bytes, abytes: bytes, n: int) -> tuple[Any, ...]:
    _toppra()
    import toppra.constraint as tcon

    vlim = np.frombuffer(vbytes, dtype=float, count=n).copy()
    alim = np.frombuffer(abytes, dtype=float, count=n).copy()
    return (
        tcon.JointVelocityConstraint(vlim),
        tcon.JointAccelerationConstraint(
            alim, discretization_scheme=tcon.DiscretizationType.Interpolation
        ),
        _interval_constraint_class()(vlim, alim),
    )


def _algorithm_class() -> type:
    """toppra's TOPPRA with its two passes as plain loops (:mod:`.toppra_passes`: the same stage
    LPs, the same result), or toppra's own class where its layout is not the one they follow."""
    from .toppra_passes import lean_toppra_class

    lean = lean_toppra_class()
    if lean is not None:
        return lean
    import toppra.algorithm as talgo

    return talgo.TOPPRA


def _failed(prob: _Problem, a: int, b: int, exc: Exception) -> TimingError:
    return TimingError(
        f"TOPP-RA failed on the path {_source_location(prob, float(prob.s_knots[a]))} .. "
        f"{_source_location(prob, float(prob.s_knots[b]))}: {exc}"
    )


def _solve_piece(
    prob: _Problem,
    a: int,
    b: int,
    grid: np.ndarray,
    effort_scale: float,
    kinematic: list[Any],
) -> tuple[np.ndarray, Any, float]:
    """TOPP-RA from rest to rest over knots a..b on ``grid``: (sd at grid, spline, wall time).
    Raises GeometryRefused when ``prob.gate`` says no: asked once the constraints are set up on
    the grid, then every few stages of TOPP-RA's passes (:mod:`.toppra_passes`)."""
    _toppra()
    import toppra.constraint as tcon

    t0 = time.perf_counter()
    try:
        path = not_a_knot(prob.s_knots[a : b + 1], prob.knots[a : b + 1])  # toppra's default spline
        constraints = list(kinematic)
        if prob.torque_fn is not None and prob.effort is not None:
            e = prob.effort * effort_scale
            fn = prob.torque_fn
            constraints.append(
                tcon.JointTorqueConstraint(
                    lambda q, qd, qdd: np.asarray(fn(q, qd, qdd), dtype=float).reshape(-1),
                    np.column_stack([-e, e]),
                    np.zeros(len(e)),
                    discretization_scheme=tcon.DiscretizationType.Interpolation,
                )
            )
        inst = _algorithm_class()(  # the constraints' parameters on the grid are computed here
            constraints,
            path,
            gridpoints=grid,
            solver_wrapper="seidel",
            parametrizer="ParametrizeConstAccel",
        )
    except TimingError:
        raise
    except Exception as exc:
        raise _failed(prob, a, b, exc) from exc
    if prob.gate is not None:
        if not prob.gate():
            raise GeometryRefused
        inst.gate = prob.gate  # polled in the passes (ignored by toppra's own class)
    try:
        _, sd, _, K = inst.compute_parameterization(0.0, 0.0, return_data=True)
    except (TimingError, GeometryRefused):
        raise
    except Exception as exc:
        raise _failed(prob, a, b, exc) from exc
    elapsed = time.perf_counter() - t0
    code = inst.problem_data.return_code
    if sd is None or not np.all(np.isfinite(sd)) or code.name != "Ok":
        where = ""
        if K is not None and np.isnan(K).any():
            i = min(int(np.flatnonzero(np.isnan(K).any(axis=1)).max()), len(grid) - 1)
            where = f"; no feasible path velocity at s={grid[i]:.4f} rad, " + _source_location(
                prob, float(grid[i])
            )
        raise TimingError(
            f"TOPP-RA could not parameterize the path ({code}){where}. Check that the limits are "
            "positive and, with torque limits, that the robot can hold and move every pose"
        )
    sd = np.asarray(sd, dtype=float)
    if np.any(sd < -1e-9):
        raise TimingError(f"TOPP-RA returned negative path velocities (min {sd.min():.3g})")
    sd = np.maximum(sd, 0.0)
    sd[0] = 0.0
    sd[-1] = 0.0
    return sd, path, elapsed
