"""Sampled trajectories: the shared sampling/CSV behaviour and the TOPP-RA :class:`Trajectory`."""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from manipplan.errors import TimingError
from manipplan.timing.spline import PiecewiseCubic

if TYPE_CHECKING:
    from manipplan.timing.limits import LimitReport


class TimedPath(Protocol):
    """What :func:`check_limits` needs: a duration, joint names and ``sample(t)``."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def duration(self) -> float: ...

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def sample_uniform(
        self, rate_hz: float = 1000.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...


def _samples_library() -> Any:  # noqa: ANN401 - ctypes.CDLL | None
    """The compiled library for the trajectory's samples when this process has loaded it (the
    compiled checker loads it), else None: timing alone never imports or builds it."""
    if "manipplan.collision.native" not in sys.modules:
        return None
    from manipplan.collision.native.samples import loaded

    return loaded()


def _uniform_times(duration: float, rate_hz: float) -> np.ndarray:
    """Times 0, 1/rate, 2/rate, ... plus ``duration`` itself (so the end state is included)."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise TimingError(f"rate_hz must be a finite number > 0, got {rate_hz!r}")
    if duration <= 0.0:
        return np.zeros(1)
    dt = 1.0 / rate_hz
    t = np.arange(0.0, duration, dt)
    if duration - t[-1] > 1e-9 * max(1.0, duration):
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


