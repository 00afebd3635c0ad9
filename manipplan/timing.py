"""Time parameterization of joint-space paths: TOPP-RA retiming, validation, trapezoidal baseline.

Everything here takes plain arrays and callables, so it works for any robot:

* :func:`retime` fits a cubic spline through the waypoints (parameterized by cumulative
  joint-space arc length) and computes the time-optimal velocity profile along it with TOPP-RA
  under joint velocity and acceleration limits, and optionally joint torque limits given by an
  inverse-dynamics callable ``torque_fn(q, qd, qdd) -> tau`` (e.g. Pinocchio's RNEA). The result is
  checked at ``sample_rate_hz`` and repaired a bounded number of times if a limit is exceeded.
* :func:`retime_validated` additionally checks the *timed* trajectory against a collision callback
  (the spline leaves the straight-line polyline the planner checked) and densifies the path where
  it must hug the polyline.
* :func:`check_limits` measures a timed trajectory's peak velocity, acceleration and torque
  utilisation and its worst violation.
* :func:`trapezoidal` is the baseline: straight segments, synchronized trapezoidal velocity
  profiles, stop at every waypoint.

How the TOPP-RA problem is built (and why; figures measured here on seeded random 7-DOF paths
of 3-12 waypoints in [-2, 2]^n, vmax ~2 rad/s, amax 5-15 rad/s^2):

* The path parameter ``s`` is the cumulative Euclidean joint-space distance between knots [rad];
  consecutive duplicate waypoints are dropped.
* The polyline is resampled so consecutive knots are at most ``max_knot_spacing`` (1 rad) apart;
  the new knots lie on the straight segments. A not-a-knot cubic spline through the bare
  waypoints of such paths strays up to 3.9 rad from the polyline and is on average 3.5 % slower
  than stopping at every waypoint; through the resampled knots it stays within 0.10 rad and is
  1.6 % faster. Set ``max_knot_spacing=None`` for the bare spline.
* The path is cut into rest-to-rest pieces at corners sharper than ``stop_angle_deg`` (off by
  default). With ``trapezoidal_fallback``, a piece whose TOPP-RA time is longer than the
  trapezoidal baseline's on the same waypoints (a near-reversal is faster stopped than rounded)
  is also timed as straight rest-to-rest segments, with the same constraints (torque included),
  and the faster version is kept; without torque limits no result is then slower than
  stop-and-go beyond the grid error (< 0.4 % on 200 random paths; 8 % of them use it).
* The grid contains every knot (the spline's second derivative has kinks there), intervals
  distributed by length (``grid_step``), and its first and last intervals of each piece halved
  ``end_refinement`` times: the speed ramps up within them, and a coarse first interval caps the
  acceleration (3 % slower on a straight segment at grid_step 0.2).
* Besides toppra's ``JointVelocityConstraint`` and ``JointAccelerationConstraint`` (interpolation
  discretization), a supplementary linear constraint enforces the velocity limit at 7 and the
  acceleration limit at 2 interior points of every grid interval. TOPP-RA only constrains the grid
  points; between them, under the constant-path-acceleration parametrization
  (``parametrizer="ParametrizeConstAccel"``, which is what the output uses), ``sd**2`` is linear in
  ``s``, so the joint velocity and acceleration inside an interval are linear in the stage
  variables ``(u_i, x_i)`` and can be constrained exactly. Without this, 1 kHz samples exceed
  ``vmax`` by 1-3 % at practical grid sizes; with it, ~150 grid points keep them within 0.1 %.
* Validation at ``sample_rate_hz``; on a violation a piece is slowed down exactly by its excess
  (small excess: ``qd`` scales with 1/k, ``qdd`` with 1/k^2) or re-solved on a halved grid (and, for
  torque, with tightened effort limits); a piece where TOPP-RA all but stops (a coarse-grid
  artefact) is re-solved on a finer grid. At most ``max_limit_repairs`` repairs, then TimingError.
* The output trajectory is sampled with a vectorized implementation of toppra's
  ``ParametrizeConstAccel`` (toppra's own evaluates sample by sample in Python).

toppra and scipy are imported lazily (``import toppra`` takes ~0.8 s, it imports matplotlib).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from manipplan.errors import TimingError

__all__ = [
    "TimingOptions",
    "Trajectory",
    "TrapezoidalProfile",
    "LimitPeak",
    "LimitReport",
    "retime",
    "retime_validated",
    "check_limits",
    "trapezoidal",
    "peak_torque_utilisation",
    "polyline_deviation",
    "max_deviation_from_polyline",
    "collision_samples",
    "compare_to_trapezoidal",
]

TorqueFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
CollisionFreeFn = Callable[[np.ndarray], np.ndarray]

_VEL_INTERIOR = tuple(np.arange(1, 8) / 8.0)  # interior fractions for the velocity rows
_ACC_INTERIOR = (1.0 / 3.0, 2.0 / 3.0)  # interior fractions for the acceleration rows
_MAX_GRID_INTERVALS = 20000


# --------------------------------------------------------------------------------------------
# options
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class TimingOptions:
    """Options of :func:`retime` / :func:`retime_validated` (validated on construction)."""

    velocity_scaling: float = 1.0  # fraction of vmax used, in (0, 1]
    acceleration_scaling: float = 1.0  # fraction of amax used, in (0, 1]
    use_torque: bool = False  # add a joint-torque constraint (needs torque_fn and effort_max)
    # [rad] resample the polyline so knots are at most this far apart; None = bare waypoints
    max_knot_spacing: float | None = 1.0
    stop_angle_deg: float | None = None  # [deg] come to rest at corners turning more than this
    # a rest-to-rest piece slower than stop-and-go on its waypoints stops at all of them
    trapezoidal_fallback: bool = True
    grid_points: int | None = None  # TOPP-RA grid size; None = auto from path length
    grid_step: float = 0.2  # [rad of path arc length] target grid spacing when grid_points is None
    min_intervals_per_segment: int = 2  # grid intervals between two consecutive waypoints, at least
    end_refinement: int = 4  # times the end intervals of each rest-to-rest piece are halved
    sample_rate_hz: float = 1000.0  # [Hz] rate of the validation samples
    velocity_tolerance: float = 1e-3  # accept |qd| <= vmax * (1 + tol)
    acceleration_tolerance: float = 1e-2  # accept |qdd| <= amax * (1 + tol)
    torque_tolerance: float = 1e-2  # accept |tau| <= effort_max * (1 + tol)
    position_tolerance: float = 1e-9  # [rad] accepted excursion beyond position limits
    max_limit_repairs: int = 4  # re-solves / rescalings after a limit violation
    max_path_repairs: int = 8  # densification passes in retime_validated
    collision_step: float = 0.005  # [rad] max joint-space motion between collision samples
    duplicate_tolerance: float = 1e-9  # [rad] consecutive waypoints closer than this are merged

    def __post_init__(self) -> None:
        for name in ("velocity_scaling", "acceleration_scaling"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and 0.0 < value <= 1.0):
                raise TimingError(f"TimingOptions.{name} must be in (0, 1], got {value!r}")
        if self.grid_points is not None and (
            not isinstance(self.grid_points, int | np.integer) or self.grid_points < 2
        ):
            raise TimingError(
                f"TimingOptions.grid_points must be an int >= 2 or None (auto), got {self.grid_points!r}"
            )
        for name, top in (("max_knot_spacing", math.inf), ("stop_angle_deg", 180.0)):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, int | float) and math.isfinite(value) and 0 < value <= top
            ):
                raise TimingError(
                    f"TimingOptions.{name} must be None or in (0, {top}], got {value!r}"
                )
        positive = ("grid_step", "sample_rate_hz", "collision_step")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise TimingError(
                    f"TimingOptions.{name} must be a finite number > 0, got {value!r}"
                )
        non_negative = (
            "velocity_tolerance",
            "acceleration_tolerance",
            "torque_tolerance",
            "position_tolerance",
            "duplicate_tolerance",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise TimingError(
                    f"TimingOptions.{name} must be a finite number >= 0, got {value!r}"
                )
        for name in (
            "max_limit_repairs",
            "max_path_repairs",
            "min_intervals_per_segment",
            "end_refinement",
        ):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 0:
                raise TimingError(f"TimingOptions.{name} must be an int >= 0, got {value!r}")
        if self.min_intervals_per_segment < 1:
            raise TimingError("TimingOptions.min_intervals_per_segment must be >= 1")
        for name in ("use_torque", "trapezoidal_fallback"):
            if not isinstance(getattr(self, name), bool):
                raise TimingError(
                    f"TimingOptions.{name} must be a bool, got {getattr(self, name)!r}"
                )


# --------------------------------------------------------------------------------------------
# sampled trajectories (shared behaviour)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# the TOPP-RA trajectory
# --------------------------------------------------------------------------------------------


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
        s, sd, u = self.path_state(ts)
        sp = self._spline
        dq = sp(s, 1)
        ddq = sp(s, 2)
        qd = dq * sd[:, None]
        qdd = ddq * (sd * sd)[:, None]
        qdd += dq * u[:, None]
        return (sp(s) if positions else None), qd, qdd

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


# --------------------------------------------------------------------------------------------
# limit checking
# --------------------------------------------------------------------------------------------

_UNITS = {"velocity": "rad/s", "acceleration": "rad/s^2", "torque": "N m", "position": "rad"}


@dataclass(frozen=True)
class LimitPeak:
    """The peak of one quantity on one joint.

    ``excess`` is relative (``|value| / limit - 1``) for velocity, acceleration and torque, and
    absolute [rad] beyond the bound for position; it is a violation when ``excess > tolerance``.
    """

    quantity: str  # "velocity" | "acceleration" | "torque" | "position"
    joint: str
    joint_index: int
    time: float  # [s]
    value: float  # signed value at that time
    limit: float  # the bound it is compared with
    excess: float
    tolerance: float

    @property
    def violated(self) -> bool:
        """True when ``excess > tolerance``."""
        return self.excess > self.tolerance

    @property
    def severity(self) -> float:
        """``excess - tolerance``: positive for a violation."""
        return self.excess - self.tolerance

    def describe(self) -> str:
        """One human-readable line with the evidence."""
        unit = _UNITS.get(self.quantity, "")
        if self.quantity == "position":
            return (
                f"position of joint '{self.joint}' reaches {self.value:.6g} {unit} at t={self.time:.4f} s, "
                f"beyond its limit {self.limit:.6g} {unit} by {self.excess:.3g} {unit} "
                f"(tolerance {self.tolerance:.3g} {unit})"
            )
        return (
            f"{self.quantity} of joint '{self.joint}' reaches {abs(self.value):.6g} {unit} at "
            f"t={self.time:.4f} s, limit {self.limit:.6g} {unit} ({100 * self.excess:+.3f} %, "
            f"tolerance {100 * self.tolerance:.3g} %)"
        )


@dataclass(frozen=True, eq=False)
class LimitReport:
    """Peak utilisations of a timed trajectory, sampled at ``rate_hz``."""

    joint_names: tuple[str, ...]
    rate_hz: float
    n_samples: int
    duration: float  # [s]
    velocity_utilisation: np.ndarray  # (n,) peak |qd| / vmax
    acceleration_utilisation: np.ndarray  # (n,) peak |qdd| / amax
    torque_utilisation: np.ndarray | None  # (n,) peak |tau| / effort_max, if torque was checked
    peaks: tuple[LimitPeak, ...]  # one per (quantity, joint) checked
    start_speed: float  # [rad/s] max |qd| at t = 0
    end_speed: float  # [rad/s] max |qd| at t = duration

    @property
    def violations(self) -> tuple[LimitPeak, ...]:
        """Violated peaks, worst first."""
        bad = [p for p in self.peaks if p.violated]
        return tuple(sorted(bad, key=lambda p: (p.quantity != "position", -p.severity)))

    @property
    def worst(self) -> LimitPeak | None:
        """The worst violation, or the peak closest to its limit when nothing is violated."""
        v = self.violations
        if v:
            return v[0]
        ratio_peaks = [p for p in self.peaks if p.quantity != "position"]
        if not ratio_peaks:
            return None
        return max(ratio_peaks, key=lambda p: p.severity)

    @property
    def ok(self) -> bool:
        """True when no limit is exceeded beyond its tolerance."""
        return not self.violations

    @property
    def at_rest(self) -> bool:
        """True when the trajectory starts and ends with zero velocity (< 1e-9 rad/s)."""
        return self.start_speed < 1e-9 and self.end_speed < 1e-9

    def summary(self) -> str:
        """A short text summary."""
        parts = [
            f"duration {self.duration:.4f} s, {self.n_samples} samples at {self.rate_hz:g} Hz",
            f"peak velocity {100 * float(np.max(self.velocity_utilisation)):.2f} %",
            f"peak acceleration {100 * float(np.max(self.acceleration_utilisation)):.2f} %",
        ]
        if self.torque_utilisation is not None:
            parts.append(f"peak torque {100 * float(np.max(self.torque_utilisation)):.2f} %")
        if not self.ok:
            parts.append("VIOLATION: " + self.violations[0].describe())
        return "; ".join(parts)


def _vector(x: Any, n: int, name: str, *, positive: bool) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise TimingError(f"{name} must be an array of {n} numbers, got {x!r}") from exc
    if a.shape != (n,):
        raise TimingError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise TimingError(f"{name} must be finite, got {a.tolist()}")
    if positive and np.any(a <= 0):
        bad = int(np.flatnonzero(a <= 0)[0])
        raise TimingError(f"{name} must be > 0 for every joint; joint index {bad} has {a[bad]!r}")
    return a


def _peak(
    quantity: str,
    values: np.ndarray,
    limits: np.ndarray,
    t: np.ndarray,
    names: Sequence[str],
    tol: float,
) -> tuple[np.ndarray, list[LimitPeak]]:
    ratio = np.abs(values) / limits[None, :]
    imax = np.argmax(ratio, axis=0)
    util = ratio[imax, np.arange(ratio.shape[1])]
    peaks = [
        LimitPeak(
            quantity=quantity,
            joint=names[j],
            joint_index=j,
            time=float(t[imax[j]]),
            value=float(values[imax[j], j]),
            limit=float(limits[j]),
            excess=float(util[j] - 1.0),
            tolerance=tol,
        )
        for j in range(ratio.shape[1])
    ]
    return util, peaks


def _torques(torque_fn: TorqueFn, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """(M, n) torques, one ``torque_fn`` call per sample (~2 us each for Pinocchio's RNEA)."""
    n = q.shape[1]
    try:
        tau = np.array(
            [torque_fn(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)], dtype=float
        )
    except Exception as exc:
        raise TimingError(f"torque_fn(q, qd, qdd) failed: {exc}") from exc
    if tau.shape != q.shape:
        raise TimingError(
            f"torque_fn(q, qd, qdd) must return shape ({n},), got {tau.shape[1:] or 'a scalar'}"
        )
    if not np.all(np.isfinite(tau)):
        raise TimingError("torque_fn(q, qd, qdd) returned non-finite torques")
    return tau


def check_limits(
    traj: TimedPath,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    rate_hz: float = 1000.0,
    torque_fn: TorqueFn | None = None,
    effort_max: np.ndarray | None = None,
    position_lower: np.ndarray | None = None,
    position_upper: np.ndarray | None = None,
    velocity_tolerance: float = 1e-3,
    acceleration_tolerance: float = 1e-2,
    torque_tolerance: float = 1e-2,
    position_tolerance: float = 1e-9,
) -> LimitReport:
    """Sample ``traj`` at ``rate_hz`` and measure its limit utilisation.

    ``ok`` holds when ``|qd| <= vmax (1 + velocity_tolerance)``, ``|qdd| <= amax (1 +
    acceleration_tolerance)``, ``|tau| <= effort_max (1 + torque_tolerance)`` (when ``torque_fn``
    and ``effort_max`` are given) and the positions stay within the given bounds.
    """
    names = tuple(traj.joint_names)
    n = len(names)
    vmax = _vector(vmax, n, "vmax", positive=True)
    amax = _vector(amax, n, "amax", positive=True)
    need_q = torque_fn is not None or position_lower is not None or position_upper is not None
    if isinstance(traj, Trajectory) and not need_q:
        t = _uniform_times(traj.duration, rate_hz)
        _, qd, qdd = traj._sample(t, positions=False)
        q = None
    else:
        t, q, qd, qdd = traj.sample_uniform(rate_hz)
    v_util, peaks = _peak("velocity", qd, vmax, t, names, velocity_tolerance)
    a_util, a_peaks = _peak("acceleration", qdd, amax, t, names, acceleration_tolerance)
    peaks += a_peaks
    tau_util = None
    if (torque_fn is None) != (effort_max is None):
        raise TimingError("check_limits: give both torque_fn and effort_max, or neither")
    if torque_fn is not None:
        emax = _vector(effort_max, n, "effort_max", positive=True)
        assert q is not None
        tau = _torques(torque_fn, q, qd, qdd)
        tau_util, t_peaks = _peak("torque", tau, emax, t, names, torque_tolerance)
        peaks += t_peaks
    for bound, sign in ((position_lower, -1.0), (position_upper, 1.0)):
        if bound is None:
            continue
        b = _vector(bound, n, "position_lower" if sign < 0 else "position_upper", positive=False)
        assert q is not None
        over = sign * (q - b[None, :])  # > 0 beyond the bound
        imax = np.argmax(over, axis=0)
        for j in range(n):
            peaks.append(
                LimitPeak(
                    quantity="position",
                    joint=names[j],
                    joint_index=j,
                    time=float(t[imax[j]]),
                    value=float(q[imax[j], j]),
                    limit=float(b[j]),
                    excess=float(over[imax[j], j]),
                    tolerance=position_tolerance,
                )
            )
    return LimitReport(
        joint_names=names,
        rate_hz=float(rate_hz),
        n_samples=len(t),
        duration=float(traj.duration),
        velocity_utilisation=v_util,
        acceleration_utilisation=a_util,
        torque_utilisation=tau_util,
        peaks=tuple(peaks),
        start_speed=float(np.max(np.abs(qd[0]))),
        end_speed=float(np.max(np.abs(qd[-1]))),
    )


def peak_torque_utilisation(
    traj: TimedPath, torque_fn: TorqueFn, effort_max: np.ndarray, *, rate_hz: float = 1000.0
) -> np.ndarray:
    """(n,) peak ``|tau| / effort_max`` per joint over samples at ``rate_hz``."""
    n = len(traj.joint_names)
    emax = _vector(effort_max, n, "effort_max", positive=True)
    _, q, qd, qdd = traj.sample_uniform(rate_hz)
    tau = _torques(torque_fn, q, qd, qdd)
    return np.max(np.abs(tau), axis=0) / emax


# --------------------------------------------------------------------------------------------
# input validation and path preparation
# --------------------------------------------------------------------------------------------


def _validate_path(path: Any, n_expected: int | None = None) -> np.ndarray:
    try:
        p = np.array(path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TimingError(f"path must be an (N, n) array of joint positions: {exc}") from exc
    if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 1:
        raise TimingError(f"path must be an (N, n) array with N >= 1, got shape {p.shape}")
    if n_expected is not None and p.shape[1] != n_expected:
        raise TimingError(f"path has {p.shape[1]} columns but {n_expected} joints were given")
    bad = ~np.isfinite(p)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise TimingError(
            f"path waypoint {i} has a non-finite value ({p[i, j]!r}) at joint index {j}"
        )
    return p


def _dedupe(path: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Drop consecutive waypoints within ``tol`` of the previous kept one; keep the exact end.

    Returns the kept waypoints and their (float) indices in ``path``.
    """
    keep = [0]
    for i in range(1, len(path)):
        if np.linalg.norm(path[i] - path[keep[-1]]) > tol:
            keep.append(i)
    last = len(path) - 1
    if keep[-1] != last and len(keep) > 1:
        keep[-1] = last  # the end was within tol of the last kept point: end exactly on it
    idx = np.array(keep, dtype=int)
    return path[idx], idx.astype(float)


def _turn_angles(knots: np.ndarray) -> np.ndarray:
    """(K,) [deg] angle between the incoming and outgoing segment at each knot (0 at the ends)."""
    out = np.zeros(len(knots))
    if len(knots) < 3:
        return out
    d = np.diff(knots, axis=0)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    cos = np.clip(np.sum(d[:-1] * d[1:], axis=1), -1.0, 1.0)
    out[1:-1] = np.degrees(np.arccos(cos))
    return out


def _resample(
    knots: np.ndarray, src: np.ndarray, stop: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every segment into equal pieces no longer than ``spacing`` (points stay on the polyline)."""
    new_k: list[np.ndarray] = [knots[:1]]
    new_src: list[np.ndarray] = [src[:1]]
    new_stop: list[np.ndarray] = [stop[:1]]
    for i in range(len(knots) - 1):
        length = float(np.linalg.norm(knots[i + 1] - knots[i]))
        m = max(1, int(math.ceil(length / spacing - 1e-9)))
        f = np.arange(1, m + 1) / m
        new_k.append(knots[i] + f[:, None] * (knots[i + 1] - knots[i])[None, :])
        new_src.append(src[i] + f * (src[i + 1] - src[i]))
        st = np.zeros(m, dtype=bool)
        st[-1] = stop[i + 1]
        new_stop.append(st)
    k = np.concatenate(new_k)
    k[-1] = knots[-1]
    return k, np.concatenate(new_src), np.concatenate(new_stop)


def _arc_length(knots: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])


def _pieces(stop: np.ndarray) -> list[tuple[int, int]]:
    """Knot index ranges ``(a, b)`` between consecutive stop knots."""
    idx = np.flatnonzero(stop)
    return [(int(a), int(b)) for a, b in zip(idx[:-1], idx[1:], strict=True)]


def _make_grid(s_knots: np.ndarray, opts: TimingOptions, total: int | None) -> np.ndarray:
    """Grid over one piece: every knot, plus intervals distributed by segment length.

    ``total`` is the number of intervals wanted (None = auto from ``opts.grid_step``).
    """
    length = float(s_knots[-1] - s_knots[0])
    seg = np.diff(s_knots)
    n_seg = len(seg)
    if total is not None:
        total = max(int(total), n_seg)
        k = np.maximum(1, np.floor(seg / length * total)).astype(int)
        while k.sum() < total:  # hand out the rest to the segments with the longest intervals
            k[np.argmax(seg / k)] += 1
    else:
        total = max(int(math.ceil(length / opts.grid_step)), 20)
        k = np.maximum(opts.min_intervals_per_segment, np.ceil(seg / length * total)).astype(int)
    if k.sum() > _MAX_GRID_INTERVALS:
        raise TimingError(
            f"TOPP-RA grid would need {k.sum()} intervals (> {_MAX_GRID_INTERVALS}); "
            "use fewer waypoints, a larger grid_step or fewer grid_points"
        )
    parts = [np.linspace(s_knots[i], s_knots[i + 1], k[i] + 1)[:-1] for i in range(n_seg)]
    grid = np.concatenate(parts + [s_knots[-1:]])
    if opts.end_refinement > 0 and len(grid) > 2:
        # The piece starts and ends at rest: the speed ramps up within the first interval or
        # two, and a coarse first interval caps the acceleration (measured: up to 3 % slower on
        # a straight segment at grid_step 0.2). Halve the first and last intervals repeatedly.
        frac = 0.5 ** np.arange(1, opts.end_refinement + 1)
        head = grid[0] + (grid[1] - grid[0]) * frac
        tail = grid[-1] - (grid[-1] - grid[-2]) * frac
        grid = np.unique(np.concatenate([grid, head, tail]))
    return grid


def _refine_grid(grid: np.ndarray) -> np.ndarray:
    """Halve every grid interval (keeps all knots)."""
    if 2 * len(grid) - 2 > _MAX_GRID_INTERVALS:
        return grid
    mid = 0.5 * (grid[:-1] + grid[1:])
    out = np.empty(len(grid) + len(mid))
    out[0::2] = grid
    out[1::2] = mid
    return out


@functools.cache
def _interval_constraint_class() -> type:
    """A toppra LinearConstraint enforcing vel/acc limits at interior points of each interval."""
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


@dataclass
class _Problem:
    """A prepared retiming problem (arrays only; no toppra objects)."""

    names: tuple[str, ...]
    source: np.ndarray  # (N, n) the path as given
    knots: np.ndarray  # (K, n) spline knots (de-duplicated, resampled, densified)
    knot_source_index: np.ndarray  # (K,) float position of each knot on the source path
    knot_stop: np.ndarray  # (K,) bool: the trajectory comes to rest at this knot
    s_knots: np.ndarray  # (K,) [rad] cumulative arc length
    vlim: np.ndarray
    alim: np.ndarray
    torque_fn: TorqueFn | None
    effort: np.ndarray | None
    opts: TimingOptions


def _prepare(
    path: Any,
    vmax: Any,
    amax: Any,
    joint_names: Sequence[str],
    options: TimingOptions,
    torque_fn: TorqueFn | None,
    effort_max: Any,
) -> _Problem:
    if not isinstance(options, TimingOptions):
        raise TimingError(f"options must be a TimingOptions, got {type(options).__name__}")
    if isinstance(joint_names, str):
        raise TimingError("joint_names must be a sequence of names, not a single string")
    names = tuple(str(x) for x in joint_names)
    n = len(names)
    if n == 0:
        raise TimingError("joint_names is empty")
    if len(set(names)) != n:
        raise TimingError(f"joint_names has duplicates: {list(names)}")
    p = _validate_path(path, n)
    vlim = _vector(vmax, n, "vmax", positive=True) * options.velocity_scaling
    alim = _vector(amax, n, "amax", positive=True) * options.acceleration_scaling
    effort = None
    if options.use_torque:
        if torque_fn is None or effort_max is None:
            raise TimingError("TimingOptions.use_torque=True needs both torque_fn and effort_max")
        if not callable(torque_fn):
            raise TimingError("torque_fn must be callable as torque_fn(q, qd, qdd) -> tau (n,)")
        effort = _vector(effort_max, n, "effort_max", positive=True)
    knots, src = _dedupe(p, options.duplicate_tolerance)
    stop = np.zeros(len(knots), dtype=bool)
    stop[0] = stop[-1] = True
    if options.stop_angle_deg is not None:
        stop |= _turn_angles(knots) > options.stop_angle_deg
    if options.max_knot_spacing is not None and len(knots) > 1:
        knots, src, stop = _resample(knots, src, stop, options.max_knot_spacing)
    return _Problem(
        names=names,
        source=p,
        knots=knots,
        knot_source_index=src,
        knot_stop=stop,
        s_knots=_arc_length(knots),
        vlim=vlim,
        alim=alim,
        torque_fn=torque_fn if options.use_torque else None,
        effort=effort,
        opts=options,
    )


# --------------------------------------------------------------------------------------------
# TOPP-RA
# --------------------------------------------------------------------------------------------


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


def _source_location(prob: _Problem, s: float) -> str:
    src = float(np.interp(s, prob.s_knots, prob.knot_source_index))
    i = int(math.floor(src))
    nearest = int(round(src))
    if abs(src - nearest) < 1e-9:
        return f"at waypoint {nearest}"
    return f"between waypoints {i} and {i + 1} (nearest {nearest})"


def _static_torque_check(prob: _Problem, grid: np.ndarray) -> None:
    """Raise if some pose on the path cannot even be held at rest under the effort limits."""
    assert prob.torque_fn is not None and prob.effort is not None
    from scipy.interpolate import CubicSpline

    q = np.empty((len(grid), prob.knots.shape[1]))
    for a, b in _pieces(prob.knot_stop):
        sel = (grid >= prob.s_knots[a]) & (grid <= prob.s_knots[b])
        q[sel] = CubicSpline(prob.s_knots[a : b + 1], prob.knots[a : b + 1])(grid[sel])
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


def _solve_piece(
    prob: _Problem,
    a: int,
    b: int,
    grid: np.ndarray,
    effort_scale: float,
    kinematic: list[Any],
) -> tuple[np.ndarray, Any, float]:
    """TOPP-RA from rest to rest over knots a..b on ``grid``: (sd at grid, spline, wall time)."""
    import toppra
    import toppra.algorithm as talgo
    import toppra.constraint as tcon

    t0 = time.perf_counter()
    try:
        path = toppra.SplineInterpolator(prob.s_knots[a : b + 1], prob.knots[a : b + 1])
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
        inst = talgo.TOPPRA(
            constraints,
            path,
            gridpoints=grid,
            solver_wrapper="seidel",
            parametrizer="ParametrizeConstAccel",
        )
        _, sd, _, K = inst.compute_parameterization(0.0, 0.0, return_data=True)
    except TimingError:
        raise
    except Exception as exc:
        raise TimingError(
            f"TOPP-RA failed on the path {_source_location(prob, float(prob.s_knots[a]))} .. "
            f"{_source_location(prob, float(prob.s_knots[b]))}: {exc}"
        ) from exc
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
    return sd, path.cspl, elapsed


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
    from scipy.interpolate import PPoly

    grid = np.concatenate([grids[0]] + [g[1:] for g in grids[1:]])
    sd = np.concatenate([sds[0]] + [v[1:] for v in sds[1:]])
    if len(splines) == 1:
        spline = splines[0]
    else:
        x = np.concatenate([splines[0].x] + [sp.x[1:] for sp in splines[1:]])
        c = np.concatenate([sp.c for sp in splines], axis=1)
        spline = PPoly(c, x, extrapolate=True)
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
    return dataclasses.replace(
        best,
        limit_repairs=best.limit_repairs + traj.limit_repairs,
        solve_time_s=best.solve_time_s + traj.solve_time_s,
    )


def _stall(sd: np.ndarray) -> int | None:
    """Index of a grid point inside a piece where TOPP-RA all but stops (a coarse-grid artefact:
    e.g. a 1 m long last interval it can only enter at 1e-4 1/s, which takes hours), or None."""
    inner = sd[1:-1]
    if len(inner) == 0:
        return None
    bad = np.flatnonzero(inner < 1e-2 * float(np.median(inner)))
    return int(bad[0]) + 1 if len(bad) else None


def _retime_once(
    prob: _Problem, memo: dict[tuple[int, int], tuple[Any, ...]] | None = None
) -> Trajectory:
    """Solve every rest-to-rest piece, validate the whole, and (boundedly) repair violations.

    ``memo`` maps a piece's knot range to its final (grid, solution, scale, effort scale); pieces
    found there are reused, and the pieces of a successful result are stored.
    """
    if len(prob.knots) < 2:
        return _trivial(prob)
    opts = prob.opts
    pieces = _pieces(prob.knot_stop)
    total_len = float(prob.s_knots[-1])
    grids: list[np.ndarray] = []
    for a, b in pieces:
        want = None
        if opts.grid_points is not None:
            frac = (prob.s_knots[b] - prob.s_knots[a]) / total_len
            want = max(1, int(round((opts.grid_points - 1) * frac)))
        grids.append(_make_grid(prob.s_knots[a : b + 1], opts, want))
    if prob.torque_fn is not None:
        _static_torque_check(prob, np.concatenate(grids))
    P = len(pieces)
    piece_end_s = np.array([prob.s_knots[b] for _, b in pieces])
    sols: list[tuple[np.ndarray, Any] | None] = [None] * P
    scales = np.ones(P)
    effort_scales = np.ones(P)
    memo = {} if memo is None else memo
    for p, key in enumerate(pieces):
        if key in memo:
            grids[p], sols[p], scales[p], effort_scales[p] = memo[key]
    solve_time = 0.0
    repairs = 0
    tol_v, tol_a, tol_t = (
        opts.velocity_tolerance,
        opts.acceleration_tolerance,
        opts.torque_tolerance,
    )
    kinematic = _kinematic_constraints(prob)
    while True:
        for p, (a, b) in enumerate(pieces):
            if sols[p] is None:
                sd, spline, dt = _solve_piece(
                    prob, a, b, grids[p], float(effort_scales[p]), kinematic
                )
                solve_time += dt
                sols[p] = (sd, spline)
                scales[p] = 1.0
        stalled = [
            (p, k)
            for p, sol in enumerate(sols)
            if sol is not None and (k := _stall(sol[0])) is not None
        ]
        if stalled:
            p, k = stalled[0]
            if repairs >= opts.max_limit_repairs:
                s_k = float(grids[p][k])
                sol = sols[p]
                sd_k = float(sol[0][k]) if sol is not None else float("nan")
                raise TimingError(
                    f"TOPP-RA nearly stops inside the path at s={s_k:.4f} rad, {_source_location(prob, s_k)} "
                    f"(path velocity {sd_k:.3g} 1/s), still after {repairs} grid refinements; "
                    "use more grid_points"
                )
            repairs += 1
            for p, _ in stalled:
                grids[p] = _refine_grid(grids[p])
                sols[p] = None
            continue
        done = [s for s in sols if s is not None]
        traj = _assemble(
            prob,
            grids,
            [sd / scales[p] for p, (sd, _) in enumerate(done)],
            [sp for _, sp in done],
            limit_repairs=repairs,
            solve_time_s=solve_time,
        )
        report = _check(prob, traj)
        if report.ok:
            for p, key in enumerate(pieces):
                memo[key] = (grids[p], sols[p], scales[p], effort_scales[p])
            return dataclasses.replace(traj, limits=report)
        if repairs >= opts.max_limit_repairs:
            raise TimingError(
                f"timed trajectory still violates a limit after {repairs} repair attempts: "
                f"{report.violations[0].describe()}"
            )
        repairs += 1
        last = repairs == opts.max_limit_repairs
        torque_bad = any(v.quantity == "torque" for v in report.violations)
        vr, ar, tr = _piece_ratios(prob, traj, piece_end_s, torque_bad)
        for p in range(P):
            v_bad, a_bad, t_bad = vr[p] > 1 + tol_v, ar[p] > 1 + tol_a, tr[p] > 1 + tol_t
            if not (v_bad or a_bad or t_bad):
                continue
            if not t_bad and (last or (vr[p] <= 1.02 and ar[p] <= 1.05)):
                # exact repair: slow this piece down by its excess (qd ~ 1/k, qdd ~ 1/k^2)
                scales[p] *= max(1.0, vr[p], math.sqrt(ar[p])) * (1.0 + 1e-6)
                continue
            grids[p] = _refine_grid(grids[p])  # re-solve on a finer grid
            if t_bad:
                effort_scales[p] *= max(0.5, 1.0 - 1.5 * (tr[p] - 1.0) - 0.002)
            sols[p] = None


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


# --------------------------------------------------------------------------------------------
# collision-aware retiming
# --------------------------------------------------------------------------------------------


def collision_samples(
    traj: TimedPath, *, max_step: float = 0.005, rate_hz: float = 1000.0
) -> tuple[np.ndarray, np.ndarray]:
    """Times and positions ``(t (M,), q (M, n))`` with at most ``max_step`` [rad] joint-space
    (Euclidean) motion between consecutive samples (and at least ``rate_hz`` samples per second)."""
    if not (math.isfinite(max_step) and max_step > 0):
        raise TimingError(f"max_step must be > 0, got {max_step!r}")
    t = _uniform_times(traj.duration, rate_hz)
    q = traj.sample(t)[0]
    if len(t) < 2:
        return t, q
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    m = np.ceil(step / max_step).astype(int)
    if np.all(m <= 1):
        return t, q
    extra = [np.linspace(t[i], t[i + 1], m[i] + 1)[1:-1] for i in np.flatnonzero(m > 1)]
    t = np.sort(np.concatenate([t, *extra]))
    return t, traj.sample(t)[0]


def polyline_deviation(
    traj: TimedPath,
    *,
    rate_hz: float = 1000.0,
    polyline: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(t, d)``: joint-space distance [rad] from each sample to the polyline.

    The polyline defaults to ``traj.source_waypoints`` (the straight segments a planner checked);
    the distance is to the nearest point of any of its segments.
    """
    if polyline is None:
        polyline = getattr(traj, "source_waypoints", None)
        if polyline is None:
            polyline = traj.waypoints  # type: ignore[attr-defined]
    poly = np.asarray(polyline, dtype=float)
    t = _uniform_times(traj.duration, rate_hz)
    q = traj.sample(t)[0]
    return t, _distance_to_polyline(q, poly)


def _distance_to_polyline(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    if len(poly) == 1:
        return np.linalg.norm(q - poly[0], axis=1)
    best = np.full(len(q), np.inf)
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        d = b - a
        dd = float(d @ d)
        if dd == 0.0:
            dist = np.linalg.norm(q - a, axis=1)
        else:
            lam = np.clip((q - a) @ d / dd, 0.0, 1.0)
            dist = np.linalg.norm(q - a - lam[:, None] * d[None, :], axis=1)
        np.minimum(best, dist, out=best)
    return best


def max_deviation_from_polyline(
    traj: TimedPath, rate_hz: float = 1000.0, polyline: np.ndarray | None = None
) -> float:
    """Largest joint-space distance [rad] of the trajectory from its source polyline."""
    _, d = polyline_deviation(traj, rate_hz=rate_hz, polyline=polyline)
    return float(np.max(d)) if len(d) else 0.0


def _invalid_mask(
    q: np.ndarray,
    is_collision_free: CollisionFreeFn | None,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    tol: float,
) -> np.ndarray:
    bad = np.zeros(len(q), dtype=bool)
    if is_collision_free is not None:
        try:
            free = np.asarray(is_collision_free(q), dtype=bool).reshape(-1)
        except Exception as exc:
            raise TimingError(f"is_collision_free(q (M, n)) raised: {exc}") from exc
        if free.shape != (len(q),):
            raise TimingError(
                f"is_collision_free must return a bool array of shape ({len(q)},), got {free.shape}"
            )
        bad |= ~free
    if lower is not None:
        bad |= np.any(q < lower[None, :] - tol, axis=1)
    if upper is not None:
        bad |= np.any(q > upper[None, :] + tol, axis=1)
    return bad


def _densify(prob: _Problem, bad_segments: np.ndarray) -> tuple[_Problem, int]:
    """Bisect the marked knot segments; knots stay on the polyline.

    Then bisect neighbours until adjacent segments differ in length by at most 2x: a cubic
    spline through unevenly spaced knots rings (measured: up to 20 rad off the polyline when a
    long segment sits between two short ones).
    """
    knots, src, stop = prob.knots, prob.knot_source_index, prob.knot_stop
    marked = {int(i) for i in bad_segments}
    inserted = 0
    while marked:
        new_k: list[np.ndarray] = [knots[0]]
        new_src: list[float] = [float(src[0])]
        new_stop: list[bool] = [bool(stop[0])]
        for i in range(len(knots) - 1):
            if i in marked:
                new_k.append(0.5 * (knots[i] + knots[i + 1]))
                new_src.append(0.5 * (src[i] + src[i + 1]))
                new_stop.append(False)
                inserted += 1
            new_k.append(knots[i + 1])
            new_src.append(float(src[i + 1]))
            new_stop.append(bool(stop[i + 1]))
        knots, src, stop = np.array(new_k), np.array(new_src), np.array(new_stop)
        seg = np.linalg.norm(np.diff(knots, axis=0), axis=1)
        across = stop[1:-1]  # no grading needed across a stop (separate splines)
        left_long = (seg[:-1] > 2.0001 * seg[1:]) & ~across
        right_long = (seg[1:] > 2.0001 * seg[:-1]) & ~across
        marked = {int(i) for i in np.flatnonzero(left_long)} | {
            int(i) + 1 for i in np.flatnonzero(right_long)
        }
    return (
        dataclasses.replace(
            prob, knots=knots, knot_source_index=src, knot_stop=stop, s_knots=_arc_length(knots)
        ),
        inserted,
    )


def retime_validated(
    path: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    joint_names: Sequence[str],
    options: TimingOptions | None = None,
    torque_fn: TorqueFn | None = None,
    effort_max: np.ndarray | None = None,
    is_collision_free: CollisionFreeFn | None = None,
    position_lower: np.ndarray | None = None,
    position_upper: np.ndarray | None = None,
) -> Trajectory:
    """:func:`retime`, then check the *timed* trajectory, not just the waypoints.

    The trajectory is sampled with at most ``options.collision_step`` [rad] of joint-space motion
    between samples (and at least at ``options.sample_rate_hz``); ``is_collision_free(q (M, n)) ->
    bool (M,)`` is called on the samples, and samples outside ``[position_lower,
    position_upper]`` also count as invalid. If any sample is invalid, the knot segments around it
    (and their neighbours) are bisected so the spline hugs the straight polyline, and the path is
    retimed; at most ``options.max_path_repairs`` passes. ``Trajectory.path_repairs`` and
    ``inserted_waypoints`` report what was done. Raises :class:`TimingError` naming the time and
    waypoint index of the first invalid sample if it cannot be repaired, or if an input waypoint
    itself is invalid.
    """
    opts = TimingOptions() if options is None else options
    prob = _prepare(path, vmax, amax, joint_names, opts, torque_fn, effort_max)
    n = len(prob.names)
    lo = (
        None
        if position_lower is None
        else _vector(position_lower, n, "position_lower", positive=False)
    )
    hi = (
        None
        if position_upper is None
        else _vector(position_upper, n, "position_upper", positive=False)
    )
    bad_wp = _invalid_mask(prob.source, is_collision_free, lo, hi, opts.position_tolerance)
    if bad_wp.any():
        i = int(np.flatnonzero(bad_wp)[0])
        raise TimingError(
            f"input waypoint {i} is itself invalid (in collision or outside the position limits): "
            f"q={np.round(prob.source[i], 6).tolist()}; the path must be valid before retiming"
        )
    inserted = 0
    passes = 0
    while True:
        traj = _retime_problem(prob)
        if traj.duration == 0.0:
            return traj
        t, q = collision_samples(traj, max_step=opts.collision_step, rate_hz=opts.sample_rate_hz)
        bad = _invalid_mask(q, is_collision_free, lo, hi, opts.position_tolerance)
        if not bad.any():
            return dataclasses.replace(traj, path_repairs=passes, inserted_waypoints=inserted)
        s_bad, _, _ = traj.path_state(t[bad])
        seg = np.clip(
            np.searchsorted(prob.s_knots, s_bad, side="right") - 1, 0, len(prob.knots) - 2
        )
        if passes >= opts.max_path_repairs:
            t0 = float(t[bad][0])
            where = _source_location(prob, float(s_bad[0]))
            # is the straight segment itself invalid there? (then no timing can help)
            f = float(np.interp(s_bad[0], prob.s_knots, prob.knot_source_index))
            i = min(int(math.floor(f)), len(prob.source) - 2)
            q_poly = prob.source[i] + (f - i) * (prob.source[i + 1] - prob.source[i])
            own = bool(
                _invalid_mask(q_poly[None, :], is_collision_free, lo, hi, opts.position_tolerance)[
                    0
                ]
            )
            hint = (
                "the straight segment of the input path is itself invalid there: re-plan it"
                if own
                else "give the planner's path more clearance or more waypoints"
            )
            raise TimingError(
                f"the timed trajectory leaves the valid region at t={t0:.4f} s, {where} of the input "
                f"path ({int(bad.sum())} invalid samples) and {passes} densification passes "
                f"({inserted} inserted waypoints) did not fix it; {hint}"
            )
        marked = np.unique(np.concatenate([seg - 1, seg, seg + 1]))
        marked = marked[(marked >= 0) & (marked < len(prob.knots) - 1)]
        prob, k = _densify(prob, marked)
        inserted += k
        passes += 1


# --------------------------------------------------------------------------------------------
# trapezoidal baseline
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, kw_only=True)
class TrapezoidalProfile(_SampledMixin):
    """Straight segments between waypoints, each a synchronized trapezoidal (or triangular) profile.

    On segment k all joints move along ``q_k + sigma (q_k+1 - q_k)`` with one profile ``sigma(t)``
    limited by the slowest joint (``sigma_vmax = min_j vmax_j / |dq_j|``, same for acceleration), so
    the motion stays on the polyline and stops at every waypoint.
    """

    joint_names: tuple[str, ...]
    waypoints: np.ndarray  # (K, n) [rad] (duplicates removed)
    segment_durations: np.ndarray  # (K-1,) [s]
    segment_start_times: np.ndarray  # (K,) [s]
    sigma_velocity: np.ndarray  # (K-1,) [1/s] peak of d sigma/dt
    sigma_acceleration: np.ndarray  # (K-1,) [1/s^2]
    accel_times: np.ndarray  # (K-1,) [s] duration of the acceleration phase

    def __post_init__(self) -> None:
        for name in (
            "waypoints",
            "segment_durations",
            "segment_start_times",
            "sigma_velocity",
            "sigma_acceleration",
            "accel_times",
        ):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def duration(self) -> float:  # type: ignore[override]
        """Total time [s]."""
        return float(self.segment_start_times[-1])

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at ``t`` [s] (clamped; at rest outside ``[0, duration]``)."""
        ts, scalar = _as_times(t)
        n = self.waypoints.shape[1]
        if len(self.waypoints) < 2:
            q = np.tile(self.waypoints[0], (len(ts), 1))
            z = np.zeros((len(ts), n))
            out = (q, z, z.copy())
        else:
            starts = self.segment_start_times
            tc = np.clip(ts, 0.0, self.duration)
            k = np.clip(np.searchsorted(starts, tc, side="right") - 1, 0, len(starts) - 2)
            tau = tc - starts[k]
            T = self.segment_durations[k]
            ta = self.accel_times[k]
            a = self.sigma_acceleration[k]
            v = self.sigma_velocity[k]
            rem = np.maximum(T - tau, 0.0)
            acc = tau < ta
            dec = tau > T - ta
            sig = np.where(
                acc,
                0.5 * a * tau**2,
                np.where(dec, 1.0 - 0.5 * a * rem**2, 0.5 * a * ta**2 + v * (tau - ta)),
            )
            sigd = np.where(acc, a * tau, np.where(dec, a * rem, v))
            sigdd = np.where(acc, a, np.where(dec, -a, 0.0))
            inside = (ts >= 0.0) & (ts <= self.duration)
            sigd = np.where(inside, sigd, 0.0)
            sigdd = np.where(inside, sigdd, 0.0)
            sig = np.clip(sig, 0.0, 1.0)
            d = self.waypoints[k + 1] - self.waypoints[k]
            q = self.waypoints[k] + sig[:, None] * d
            out = (q, sigd[:, None] * d, sigdd[:, None] * d)
        if scalar:
            return out[0][0], out[1][0], out[2][0]
        return out


def trapezoidal(
    path: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    joint_names: Sequence[str] | None = None,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
) -> TrapezoidalProfile:
    """The stop-at-every-waypoint baseline through ``path`` (N, n) under ``vmax``/``amax`` (n,)."""
    p = _validate_path(path)
    n = p.shape[1]
    names = tuple(joint_names) if joint_names is not None else tuple(f"j{i}" for i in range(n))
    if len(names) != n:
        raise TimingError(f"joint_names has {len(names)} names for a path with {n} columns")
    TimingOptions(velocity_scaling=velocity_scaling, acceleration_scaling=acceleration_scaling)
    v = _vector(vmax, n, "vmax", positive=True) * velocity_scaling
    a = _vector(amax, n, "amax", positive=True) * acceleration_scaling
    knots, _ = _dedupe(p, 1e-9)
    d = np.abs(np.diff(knots, axis=0))  # (K-1, n)
    with np.errstate(divide="ignore"):
        sv = np.min(np.where(d > 0, v[None, :] / d, np.inf), axis=1)
        sa = np.min(np.where(d > 0, a[None, :] / d, np.inf), axis=1)
    tri = sv**2 / sa >= 1.0  # cannot reach the cruise speed on a unit distance
    peak = np.where(tri, np.sqrt(sa), sv)
    ta = peak / sa
    T = np.where(tri, 2.0 * ta, 1.0 / np.where(tri, 1.0, sv) + sv / sa)
    starts = np.concatenate([[0.0], np.cumsum(T)])
    return TrapezoidalProfile(
        joint_names=names,
        waypoints=knots,
        segment_durations=T,
        segment_start_times=starts,
        sigma_velocity=peak,
        sigma_acceleration=sa,
        accel_times=ta,
    )


def compare_to_trapezoidal(traj: Trajectory) -> tuple[float, float, float]:
    """``(t_topp, t_trap, saving_percent)`` for ``traj`` and the trapezoidal baseline on its
    source path under the same (scaled) limits. ``saving = 100 (1 - t_topp / t_trap)``."""
    trap = trapezoidal(traj.source_waypoints, traj.velocity_limits, traj.acceleration_limits)
    t_trap = trap.duration
    saving = 100.0 * (1.0 - traj.duration / t_trap) if t_trap > 0 else 0.0
    return traj.duration, t_trap, saving
