"""Jerk-limited trajectories: a jerk-bounded time law on the (validated) TOPP-RA path.

The TOPP-RA profile ``s(t)`` has piecewise-constant path acceleration, so the joint acceleration
jumps (from rest to ~amax at t = 0, and between grid intervals): infinite jerk, which e.g.
Franka's controller rejects. :func:`jerk_limit` keeps the *geometric* path ``q(s)`` (so the
collision and position checks of the path still hold) and replaces the time law by

    s_f(t) = (1/T) * integral_{t - T/2}^{t + T/2} s(tau) d tau        (moving average, width T)

on every rest-to-rest piece, with ``s`` held at the piece's end values outside it. Then

* ``sd_f  = (s(t+T/2)  - s(t-T/2))  / T``  and ``sdd_f = (sd(t+T/2) - sd(t-T/2)) / T`` are
  continuous, ``sddd_f = (u(t+T/2) - u(t-T/2)) / T`` is bounded: the joint jerk
  ``q'(s) sddd + 3 q''(s) sd sdd + q'''(s) sd^3`` is finite everywhere;
* at both ends of a piece ``sd_f = sdd_f = 0``: the robot is at rest *with zero acceleration*;
* a piece gets ``T`` longer.

The filtered law can exceed the velocity/acceleration limits slightly where TOPP-RA rides them
(the average of a feasible profile is not feasible under position-dependent limits), and the
jerk bound depends on ``T``; a uniform time scaling ``t -> k t`` divides qd by k, qdd by k^2 and
the jerk by k^3 exactly, so for each candidate ``T`` the smallest ``k`` that satisfies all three
is computed from the peaks at the check rate, and the ``(T, k)`` with the shortest duration is
kept. Torque (when given) is then checked and ``k`` raised until it holds.

Why not ruckig: its free (community) version computes state-to-state profiles; trajectories
through intermediate waypoints are offloaded to a cloud API in that version. A state-to-state
profile between waypoints leaves the checked path, so it would need its own collision repair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from manipplan._arrays import unique_sorted
from manipplan.errors import TimingError
from manipplan.timing.limits import LimitReport, _torques, _vector
from manipplan.timing.options import TorqueFn
from manipplan.timing.trajectory import Trajectory, _as_times, _SampledMixin, _uniform_times

__all__ = ["JerkLimitedTrajectory", "jerk_limit"]

# candidate filter widths [s]; the best (shortest total duration) is kept
_WIDTHS = tuple(float(x) for x in np.geomspace(0.001, 2.0, 34))


@dataclass(frozen=True, eq=False, kw_only=True)
class JerkLimitedTrajectory(_SampledMixin):
    """The path of ``base`` with a jerk-bounded time law (see the module docstring).

    ``filter_time`` [s] is the moving-average width (in the base trajectory's time), ``time_scale``
    the uniform slow-down applied after it. Each rest-to-rest piece of ``base`` lasts
    ``time_scale * (T_piece + filter_time)``.
    """

    base: Trajectory
    filter_time: float  # [s]
    time_scale: float  # >= 1
    jerk_limits: np.ndarray  # (n,) [rad/s^3] it was limited for
    limits: LimitReport | None = None  # validation at the check rate (jerk included)
    method: str = "toppra+jerk"
    _piece_t: np.ndarray = field(init=False, repr=False)  # (P+1,) base times of the stops
    _S: np.ndarray = field(init=False, repr=False)  # (G,) integral of s(t) at the base grid times

    def __post_init__(self) -> None:
        if not (math.isfinite(self.filter_time) and self.filter_time > 0):
            raise TimingError(f"filter_time must be finite and > 0, got {self.filter_time!r}")
        if not (math.isfinite(self.time_scale) and self.time_scale > 0):
            raise TimingError(f"time_scale must be finite and > 0, got {self.time_scale!r}")
        b = self.base
        stops = b.waypoint_times[b.waypoint_stops] if len(b.gridpoints) >= 2 else np.zeros(1)
        stops = unique_sorted(np.concatenate([[0.0], stops, [b.duration]]))
        object.__setattr__(self, "_piece_t", stops)
        t, s, v, u = b._t, b.gridpoints, b.sd, b._u
        if len(t) >= 2:
            dt = np.diff(t)
            seg = s[:-1] * dt + v[:-1] * dt**2 / 2 + u * dt**3 / 6
            S = np.concatenate([[0.0], np.cumsum(seg)])
        else:
            S = np.zeros(len(t))
        object.__setattr__(self, "_S", S)
        object.__setattr__(self, "jerk_limits", np.asarray(self.jerk_limits, dtype=float))

    # -- forwarded from the base trajectory ---------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:  # type: ignore[override]
        return self.base.joint_names

    @property
    def dof(self) -> int:
        return self.base.dof

    @property
    def waypoints(self) -> np.ndarray:
        return self.base.waypoints

    @property
    def _spline(self) -> Any:  # noqa: ANN401
        """The geometric path q(s): the base trajectory's spline (what certification checks)."""
        return self.base._spline

    @property
    def source_waypoints(self) -> np.ndarray:
        return self.base.source_waypoints

    @property
    def velocity_limits(self) -> np.ndarray:
        return self.base.velocity_limits

    @property
    def acceleration_limits(self) -> np.ndarray:
        return self.base.acceleration_limits

    @property
    def effort_limits(self) -> np.ndarray | None:
        return self.base.effort_limits

    @property
    def limit_repairs(self) -> int:
        return self.base.limit_repairs

    @property
    def path_repairs(self) -> int:
        return self.base.path_repairs

    @property
    def inserted_waypoints(self) -> int:
        return self.base.inserted_waypoints

    @property
    def unlimited_duration(self) -> float:
        """[s] duration of the TOPP-RA trajectory without the jerk limit."""
        return self.base.duration

    @property
    def duration(self) -> float:  # type: ignore[override]
        """Total time [s]."""
        n_pieces = len(self._piece_t) - 1
        if self.base.duration <= 0.0:
            return 0.0
        return self.time_scale * (self.base.duration + n_pieces * self.filter_time)

    # -- the base time law, clamped per piece -------------------------------------------------
    def _base_state(self, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``S, s, sd, u`` of the base law at base times ``tb`` inside [0, duration]."""
        b = self.base
        t, g, v, u = b._t, b.gridpoints, b.sd, b._u
        i = np.clip(np.searchsorted(t, tb, side="right") - 1, 0, len(u) - 1)
        dt = tb - t[i]
        s = g[i] + v[i] * dt + 0.5 * u[i] * dt**2
        S = self._S[i] + g[i] * dt + v[i] * dt**2 / 2 + u[i] * dt**3 / 6
        sd = np.maximum(v[i] + u[i] * dt, 0.0)
        return S, s, sd, u[i]

    def _piece_state(
        self, tb: np.ndarray, ta: np.ndarray, te: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Base law on the piece [ta, te] extended at rest outside it: ``S - S(ta), s, sd, u``."""
        tc = np.clip(tb, ta, te)
        S, s, sd, u = self._base_state(tc)
        S0, _, _, _ = self._base_state(ta)
        S = S - S0 + s * (tb - tc)  # held at s(ta) / s(te) outside: S grows linearly
        inside = (tb > ta) & (tb < te)
        return S, s, np.where(inside, sd, 0.0), np.where(inside, u, 0.0)

    def path_state(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``s, sd, sdd, sddd`` of the filtered, scaled law at output times ``t`` (clamped)."""
        ts, _ = _as_times(t)
        k, T = self.time_scale, self.filter_time
        pt = self._piece_t
        if self.base.duration <= 0.0 or len(self.base.gridpoints) < 2:
            z = np.zeros_like(ts)
            return z, z.copy(), z.copy(), z.copy()
        n_p = len(pt) - 1
        out_start = k * (pt[:-1] + np.arange(n_p) * T)  # output start time of each piece
        tc = np.clip(ts, 0.0, self.duration)
        p = np.clip(np.searchsorted(out_start, tc, side="right") - 1, 0, n_p - 1)
        ta, te = pt[p], pt[p + 1]
        tau = tc / k - out_start[p] / k + ta - T / 2  # centre of the window in base time
        hi, lo = tau + T / 2, tau - T / 2
        S1, s1, v1, u1 = self._piece_state(hi, ta, te)
        S0, s0, v0, u0 = self._piece_state(lo, ta, te)
        s = (S1 - S0) / T
        sd = (s1 - s0) / T / k
        sdd = (v1 - v0) / T / k**2
        sddd = (u1 - u0) / T / k**3
        inside = (ts > 0.0) & (ts < self.duration)
        return s, np.where(inside, sd, 0.0), np.where(inside, sdd, 0.0), np.where(inside, sddd, 0.0)

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at ``t`` [s]: (n,) for a scalar, (M, n) for an array."""
        q, qd, qdd, _ = self.sample_with_jerk(t)
        return q, qd, qdd

    def sample_with_jerk(
        self, t: float | np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd, qddd)`` at ``t`` [s] (the jerk analytically, not by differences)."""
        ts, scalar = _as_times(t)
        sp = self.base._spline
        if sp is None or self.base.duration <= 0.0:
            q = np.tile(self.base.waypoints[0], (len(ts), 1))
            z = np.zeros_like(q)
            out = (q, z, z.copy(), z.copy())
        else:
            s, sd, sdd, sddd = self.path_state(ts)
            q, d1, d2, d3 = sp(s), sp(s, 1), sp(s, 2), sp(s, 3)
            qd = d1 * sd[:, None]
            qdd = d2 * (sd * sd)[:, None] + d1 * sdd[:, None]
            qddd = d3 * (sd**3)[:, None] + 3.0 * d2 * (sd * sdd)[:, None] + d1 * sddd[:, None]
            out = (q, qd, qdd, qddd)
        if scalar:
            return out[0][0], out[1][0], out[2][0], out[3][0]
        return out

    def source_index_at(self, t: float | np.ndarray) -> np.ndarray:
        """Position on the source path at time ``t`` (as :meth:`Trajectory.source_index_at`)."""
        s = self.path_state(t)[0]
        return np.interp(s, self.base.waypoint_s, self.base.waypoint_source_index)


def _peaks(
    traj: JerkLimitedTrajectory, rate_hz: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-joint peak |qd|, |qdd|, |qddd| at ``rate_hz`` (analytic jerk and 1/rate differences)."""
    t = _uniform_times(traj.duration, rate_hz)
    q, qd, qdd, j = traj.sample_with_jerk(t)
    jfd = np.abs(np.diff(qdd, axis=0)) / np.maximum(np.diff(t), 1e-12)[:, None]
    jp = np.max(np.abs(j), axis=0)
    if len(jfd):
        jp = np.maximum(jp, np.max(jfd, axis=0))
    return np.max(np.abs(qd), axis=0), np.max(np.abs(qdd), axis=0), jp, t


def jerk_limit(
    traj: Trajectory,
    jmax: Sequence[float] | np.ndarray,
    *,
    vmax: np.ndarray | None = None,
    amax: np.ndarray | None = None,
    rate_hz: float = 1000.0,
    torque_fn: TorqueFn | None = None,
    effort_max: np.ndarray | None = None,
    margin: float = 0.995,
    widths: Sequence[float] = _WIDTHS,
) -> JerkLimitedTrajectory:
    """A jerk-limited version of ``traj`` on the same geometric path (see the module docstring).

    ``vmax``/``amax`` default to the limits ``traj`` was timed for; ``jmax`` [rad/s^3] (n,).
    The result satisfies ``|qd| <= vmax``, ``|qdd| <= amax``, ``|qddd| <= jmax`` (analytic and
    1/rate finite differences; the time scale is chosen for ``margin * jmax``) at ``rate_hz``, starts and ends at rest with zero
    acceleration, and with ``torque_fn``/``effort_max`` also ``|tau| <= effort_max``.
    """
    if not isinstance(traj, Trajectory):
        raise TimingError(f"jerk_limit takes a TOPP-RA Trajectory, got {type(traj).__name__}")
    n = traj.dof
    j = _vector(jmax, n, "jmax", positive=True)
    v = traj.velocity_limits if vmax is None else _vector(vmax, n, "vmax", positive=True)
    a = traj.acceleration_limits if amax is None else _vector(amax, n, "amax", positive=True)
    if not (0.5 <= margin <= 1.0):
        raise TimingError(f"margin must be in [0.5, 1], got {margin!r}")
    if traj.duration <= 0.0:
        return JerkLimitedTrajectory(base=traj, filter_time=widths[0], time_scale=1.0, jerk_limits=j)
    best: tuple[float, float, float] | None = None  # (duration, T, k)
    for T in sorted(widths):
        cand = JerkLimitedTrajectory(base=traj, filter_time=float(T), time_scale=1.0, jerk_limits=j)
        if best is not None and cand.duration >= best[0]:
            break  # k >= 1: this and every wider filter is already slower than the best found
        pv, pa, pj, _ = _peaks(cand, rate_hz)
        k = max(
            1.0,
            float(np.max(pv / v)),
            math.sqrt(float(np.max(pa / a))),
            float(np.max(pj / (j * margin))) ** (1.0 / 3.0),
        )
        dur = cand.duration * k
        if best is None or dur < best[0]:
            best = (dur, float(T), k)
    assert best is not None
    _, T, k = best
    out = JerkLimitedTrajectory(base=traj, filter_time=T, time_scale=k, jerk_limits=j)
    # the time scale was computed from 1 kHz peaks of the unscaled law; re-sampling at the new
    # duration can land on slightly higher values: confirm, and slow down by the excess if needed
    for _ in range(6):
        pv, pa, pj, t = _peaks(out, rate_hz)
        ratio = max(
            float(np.max(pv / v)), math.sqrt(float(np.max(pa / a))), float(np.max(pj / j)) ** (1 / 3)
        )
        t_ratio = 0.0
        if torque_fn is not None and effort_max is not None:
            e = _vector(effort_max, n, "effort_max", positive=True)
            q, qd, qdd = out.sample(t)
            t_ratio = float(np.max(np.abs(_torques(torque_fn, q, qd, qdd)) / e[None, :]))
        if ratio <= 1.0 and t_ratio <= 1.0:
            return out
        grow = max(ratio, 1.0) * (1.0 + 1e-3)
        if t_ratio > 1.0:
            grow = max(grow, math.sqrt(t_ratio)) * 1.01
        out = JerkLimitedTrajectory(base=traj, filter_time=T, time_scale=out.time_scale * grow, jerk_limits=j)
    raise TimingError(
        "could not find a jerk-limited time law within the limits "
        f"(velocity/acceleration/jerk ratio {ratio:.3f}, torque ratio {t_ratio:.3f} after slowing down)"
    )

