"""Inverse kinematics: damped least squares (Levenberg–Marquardt) on the planning group.

The error is the SE(3) log of ``T_current^-1 T_target`` in the tip frame; the step solves
``(Je Je^T + λ I) y = e``, ``dq = Je^T y`` with ``Je = Jlog6 · J_local`` and an adaptive
damping λ (raised when a step does not reduce the error). Joint limits are enforced by
clamping every iterate; continuous joints wrap. Random restarts draw from a seeded
``np.random.Generator`` so results are repeatable.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .errors import RobotError
from .robot import Robot


@dataclass(frozen=True, kw_only=True)
class IKOptions:
    """Options of :func:`solve_ik`. Tolerances are on the final pose error."""

    position_tolerance: float = 1e-4  # [m]
    orientation_tolerance: float = 1e-3  # [rad]
    max_iterations: int = 100  # per attempt
    max_attempts: int = 50  # restarts (the first attempt starts from q_seed)
    damping: float = 1e-6  # λ floor
    max_step: float = 0.5  # [rad] largest joint step per iteration
    time_limit: float = math.inf  # [s] over all attempts

    def __post_init__(self) -> None:
        for name in ("position_tolerance", "orientation_tolerance", "damping", "max_step", "time_limit"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and not math.isnan(v)):
                raise RobotError(f"IKOptions.{name} must be a positive number, got {v!r}")
        for name in ("max_iterations", "max_attempts"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise RobotError(f"IKOptions.{name} must be a positive integer, got {v!r}")


@dataclass(frozen=True)
class IKResult:
    success: bool
    q: np.ndarray | None  # group configuration, within limits (None if never converged)
    position_error: float  # [m] of the best iterate
    orientation_error: float  # [rad] of the best iterate
    attempts: int
    iterations: int
    time_s: float
    solutions: list[np.ndarray] = field(default_factory=list)  # solve_ik_many: all distinct ones

    def describe(self) -> str:
        return (
            f"IK {'solved' if self.success else 'failed'} after {self.attempts} attempts: best position "
            f"error {self.position_error * 1000:.2f} mm, orientation error {self.orientation_error:.4f} rad"
        )


def _as_se3(target: object):  # -> pin.SE3
    import pinocchio as pin

    if isinstance(target, pin.SE3):
        return target
    T = np.asarray(target, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise RobotError(f"IK target must be a 4x4 finite homogeneous matrix or pin.SE3, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6:
        raise RobotError("IK target rotation is not orthonormal")
    return pin.SE3(R, T[:3, 3])


class _Solver:
    """Levenberg-Marquardt on the pose of ``frame``, or of the point ``point`` of it (a frame
    with the same axes, its origin at ``point`` in ``frame``'s axes)."""

    def __init__(self, robot: Robot, frame: str | None, opts: IKOptions,
                 point: np.ndarray | None = None) -> None:
        import pinocchio as pin

        self.pin = pin
        self.r = robot
        self.fid = robot.frame_id(frame or robot.tip_frame)
        p = np.zeros(3) if point is None else np.asarray(point, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise RobotError(f"IK point must be 3 finite numbers [m], got {point!r}")
        self.fMp = pin.SE3(np.eye(3), p) if np.any(p) else None
        # LOCAL Jacobian of the point's frame from the frame's: the adjoint of the offset's inverse
        self.Ad = None if self.fMp is None else np.asarray(self.fMp.inverse().action)
        self.o = opts
        self.model, self.data = robot.model, robot.model.createData()
        self.lo = np.where(robot.continuous, -np.inf, robot.lower)
        self.hi = np.where(robot.continuous, np.inf, robot.upper)

    def errors(self, q: np.ndarray, target) -> tuple[np.ndarray, float, float, object]:
        pin = self.pin
        pin.forwardKinematics(self.model, self.data, self.r.to_pin(q))
        oMf = pin.updateFramePlacement(self.model, self.data, self.fid)
        if self.fMp is not None:
            oMf = oMf * self.fMp
        iMd = oMf.actInv(target)
        e = pin.log6(iMd).vector
        pe = float(np.linalg.norm(target.translation - oMf.translation))
        re = float(np.linalg.norm(pin.log3(iMd.rotation)))
        return e, pe, re, iMd

    def attempt(self, q: np.ndarray, target, deadline: float) -> tuple[np.ndarray, float, float, int, bool]:
        pin, o = self.pin, self.o
        q = np.clip(q, self.lo, self.hi)
        e, pe, re, iMd = self.errors(q, target)
        lam = 1e-3
        cost = float(e @ e)
        it = 0
        for it in range(1, o.max_iterations + 1):
            if pe <= o.position_tolerance and re <= o.orientation_tolerance:
                return q, pe, re, it, True
            if time.perf_counter() > deadline:
                break
            # group columns: a mimic joint following a group joint adds to its leader's column
            J = self.r.group_columns(np.asarray(pin.computeFrameJacobian(
                self.model, self.data, self.r.to_pin(q), self.fid, pin.LOCAL)).reshape(6, -1))
            if self.Ad is not None:
                J = self.Ad @ J
            Je = pin.Jlog6(iMd) @ J
            A = Je @ Je.T
            A[np.diag_indices(6)] += lam + o.damping
            dq = Je.T @ np.linalg.solve(A, e)
            n = float(np.linalg.norm(dq))
            if n > o.max_step:
                dq *= o.max_step / n
            q_new = np.clip(q + dq, self.lo, self.hi)
            e2, pe2, re2, iMd2 = self.errors(q_new, target)
            c2 = float(e2 @ e2)
            if c2 < cost:
                q, e, pe, re, iMd, cost = q_new, e2, pe2, re2, iMd2, c2
                lam = max(lam * 0.3, 1e-9)
            else:
                lam = min(lam * 10.0, 1e3)
                if lam >= 1e3:
                    break
        ok = pe <= o.position_tolerance and re <= o.orientation_tolerance
        return q, pe, re, it, ok


def _restarts(robot: Robot, q_seed: np.ndarray | None, rng: np.random.Generator):
    if q_seed is not None:
        yield np.asarray(q_seed, dtype=float)
    while True:
        yield robot.random_q(rng)


def solve_ik(
    robot: Robot,
    target: object,
    *,
    frame: str | None = None,
    q_seed: np.ndarray | None = None,
    rng: np.random.Generator | int | None = 0,
    options: IKOptions = IKOptions(),
    accept: Callable[[np.ndarray], bool] | None = None,
    point: np.ndarray | None = None,
) -> IKResult:
    """One IK solution for ``T_world_frame = target`` (4x4 or pin.SE3).

    ``accept`` (e.g. a collision check) can reject a converged solution; the search then
    restarts. The result is within joint limits; continuous joints are wrapped into [-pi, pi).
    ``point`` [m]: solve for the point of ``frame`` at ``point`` (in the frame's axes) to be at
    ``target``'s position, the frame's axes at its rotation (MoveIt's ``target_point_offset``).
    """
    res = solve_ik_many(
        robot, target, count=1, frame=frame, q_seed=q_seed, rng=rng, options=options, accept=accept,
        point=point,
    )
    return res


def solve_ik_many(
    robot: Robot,
    target: object,
    *,
    count: int = 8,
    min_distance: float = 0.1,
    frame: str | None = None,
    q_seed: np.ndarray | None = None,
    rng: np.random.Generator | int | None = 0,
    options: IKOptions = IKOptions(),
    accept: Callable[[np.ndarray], bool] | None = None,
    point: np.ndarray | None = None,
) -> IKResult:
    """Up to ``count`` distinct IK solutions (pairwise joint distance ≥ ``min_distance`` [rad]).

    Used for goal sets: several collision-free solutions let the planner pick the easiest.
    ``q`` of the result is the first solution found (the one from ``q_seed`` when it converges).
    ``point``: see :func:`solve_ik`.
    """
    if count < 1:
        raise RobotError(f"count must be >= 1, got {count}")
    T = _as_se3(target)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    s = _Solver(robot, frame, options, point)
    t0 = time.perf_counter()
    deadline = t0 + options.time_limit
    sols: list[np.ndarray] = []
    best = (math.inf, math.inf)
    iters = 0
    attempts = 0
    for q0 in _restarts(robot, q_seed, gen):
        if attempts >= options.max_attempts or time.perf_counter() > deadline:
            break
        attempts += 1
        q, pe, re, it, ok = s.attempt(q0, T, deadline)
        iters += it
        if pe + re < best[0] + best[1]:
            best = (pe, re)
        if not ok:
            continue
        q = robot.wrap(q)
        if not robot.within_limits(q):
            continue
        if any(np.linalg.norm(robot.distance(q, p)) < min_distance for p in sols):
            continue
        if accept is not None and not accept(q):
            continue
        sols.append(q)
        if len(sols) >= count:
            break
    if sols:
        pe, re = s.errors(sols[0], T)[1:3]
        best = (pe, re)
    return IKResult(
        success=bool(sols),
        q=sols[0] if sols else None,
        position_error=best[0],
        orientation_error=best[1],
        attempts=attempts,
        iterations=iters,
        time_s=time.perf_counter() - t0,
        solutions=sols,
    )
