"""Timing a planned path for a robot, with every limit the robot declares enforced.

:func:`time_path` is what the planning pipeline calls. It retimes with TOPP-RA (collision-aware,
:func:`~manipplan.timing.retime_validated`), then checks the result at 1 kHz against the scaled
velocity/acceleration limits, the position limits and, **whenever the robot has effort limits**,
the joint torques from inverse dynamics (RNEA). If a torque exceeds its limit, the path is
re-timed under torque constraints automatically; ``torque=True`` times under them from the
start. With ``jerk`` the TOPP-RA result is given a jerk-bounded time law
(:func:`~manipplan.timing.jerk.jerk_limit`) on the same geometric path, checked again
(collision samples included). Whatever cannot be made valid raises :class:`TimingError`; the
result records what was checked (``torque`` says whether torque was checked, and how).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from manipplan.errors import TimingError
from manipplan.timing.limits import LimitReport, check_limits
from manipplan.timing.options import CollisionFreeFn, TimingOptions
from manipplan.timing.trajectory import Trajectory
from manipplan.timing.validated import _invalid_mask, collision_samples, retime_validated

__all__ = ["RobotTorque", "TimedResult", "TorqueCheck", "time_path", "has_effort_limits"]


class TorqueCheck:
    """How the joint torques of the returned trajectory were handled (``TimedResult.torque``)."""

    CONSTRAINED = "constrained"  # timed under torque constraints on request (--torque)
    RETIMED = "retimed"  # exceeded the effort limits without them: re-timed under them
    CHECKED = "checked"  # within the effort limits without torque constraints
    NOT_CHECKED = "not_checked"  # the robot declares no (usable) effort limits


@dataclass(frozen=True, eq=False)
class TimedResult:
    """A trajectory that passed every check, and what the checks found."""

    trajectory: Any  # Trajectory, or JerkLimitedTrajectory with jerk limiting
    limits: LimitReport  # the final check at ``rate_hz`` (torque / jerk rows when checked)
    torque: str  # a TorqueCheck value
    torque_before_pct: float = math.nan  # peak torque [% of effort limit] before the re-timing
    jerk_limits: np.ndarray | None = None  # (n,) [rad/s^3] the (scaled) limits, with jerk limiting
    unlimited_jerk_duration: float = math.nan  # [s] the TOPP-RA duration before jerk limiting
    timings: dict[str, float] = field(default_factory=dict)  # [s] retime, torque_retime, jerk, check

    @property
    def jerk_cost_pct(self) -> float:
        """Extra duration of the jerk-limited trajectory [% of the unlimited-jerk duration]."""
        if not self.unlimited_jerk_duration > 0:
            return math.nan
        return 100.0 * (self.trajectory.duration / self.unlimited_jerk_duration - 1.0)


class RobotTorque:
    """``robot.inverse_dynamics`` as a torque_fn, with ``batch`` for many samples at once
    (``robot.inverse_dynamics_batch``, Pinocchio's rneaInParallel) when the robot has it."""

    def __init__(self, robot: Any) -> None:
        self._one = robot.inverse_dynamics
        self.batch = getattr(robot, "inverse_dynamics_batch", None)

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return np.asarray(self._one(q, qd, qdd), dtype=float)


def has_effort_limits(robot: Any) -> bool:
    """True when every planned joint has a finite, positive effort limit (and dynamics)."""
    e = np.asarray(getattr(robot, "effort_limits", []), dtype=float)
    model = getattr(robot, "model", None)
    return (
        len(e) == len(robot.joint_names)
        and bool(np.all(np.isfinite(e) & (e > 0)))
        and (model is None or getattr(model, "nv", 1) > 0)
    )


def time_path(
    robot: Any,
    path: np.ndarray,
    *,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
    torque: bool = False,
    jerk: float | None = None,
    is_collision_free: CollisionFreeFn | None = None,
    position_lower: np.ndarray | None = None,
    position_upper: np.ndarray | None = None,
    rate_hz: float = 1000.0,
    certify: Any = None,
    on_retimed: Callable[[Trajectory], None] | None = None,
) -> TimedResult:
    """Time ``path`` (N, dof) for ``robot`` under all of its limits; see the module docstring.

    ``torque=True`` always times under torque constraints; otherwise torque is checked (when the
    robot has effort limits) and the path re-timed under them only if exceeded. ``jerk`` is a
    scaling in (0, 1] of ``robot.jerk_limits`` (None: no jerk limit). ``certify``: see
    :func:`~manipplan.timing.retime_validated` (the timed spline certified instead of sampled).
    ``on_retimed(traj)`` is called with each collision-checked TOPP-RA trajectory before its
    limits are checked (e.g. to begin work on it meanwhile); the result's trajectory is the last
    one it was called with, unless a jerk limit replaced it.
    """
    if jerk is not None and not (isinstance(jerk, int | float) and 0 < jerk <= 1):
        raise TimingError(f"jerk scaling must be in (0, 1] or None, got {jerk!r}")
    job = _TimingJob(robot, path, velocity_scaling, acceleration_scaling, torque, is_collision_free,
                     position_lower, position_upper, rate_hz, certify)
    traj = job.retime(torque)
    if on_retimed is not None:
        on_retimed(traj)
    lim = job.check(traj, None)
    mode = TorqueCheck.CONSTRAINED if torque else (TorqueCheck.CHECKED if job.effort else TorqueCheck.NOT_CHECKED)
    before = math.nan
    if job.effort and not torque and _torque_violated(lim):
        before = 100.0 * float(np.max(lim.torque_utilisation))  # type: ignore[arg-type]
        traj = job.retime(True)
        if on_retimed is not None:
            on_retimed(traj)
        lim = job.check(traj, None)
        mode = TorqueCheck.RETIMED
    jmax = None if jerk is None else np.asarray(robot.jerk_limits, dtype=float) * float(jerk)
    unlimited = math.nan
    if jmax is not None and traj.duration > 0:
        unlimited = traj.duration
        traj = job.jerk_limited(traj, jmax)
        lim = job.check(traj, jmax)
    samples = getattr(traj, "_samples", None)
    if samples is not None:  # the 1 kHz samples the checks shared: not kept with the answer
        samples.clear()
    return TimedResult(
        trajectory=traj,
        limits=lim,
        torque=mode,
        torque_before_pct=before,
        jerk_limits=jmax,
        unlimited_jerk_duration=unlimited,
        timings=job.timings,
    )


class _TimingJob:
    """What :func:`time_path` does with one path for one robot: retime it (with or without torque
    constraints), check a trajectory at ``rate_hz``, jerk-limit it; wall times in ``timings``."""

    def __init__(self, robot: Any, path: np.ndarray, velocity_scaling: float, acceleration_scaling: float,  # noqa: ANN401
                 torque: bool, is_collision_free: CollisionFreeFn | None, position_lower: np.ndarray | None,
                 position_upper: np.ndarray | None, rate_hz: float, certify: Any) -> None:  # noqa: ANN401
        names = list(robot.joint_names)
        self.effort = has_effort_limits(robot)
        if torque and not self.effort:
            raise TimingError(
                f"torque limits were requested but robot {getattr(robot, 'name', '?')!r} has no usable "
                f"effort limits (URDF <limit effort> of {dict(zip(names, np.round(robot.effort_limits, 3).tolist(), strict=False))}); "
                "drop --torque / limits.torque"
            )
        self.robot, self.path, self.names, self.torque = robot, path, names, torque
        self.velocity_scaling, self.acceleration_scaling = velocity_scaling, acceleration_scaling
        self.vmax, self.amax = robot.velocity_limits, robot.acceleration_limits
        self.scaled_v, self.scaled_a = self.vmax * velocity_scaling, self.amax * acceleration_scaling
        self.torque_fn = RobotTorque(robot) if self.effort else None
        self.effort_max = robot.effort_limits if self.effort else None
        self.is_collision_free, self.certify, self.rate_hz = is_collision_free, certify, rate_hz
        self.lower, self.upper = position_lower, position_upper
        self.timings: dict[str, float] = {}

    def _add_time(self, key: str, t0: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + time.perf_counter() - t0

    def retime(self, use_torque: bool) -> Trajectory:
        """The collision-aware TOPP-RA trajectory (under torque constraints with ``use_torque``)."""
        t0 = time.perf_counter()
        topts = TimingOptions(
            velocity_scaling=self.velocity_scaling,
            acceleration_scaling=self.acceleration_scaling,
            use_torque=use_torque,
            torque_tolerance=0.0,  # "solved" never means a torque above the limit
        )
        try:
            return retime_validated(
                self.path, self.vmax, self.amax, joint_names=self.names, options=topts,
                torque_fn=self.torque_fn if use_torque else None,
                effort_max=self.effort_max if use_torque else None,
                is_collision_free=self.is_collision_free,
                position_lower=self.lower, position_upper=self.upper, certify=self.certify,
            )  # fmt: skip
        finally:
            self._add_time("torque_retime" if use_torque and not self.torque else "retime", t0)

    def check(self, traj: Any, jmax: np.ndarray | None) -> LimitReport:  # noqa: ANN401
        """Every limit of ``traj`` at ``rate_hz`` (torque whenever the robot has effort limits)."""
        t0 = time.perf_counter()
        rep = check_limits(
            traj, self.scaled_v, self.scaled_a, rate_hz=self.rate_hz, torque_fn=self.torque_fn,
            effort_max=self.effort_max, position_lower=self.lower, position_upper=self.upper, jerk_max=jmax,
            torque_tolerance=0.0,
        )  # fmt: skip
        self._add_time("check", t0)
        return rep

    def jerk_limited(self, traj: Trajectory, jmax: np.ndarray) -> Any:  # noqa: ANN401
        """A jerk-bounded time law on ``traj``'s geometric path, its samples re-validated."""
        from manipplan.timing.jerk import jerk_limit

        t0 = time.perf_counter()
        jt = jerk_limit(traj, jmax, vmax=self.scaled_v, amax=self.scaled_a, rate_hz=self.rate_hz,
                        torque_fn=self.torque_fn, effort_max=self.effort_max)  # fmt: skip
        # same geometric path as the validated TOPP-RA trajectory; re-validate its samples anyway
        _t, q = collision_samples(jt, max_step=TimingOptions().collision_step, rate_hz=self.rate_hz)
        bad = _invalid_mask(q, self.is_collision_free, self.lower, self.upper, 1e-9)
        self.timings["jerk"] = time.perf_counter() - t0
        if bad.any():
            k = int(np.argmax(bad))
            raise TimingError(
                f"the jerk-limited trajectory is invalid (collision or position limit) at t={_t[k]:.4f} s"
            )
        return jt


def _torque_violated(lim: LimitReport) -> bool:
    return any(p.quantity == "torque" for p in lim.violations)
