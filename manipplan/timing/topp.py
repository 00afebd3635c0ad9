"""TOPP-RA retiming: the toppra problem per rest-to-rest piece (:mod:`.toppra_piece`), validation and bounded repairs.

toppra is imported lazily and without matplotlib or scipy.interpolate (:mod:`manipplan._lazy`);
the geometric path is :class:`~manipplan.timing.spline.PiecewiseCubic` (numpy), which toppra
evaluates directly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from manipplan._arrays import median
from manipplan.errors import TimingError
from manipplan.timing.limits import LimitReport, _torques, check_limits
from manipplan.timing.options import TimingOptions, TorqueFn
from manipplan.timing.prepare import (
    GeometryRefused,
    _make_grid,
    _pieces,
    _prepare,
    _Problem,
    _refine_grid,
    _source_location,
)
from manipplan.timing.spline import PiecewiseCubic, not_a_knot
from manipplan.timing.toppra_piece import _kinematic_constraints, _solve_piece
from manipplan.timing.trajectory import Trajectory
from manipplan.timing.trapezoid import trapezoidal


def _trivial(prob: _Problem) -> Trajectory:
    return Trajectory(
        joint_names=prob.names,
        waypoints=prob.knots[:1],
        source_waypoints=prob.source,
        waypoint_s=np.zeros(1),
        waypoint_source_index=prob.knot_source_index[:1],
        waypoint_stops=np.ones(1, dtype=bool),
        gridpoints=np.zeros(1),
        sd=np.zeros(1),
        velocity_limits=prob.vlim,
        acceleration_limits=prob.alim,
        effort_limits=prob.effort,
    )


def _static_torque_check(prob: _Problem, grid: np.ndarray) -> None:
    """Raise if some pose on the path cannot even be held at rest under the effort limits."""
    assert prob.torque_fn is not None and prob.effort is not None
    q = np.empty((len(grid), prob.knots.shape[1]))
    for a, b in _pieces(prob.knot_stop):
        sel = (grid >= prob.s_knots[a]) & (grid <= prob.s_knots[b])
        q[sel] = not_a_knot(prob.s_knots[a : b + 1], prob.knots[a : b + 1])(grid[sel])
    z = np.zeros_like(q)
    tau = _torques(prob.torque_fn, q, z, z)
    ratio = np.abs(tau) / prob.effort[None, :]
    if np.any(ratio > 1.0):
        k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        raise TimingError(
            f"joint '{prob.names[j]}' needs |tau|={abs(tau[k, j]):.4g} N m just to hold the pose "
            f"{_source_location(prob, float(grid[k]))} (s={grid[k]:.4f} rad), above its effort limit "
            f"{prob.effort[j]:.4g} N m; no timing can satisfy the torque limits"
        )


def _check(prob: _Problem, traj: Trajectory) -> LimitReport:
    o = prob.opts
    return check_limits(
        traj,
        prob.vlim,
        prob.alim,
        rate_hz=o.sample_rate_hz,
        torque_fn=prob.torque_fn,
        effort_max=prob.effort,
        velocity_tolerance=o.velocity_tolerance,
        acceleration_tolerance=o.acceleration_tolerance,
        torque_tolerance=o.torque_tolerance,
    )


def _assemble(
    prob: _Problem,
    grids: list[np.ndarray],
    sds: list[np.ndarray],
    splines: list[Any],
    **extra: Any,
) -> Trajectory:
    """One Trajectory from rest-to-rest pieces (shared grid point, sd = 0, at each stop)."""
    grid = np.concatenate([grids[0]] + [g[1:] for g in grids[1:]])
    sd = np.concatenate([sds[0]] + [v[1:] for v in sds[1:]])
    spline = PiecewiseCubic.join(splines)
    return Trajectory(
        joint_names=prob.names,
        waypoints=prob.knots,
        source_waypoints=prob.source,
        waypoint_s=prob.s_knots,
        waypoint_source_index=prob.knot_source_index,
        waypoint_stops=prob.knot_stop,
        gridpoints=grid,
        sd=sd,
        velocity_limits=prob.vlim,
        acceleration_limits=prob.alim,
        effort_limits=prob.effort,
        _spline=spline,
        **extra,
    )


def _piece_ratios(
    prob: _Problem, traj: Trajectory, piece_end_s: np.ndarray, with_torque: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-piece peak velocity, acceleration and torque utilisation at the validation rate."""
    t, q, qd, qdd = traj.sample_uniform(prob.opts.sample_rate_hz)
    s, _, _ = traj.path_state(t)
    piece = np.clip(np.searchsorted(piece_end_s, s, side="left"), 0, len(piece_end_s) - 1)
    vr = np.max(np.abs(qd) / prob.vlim[None, :], axis=1)
    ar = np.max(np.abs(qdd) / prob.alim[None, :], axis=1)
    if with_torque and prob.torque_fn is not None and prob.effort is not None:
        tr = np.max(np.abs(_torques(prob.torque_fn, q, qd, qdd)) / prob.effort[None, :], axis=1)
    else:
        tr = np.zeros(len(t))
    P = len(piece_end_s)
    out = np.zeros((3, P))
    for k, r in enumerate((vr, ar, tr)):
        np.maximum.at(out[k], piece, r)
    return out[0], out[1], out[2]


