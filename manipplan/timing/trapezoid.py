"""The trapezoidal baseline: straight segments, synchronized trapezoidal profiles, stop at every waypoint."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from manipplan._arrays import Recent
from manipplan.errors import TimingError
from manipplan.timing.limits import _vector
from manipplan.timing.options import TimingOptions
from manipplan.timing.prepare import _dedupe, _validate_path
from manipplan.timing.trajectory import _as_times, _readonly, _SampledMixin

if TYPE_CHECKING:
    from manipplan.timing.trajectory import Trajectory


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
    """The stop-at-every-waypoint baseline through ``path`` (N, n) under ``vmax``/``amax`` (n,).
    The last few answers are kept (the profile is read-only): retiming compares a path's pieces to
    their baseline and the report gives the whole path's, often the same path and limits."""
    key = _memo_key(path, vmax, amax, joint_names, velocity_scaling, acceleration_scaling)
    hit = _MEMO.get(key) if key is not None else None
    if hit is not None:
        return hit
    prof = _trapezoidal(path, vmax, amax, joint_names, velocity_scaling, acceleration_scaling)
    if key is not None:
        _MEMO.keep(key, prof)
    return prof


_MEMO = Recent(8)


def _memo_key(path: Any, vmax: Any, amax: Any, joint_names: Sequence[str] | None, vs: float,  # noqa: ANN401
              as_: float) -> tuple | None:
    """The memo's key of float64 array inputs (their bytes and shapes), else None (not kept)."""
    arrs = (path, vmax, amax)
    if not all(isinstance(x, np.ndarray) and x.dtype == np.float64 for x in arrs):
        return None
    if not (isinstance(vs, float) and isinstance(as_, float)):
        return None
    return (*((x.shape, x.tobytes()) for x in arrs), None if joint_names is None else tuple(joint_names), vs, as_)


def _trapezoidal(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray, joint_names: Sequence[str] | None,
                 velocity_scaling: float, acceleration_scaling: float) -> TrapezoidalProfile:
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