class _SampledMixin:
    """``sample_uniform`` and ``to_csv`` on top of ``sample``, ``duration`` and ``joint_names``."""

    joint_names: tuple[str, ...]
    duration: float

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample_uniform(
        self, rate_hz: float = 1000.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample at ``rate_hz`` from 0 to ``duration`` inclusive: ``(t, q, qd, qdd)``, (M,), (M, n)."""
        t = _uniform_times(self.duration, rate_hz)
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd

    def to_csv(self, path: str | Path, rate_hz: float = 1000.0) -> Path:
        """Write ``t,q_<name>...,qd_<name>...,qdd_<name>...`` rows sampled at ``rate_hz``."""
        t, q, qd, qdd = self.sample_uniform(rate_hz)
        names = self.joint_names
        header = ",".join(
            ["t"]
            + [f"q_{n}" for n in names]
            + [f"qd_{n}" for n in names]
            + [f"qdd_{n}" for n in names]
        )
        out = Path(path)
        data = np.column_stack([t, q, qd, qdd])
        np.savetxt(out, data, delimiter=",", header=header, comments="", fmt="%.10g")
        return out


def _as_times(t: float | np.ndarray) -> tuple[np.ndarray, bool]:
    arr = np.asarray(t, dtype=float)
    scalar = arr.ndim == 0
    arr = np.atleast_1d(arr)
    if arr.ndim != 1:
        raise TimingError(
            f"sample(t) takes a scalar or a 1-D array of times, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise TimingError("sample(t): times must be finite (got NaN or inf)")
    return arr, scalar


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False, kw_only=True)
class Trajectory(_SampledMixin):
    """A time-parameterized joint trajectory: cubic spline path ``q(s)`` + TOPP-RA profile ``s(t)``.

    Between grid points the path acceleration is constant (toppra's ``ParametrizeConstAccel``), so
    ``qd = q'(s) sd`` and ``qdd = q''(s) sd**2 + q'(s) sdd`` are continuous in velocity. Before 0
    and after ``duration`` the robot is at rest at the end waypoints (``qd = qdd = 0``).
    """

    joint_names: tuple[str, ...]
    waypoints: np.ndarray  # (K, n) [rad] spline knots (input path, de-duplicated, densified)
    source_waypoints: np.ndarray  # (N, n) [rad] the path given to retime
    waypoint_s: np.ndarray  # (K,) [rad] arc-length parameter of each knot
    waypoint_source_index: np.ndarray  # (K,) float: position of each knot on the source path
    waypoint_stops: np.ndarray  # (K,) bool: the trajectory comes to rest at this knot
    gridpoints: np.ndarray  # (G,) [rad] TOPP-RA grid (path parameter s)
    sd: np.ndarray  # (G,) [1/s] path velocity at the grid points
    velocity_limits: np.ndarray  # (n,) [rad/s] limits it was timed for (after scaling)
    acceleration_limits: np.ndarray  # (n,) [rad/s^2]
    effort_limits: np.ndarray | None = None  # (n,) [N m] if a torque constraint was used
    limit_repairs: int = 0  # repairs needed to satisfy the limits at the sample rate
    path_repairs: int = 0  # densification passes needed by retime_validated
    inserted_waypoints: int = 0  # waypoints inserted by those passes
    limits: LimitReport | None = None  # validation report at options.sample_rate_hz
    solve_time_s: float = 0.0  # [s] wall time of the TOPP-RA solves (all attempts)
    method: str = "toppra"
    _spline: Any = field(default=None, repr=False)
    _t: np.ndarray = field(init=False, repr=False)
    _u: np.ndarray = field(init=False, repr=False)
    # samples at a rate: rate_hz -> (t, s, q or None, qd, qdd), read-only (uniform_samples); and
    # ("peak", rate_hz, ...) -> a limit check's peaks of them (limits._shared_peak)
    _samples: dict[Any, tuple[Any, ...]] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "waypoint_stops", np.array(self.waypoint_stops, dtype=bool))
        self.waypoint_stops.setflags(write=False)
        for name in (
            "waypoints",
            "source_waypoints",
            "waypoint_s",
            "waypoint_source_index",
            "gridpoints",
            "sd",
            "velocity_limits",
            "acceleration_limits",
        ):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        if self.effort_limits is not None:
            object.__setattr__(self, "effort_limits", _readonly(self.effort_limits))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        s, v = self.gridpoints, self.sd
        if len(s) < 2:
            object.__setattr__(self, "_t", _readonly(np.zeros(max(len(s), 1))))
            object.__setattr__(self, "_u", _readonly(np.zeros(0)))
            return
        ds = np.diff(s)
        vsum = v[:-1] + v[1:]
        if np.any(vsum <= 1e-12) or not np.all(np.isfinite(v)):
            raise TimingError(
                "TOPP-RA returned a path velocity of zero inside the path (or non-finite); "
                "the path cannot be traversed under these limits"
            )
        dt = 2.0 * ds / vsum
        t = np.concatenate([[0.0], np.cumsum(dt)])
        u = 0.5 * (v[1:] ** 2 - v[:-1] ** 2) / ds
        object.__setattr__(self, "_t", _readonly(t))
        object.__setattr__(self, "_u", _readonly(u))

    def __repr__(self) -> str:
        return (
            f"Trajectory(dof={len(self.joint_names)}, duration={self.duration:.4f} s, "
            f"waypoints={len(self.waypoints)}, grid={len(self.gridpoints)}, "
            f"limit_repairs={self.limit_repairs}, path_repairs={self.path_repairs})"
        )

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def duration(self) -> float:  # type: ignore[override]
        """Total time [s]."""
        return float(self._t[-1])

    @property
    def waypoint_times(self) -> np.ndarray:
        """(K,) [s] time at which the trajectory passes each knot of :attr:`waypoints`."""
        if len(self.gridpoints) < 2:
            return np.zeros(len(self.waypoints))
        idx = np.searchsorted(self.gridpoints, self.waypoint_s)
        idx = np.clip(idx, 0, len(self._t) - 1)
        return self._t[idx].copy()

    @property
    def stop_source_indices(self) -> tuple[int, ...]:
        """Indices of the source waypoints where the trajectory comes to rest (ends included)."""
        idx = self.waypoint_source_index[self.waypoint_stops]
        return tuple(int(round(i)) for i in idx)

    def path_state(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path parameter ``s`` [rad], ``sd`` [1/s] and ``sdd`` [1/s^2] at times ``t`` (clamped)."""
        ts, _ = _as_times(t)
        if len(self.gridpoints) < 2:
            z = np.zeros_like(ts)
            return z, z.copy(), z.copy()
        inside = (ts >= 0.0) & (ts <= self.duration)
        tc = np.clip(ts, 0.0, self.duration)
        i = np.clip(np.searchsorted(self._t, tc, side="right") - 1, 0, len(self._u) - 1)
        dt = tc - self._t[i]
        u = self._u[i]
        sd = np.maximum(self.sd[i] + u * dt, 0.0)
        s = self.gridpoints[i] + self.sd[i] * dt + 0.5 * u * dt * dt
        s = np.clip(s, self.gridpoints[i], self.gridpoints[i + 1])
        sd = np.where(inside, sd, 0.0)
        u = np.where(inside, u, 0.0)
        return s, sd, u

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at ``t`` [s]: shapes (n,) for a scalar, (M, n) for an array."""
        ts, scalar = _as_times(t)
        out = self._sample(ts, positions=True)
        if scalar:
            return out[0][0], out[1][0], out[2][0]  # type: ignore[index]
        return out  # type: ignore[return-value]

    def _sample(
        self, ts: np.ndarray, *, positions: bool
    ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """Vectorized evaluation; skips q(s) when ``positions`` is False (the limit check)."""
        n = self.dof
        if len(self.gridpoints) < 2 or self._spline is None:
            q = np.tile(self.waypoints[0], (len(ts), 1))
            z = np.zeros((len(ts), n))
            return q, z, z.copy()
        return self._path_samples(ts, positions=positions)[1:]

    def _path_samples(
        self, ts: np.ndarray, *, positions: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
        """``(s, q, qd, qdd)`` at the times ``ts`` (a spline and two grid points needed): the values
        of :meth:`path_state` and :meth:`_at_state`, in one pass of the compiled library when this
        process has loaded it (``mpn_sample_timed``: the same arithmetic, the same values)."""
        sp = self._spline
        lib = _samples_library() if isinstance(sp, PiecewiseCubic) else None
        if lib is not None:
            from manipplan.collision.native.samples import SamplesUnavailable, sample_timed

            try:
                return sample_timed(lib, self._t, self.sd, self._u, self.gridpoints, sp.c, sp.x, ts, self.duration,
                                    positions)
            except SamplesUnavailable:  # pragma: no cover - sizes checked above; numpy answers alike
                pass
        s, sd, u = self.path_state(ts)
        return (s, *self._at_state(s, sd, u, positions=positions))

    def _at_state(
        self, s: np.ndarray, sd: np.ndarray, u: np.ndarray, *, positions: bool
    ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at the path states ``s, sd, sdd = u`` (a spline is needed)."""
        sp = self._spline
        if isinstance(sp, PiecewiseCubic):  # q, q', q'' from one search and gather of the pieces
            pos, dq, ddq = sp.derivatives(s, positions)
        else:
            pos, dq, ddq = (sp(s) if positions else None), sp(s, 1), sp(s, 2)
        qd = dq * sd[:, None]
        qdd = ddq * (sd * sd)[:, None]
        qdd += dq * u[:, None]
        return pos, qd, qdd

    def uniform_samples(
        self, rate_hz: float, *, positions: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
        """``(t, q, qd, qdd)`` as :meth:`sample_uniform` gives them (``q`` None unless
        ``positions``), computed once per rate and shared, read-only, by every caller (the limit
        checks during and after retiming sample the same trajectory at the same rate)."""
        hit = self._samples.get(float(rate_hz))
        if hit is None:
            t = _uniform_times(self.duration, rate_hz)
            if len(self.gridpoints) < 2 or self._spline is None:
                hit = (t, None, *self._sample(t, positions=positions))
            else:
                hit = (t, *self._path_samples(t, positions=positions))
        elif positions and hit[2] is None:
            pos = self._spline(hit[1]) if hit[1] is not None else self._sample(hit[0], positions=True)[0]
            hit = (hit[0], hit[1], pos, hit[3], hit[4])
        else:
            return hit[0], hit[2], hit[3], hit[4]
        for a in hit:
            if isinstance(a, np.ndarray):
                a.setflags(write=False)
        self._samples[float(rate_hz)] = hit
        return hit[0], hit[2], hit[3], hit[4]

    def with_info(self, **changes: Any) -> Trajectory:  # noqa: ANN401
        """A copy with ``changes`` to the fields that do not change the motion (``limits``,
        ``limit_repairs``, ``path_repairs``, ``inserted_waypoints``, ``solve_time_s``), sharing
        its samples (:meth:`uniform_samples`)."""
        bad = set(changes) - {"limits", "limit_repairs", "path_repairs", "inserted_waypoints", "solve_time_s"}
        if bad:
            raise TypeError(f"with_info: {sorted(bad)} change the motion; use dataclasses.replace")
        out = dataclasses.replace(self, **changes)
        object.__setattr__(out, "_samples", self._samples)
        return out

    def path_geometry(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q(s)``, ``q'(s)``, ``q''(s)`` of the geometric path (piecewise cubic), (M, n) each."""
        s = np.asarray(s, dtype=float).reshape(-1)
        sp = self._spline
        if sp is None:
            q = np.tile(self.waypoints[0], (len(s), 1))
            return q, np.zeros_like(q), np.zeros_like(q)
        return sp(s), sp(s, 1), sp(s, 2)

    def source_index_at(self, t: float | np.ndarray) -> np.ndarray:
        """Position on the source path at time ``t``: ``i + f`` = between source waypoints i, i+1."""
        s, _, _ = self.path_state(t)
        return np.interp(s, self.waypoint_s, self.waypoint_source_index)

    def time_scaled(self, factor: float) -> Trajectory:
        """The same path ``factor`` times slower (velocities / factor, accelerations / factor**2)."""
        if not (math.isfinite(factor) and factor > 0):
            raise TimingError(f"time scale factor must be finite and > 0, got {factor!r}")
        return dataclasses.replace(self, sd=self.sd / factor, limits=None)