def _retime_problem(prob: _Problem) -> Trajectory:
    """Retime; where a piece loses to stop-and-go, also time it stopping at its waypoints.

    A piece whose TOPP-RA time exceeds the trapezoidal baseline on its waypoints is a candidate;
    it is re-solved as straight rest-to-rest segments (with the same constraints, torque
    included) and the faster of the two versions is kept, piece by piece.
    """
    memo: dict[tuple[int, int], tuple[Any, ...]] = {}
    traj = _retime_once(prob, memo)
    if not prob.opts.trapezoidal_fallback or len(prob.knots) < 2:
        return traj
    src = prob.knot_source_index
    on_waypoint = np.isclose(src, np.round(src), rtol=0.0, atol=1e-9)
    t1 = traj.waypoint_times
    candidates = []
    for a, b in _pieces(prob.knot_stop):
        if not (on_waypoint[a + 1 : b] & ~prob.knot_stop[a + 1 : b]).any():
            continue
        i0, i1 = int(round(src[a])), int(round(src[b]))
        if t1[b] - t1[a] > trapezoidal(prob.source[i0 : i1 + 1], prob.vlim, prob.alim).duration:
            candidates.append((a, b))
    if not candidates:
        return traj
    split = prob.knot_stop.copy()
    for a, b in candidates:
        split[a + 1 : b] |= on_waypoint[a + 1 : b]
    again = _retime_once(dataclasses.replace(prob, knot_stop=split), memo)  # reuses other pieces
    t2 = again.waypoint_times
    keep = [(a, b) for a, b in candidates if t2[b] - t2[a] < t1[b] - t1[a]]
    if len(keep) == len(candidates):
        best = again
    elif not keep:
        return traj
    else:
        chosen = prob.knot_stop.copy()
        for a, b in keep:
            chosen[a + 1 : b] |= on_waypoint[a + 1 : b]
        best = _retime_once(dataclasses.replace(prob, knot_stop=chosen), memo)  # all cached
    return best.with_info(
        limit_repairs=best.limit_repairs + traj.limit_repairs,
        solve_time_s=best.solve_time_s + traj.solve_time_s,
    )


def _stall(sd: np.ndarray) -> int | None:
    """Index of a grid point inside a piece where TOPP-RA all but stops (a coarse-grid artefact:
    e.g. a 1 m long last interval it can only enter at 1e-4 1/s, which takes hours), or None."""
    inner = sd[1:-1]
    if len(inner) == 0:
        return None
    bad = np.flatnonzero(inner < 1e-2 * median(inner))
    return int(bad[0]) + 1 if len(bad) else None


@dataclasses.dataclass
class _Pieces:
    """The rest-to-rest pieces of one retiming and their state: grid, TOPP-RA solution (sd,
    spline; None: to solve), time scale and effort scale per piece; repairs done, solve time."""

    ranges: list[tuple[int, int]]  # knot index ranges (a, b)
    grids: list[np.ndarray]
    sols: list[tuple[np.ndarray, Any] | None]
    scales: np.ndarray
    effort_scales: np.ndarray
    end_s: np.ndarray  # (P,) path parameter at the end of each piece
    repairs: int = 0
    solve_time: float = 0.0


def _initial_pieces(prob: _Problem, memo: dict[tuple[int, int], tuple[Any, ...]]) -> _Pieces:
    """The pieces of ``prob`` on their initial grids (those found in ``memo`` as solved there)."""
    opts = prob.opts
    ranges = _pieces(prob.knot_stop)
    total_len = float(prob.s_knots[-1])
    grids: list[np.ndarray] = []
    for a, b in ranges:
        want = None
        if opts.grid_points is not None:
            frac = (prob.s_knots[b] - prob.s_knots[a]) / total_len
            want = max(1, int(round((opts.grid_points - 1) * frac)))
        grids.append(_make_grid(prob.s_knots[a : b + 1], opts, want))
    if prob.torque_fn is not None:
        _static_torque_check(prob, np.concatenate(grids))
    P = len(ranges)
    st = _Pieces(ranges=ranges, grids=grids, sols=[None] * P, scales=np.ones(P), effort_scales=np.ones(P),
                 end_s=np.array([prob.s_knots[b] for _, b in ranges]))
    for p, key in enumerate(ranges):
        if key in memo:
            st.grids[p], st.sols[p], st.scales[p], st.effort_scales[p] = memo[key]
    return st


def _solve_missing(prob: _Problem, st: _Pieces, kinematic: list[Any]) -> None:
    """TOPP-RA on every piece without a solution (its time scale reset to 1)."""
    for p, (a, b) in enumerate(st.ranges):
        if st.sols[p] is None:
            sd, spline, dt = _solve_piece(prob, a, b, st.grids[p], float(st.effort_scales[p]), kinematic)
            st.solve_time += dt
            st.sols[p] = (sd, spline)
            st.scales[p] = 1.0


def _refine_stalled(prob: _Problem, st: _Pieces) -> bool:
    """Refine the grid of every piece where TOPP-RA all but stops (True when there was one);
    raises :class:`TimingError` when the refinements are used up."""
    stalled = [(p, k) for p, sol in enumerate(st.sols) if sol is not None and (k := _stall(sol[0])) is not None]
    if not stalled:
        return False
    p, k = stalled[0]
    if st.repairs >= prob.opts.max_limit_repairs:
        s_k = float(st.grids[p][k])
        sol = st.sols[p]
        sd_k = float(sol[0][k]) if sol is not None else float("nan")
        raise TimingError(
            f"TOPP-RA nearly stops inside the path at s={s_k:.4f} rad, {_source_location(prob, s_k)} "
            f"(path velocity {sd_k:.3g} 1/s), still after {st.repairs} grid refinements; "
            "use more grid_points"
        )
    st.repairs += 1
    for p, _ in stalled:
        st.grids[p] = _refine_grid(st.grids[p])
        st.sols[p] = None
    return True


def _repair_limits(prob: _Problem, st: _Pieces, traj: Trajectory, report: LimitReport) -> None:
    """One repair of the limit violations in ``report``: a piece slightly over its velocity or
    acceleration limits is slowed down by its excess, any other violating piece re-solved on a
    finer grid (with a lower effort limit for a torque violation). Raises :class:`TimingError`
    when the repairs are used up."""
    opts = prob.opts
    if st.repairs >= opts.max_limit_repairs:
        raise TimingError(
            f"timed trajectory still violates a limit after {st.repairs} repair attempts: "
            f"{report.violations[0].describe()}"
        )
    st.repairs += 1
    last = st.repairs == opts.max_limit_repairs
    tol_v, tol_a, tol_t = opts.velocity_tolerance, opts.acceleration_tolerance, opts.torque_tolerance
    torque_bad = any(v.quantity == "torque" for v in report.violations)
    vr, ar, tr = _piece_ratios(prob, traj, st.end_s, torque_bad)
    for p in range(len(st.ranges)):
        v_bad, a_bad, t_bad = vr[p] > 1 + tol_v, ar[p] > 1 + tol_a, tr[p] > 1 + tol_t
        if not (v_bad or a_bad or t_bad):
            continue
        if not t_bad and (last or (vr[p] <= 1.02 and ar[p] <= 1.05)):
            # exact repair: slow this piece down by its excess (qd ~ 1/k, qdd ~ 1/k^2)
            st.scales[p] *= max(1.0, vr[p], math.sqrt(ar[p])) * (1.0 + 1e-6)
            continue
        st.grids[p] = _refine_grid(st.grids[p])  # re-solve on a finer grid
        if t_bad:
            st.effort_scales[p] *= max(0.5, 1.0 - 1.5 * (tr[p] - 1.0) - 0.002)
        st.sols[p] = None


def _retime_once(
    prob: _Problem, memo: dict[tuple[int, int], tuple[Any, ...]] | None = None
) -> Trajectory:
    """Solve every rest-to-rest piece, validate the whole, and (boundedly) repair violations.

    ``memo`` maps a piece's knot range to its final (grid, solution, scale, effort scale); pieces
    found there are reused, and the pieces of a successful result are stored.
    """
    if len(prob.knots) < 2:
        return _trivial(prob)
    memo = {} if memo is None else memo
    st = _initial_pieces(prob, memo)
    kinematic = _kinematic_constraints(prob)
    while True:
        _solve_missing(prob, st, kinematic)
        if _refine_stalled(prob, st):
            continue
        if prob.gate is not None and not prob.gate():
            raise GeometryRefused  # the geometry was refused meanwhile: its limit check is not spent
        done = [s for s in st.sols if s is not None]
        traj = _assemble(
            prob,
            st.grids,
            [sd / st.scales[p] for p, (sd, _) in enumerate(done)],
            [sp for _, sp in done],
            limit_repairs=st.repairs,
            solve_time_s=st.solve_time,
        )
        report = _check(prob, traj)
        if report.ok:
            for p, key in enumerate(st.ranges):
                memo[key] = (st.grids[p], st.sols[p], st.scales[p], st.effort_scales[p])
            return traj.with_info(limits=report)
        _repair_limits(prob, st, traj, report)


def retime(
    path: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    joint_names: Sequence[str],
    options: TimingOptions | None = None,
    torque_fn: TorqueFn | None = None,
    effort_max: np.ndarray | None = None,
) -> Trajectory:
    """Time-optimal trajectory through ``path`` (N, n) [rad] that starts and ends at rest.

    ``vmax`` [rad/s] and ``amax`` [rad/s^2] are per-joint (n,) limits (scaled by the options).
    With ``options.use_torque``, ``torque_fn(q, qd, qdd) -> tau`` (inverse dynamics, e.g. RNEA)
    and ``effort_max`` [N m] (n,) add ``|tau| <= effort_max``.

    The path is resampled (``options.max_knot_spacing``), split into rest-to-rest pieces at
    sharp corners (``options.stop_angle_deg``), and each piece timed with TOPP-RA. The result is
    validated at ``options.sample_rate_hz`` and repaired up to ``options.max_limit_repairs`` times;
    ``Trajectory.limit_repairs`` says how many were needed. A path of a single waypoint (or only
    duplicates of one) gives a trajectory of duration 0. Raises :class:`TimingError` on bad
    input, TOPP-RA failure or an unrepairable violation.
    """
    opts = TimingOptions() if options is None else options
    prob = _prepare(path, vmax, amax, joint_names, opts, torque_fn, effort_max)
    return _retime_problem(prob)
