"""The whole job: plan → simplify → re-validate → retime (TOPP-RA) → re-validate → analyse.

:func:`run` never hands back an invalid trajectory: the planned path is re-checked densely
(:mod:`manipplan.planning.solve`), the *timed* trajectory is checked for collisions along the
spline (it leaves the checked polyline; repaired by densifying) and for every joint limit at
1 kHz, and, with ``independent_check``, sampled again with the python-fcl backend. Whatever
fails is a :class:`~manipplan.planning.Status` with a message, never a silent result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import TimingError
from .planning.context import PlanningContext
from .planning.problem import PlanningProblem, PlanResult, Status
from .planning.solve import solve
from .singularity import SingularityPolicy


@dataclass(frozen=True, kw_only=True)
class PipelineOptions:
    """What happens after planning. Scalings are fractions of the robot's limits, in (0, 1]."""

    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    torque_limits: bool = False  # always time under joint-torque limits (URDF efforts, RNEA);
    # without it torque is still checked (robots with effort limits) and re-timed when exceeded
    jerk_scaling: float | None = None  # jerk-limited trajectory at this fraction of the jerk limits
    singularity_policy: SingularityPolicy = SingularityPolicy.WARN  # the strings warn/reject/replan are accepted
    min_manipulability: float = 1e-3
    min_sigma: float = 1e-2
    # python-fcl (an independent narrowphase) re-checks the timed trajectory at independent_step:
    # a second opinion for tests, benchmarks and the cautious (`--independent-check`); the default
    # guarantee is the certified check of the timed spline (continuous motion, coal + spheres)
    independent_check: bool = False
    independent_step: float = 0.01  # [rad] max joint motion between independently checked samples
    clearance_samples: int = 60
    analysis_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        from .errors import PlanningError

        for k in ("velocity_scaling", "acceleration_scaling"):
            v = getattr(self, k)
            if not (isinstance(v, int | float) and 0 < v <= 1):
                raise PlanningError(f"{k} must be in (0, 1], got {v!r}")
        j = self.jerk_scaling
        if j is not None and not (isinstance(j, int | float) and not isinstance(j, bool) and 0 < j <= 1):
            raise PlanningError(f"jerk_scaling must be None or in (0, 1], got {j!r}")
        try:
            object.__setattr__(self, "singularity_policy", SingularityPolicy(self.singularity_policy))
        except ValueError:
            raise PlanningError(
                f"singularity_policy must be warn, reject or replan, got {self.singularity_policy!r}"
            ) from None


@dataclass
class Outcome:
    """Everything the report needs. ``trajectory`` is set only when it passed every check
    (``status`` SOLVED), or, with status REJECTED_SINGULARITY, for inspection."""

    status: Status
    message: str
    problem: PlanningProblem
    plan: PlanResult
    options: PipelineOptions
    trajectory: Any = None  # timing.Trajectory
    trapezoidal_duration: float = math.nan  # [s]
    limit_report: Any = None  # timing.LimitReport
    timing: Any = None  # timing.checked.TimedResult (torque handling, jerk cost)
    peak_torque_pct: float = math.nan
    torque_per_joint_pct: dict[str, float] = field(default_factory=dict)
    singularity: Any = None  # singularity.SingularityResult
    clearance_t: np.ndarray | None = None
    clearance: np.ndarray | None = None
    min_clearance: float = math.nan  # [m]
    min_clearance_time: float = math.nan  # [s]
    min_clearance_pair: tuple[str, str] = ("", "")  # owners (link / object) of the closest pair
    clearance_pairs: list[tuple[str, str]] = field(default_factory=list)  # closest pair per sample
    independent_samples: int = 0
    checks: list[str] = field(default_factory=list)  # the collision checks the answer passed
    timings: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    replanned: bool = False  # planned again away from a singularity (the singularity "replan" policy)

    @property
    def ok(self) -> bool:
        return self.status is Status.SOLVED and self.trajectory is not None

    @property
    def saving_pct(self) -> float:
        if self.trajectory is None or not self.trapezoidal_duration > 0:
            return math.nan
        return 100.0 * (1.0 - self.trajectory.duration / self.trapezoidal_duration)


def run(problem: PlanningProblem, options: PipelineOptions | None = None, *,
        context: PlanningContext | None = None) -> Outcome:
    """Plan and time-parameterize ``problem``; see the module docstring for the checks.
    ``context``: what is derived from the problem (built here when not given)."""
    opts = options or PipelineOptions()
    context = context or PlanningContext(problem)
    t_start = time.perf_counter()
    res = solve(problem, context)
    out = Outcome(res.status, res.message, problem, res, opts, replanned=context.replan_round > 0)
    out.timings.update(res.timings)
    if not res.solved:
        return _finish(out, t_start)
    assert res.path is not None  # res.solved
    path, lower, upper = _timing_path(problem.robot, res.path)
    certified = _certified(problem, context)
    dense_path = certified is not None and bool(res.extra.get("grazing_segments"))
    if dense_path:  # the path itself passes within the certificate's tolerance (0.1 mm) of a body
        certified = None  # and was checked densely: so is its timed spline (no proof possible)
    clearance = _Clearance(out, certified)  # begun on each timed trajectory, beside its checks
    timed = _retime(out, path, lower, upper, certified, clearance)
    if timed is None or not _check_answer(out, timed, context, certified, dense_path):
        clearance.finish()  # not needed: let it end before the validator is used again
        return _finish(out, t_start)
    t2 = time.perf_counter()
    sing = _analyse(out, path, clearance)
    out.timings["analysis"] = time.perf_counter() - t2 + clearance.start_time
    out.trajectory = timed.trajectory
    from .singularity import SingularityStatus

    if sing.status is SingularityStatus.REJECTED and opts.singularity_policy is SingularityPolicy.REPLAN \
            and context.replan_round == 0:
        return _replan_away(out, context, sing.message)
    if sing.status is SingularityStatus.REJECTED:
        out.status = Status.REJECTED_SINGULARITY
        out.message = sing.message
    elif sing.status is SingularityStatus.WARNED:
        out.warnings.append(sing.message)
    return _finish(out, t_start)


def _finish(out: Outcome, t_start: float) -> Outcome:
    """``out`` with its total wall time since ``t_start``."""
    out.timings["total"] = time.perf_counter() - t_start
    return out


def _timing_path(robot: Any, path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN401
    """The path to time (continuous joints unwrapped, so the spline takes the short way round) and
    its position bounds (none for continuous joints)."""
    if robot.continuous.any():
        path = path.copy()
        path[:, robot.continuous] = np.unwrap(path[:, robot.continuous], axis=0)
    lower = np.where(robot.continuous, -1e9, robot.lower)
    upper = np.where(robot.continuous, 1e9, robot.upper)
    return path, lower, upper


def _collision_free_fn(problem: PlanningProblem) -> Any:  # noqa: ANN401
    """``Q (M, n) -> bool (M,)``: the checker's batch check, and on the constraints when the
    problem has any."""
    checker, robot = problem.checker, problem.robot
    if not problem.constraints:
        return checker.is_valid_batch
    from .planning.constraints import path_angles

    def valid_fn(Q: np.ndarray) -> np.ndarray:  # collision-free and on the constraint
        ok = checker.is_valid_batch(Q)
        for c in problem.constraints:
            ok &= path_angles(robot, c, Q) <= c.tolerance + 1e-9
        return ok

    return valid_fn


def _retime(out: Outcome, path: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            certified: Any, clearance: _Clearance) -> Any:  # noqa: ANN401
    """TOPP-RA, then limits at 1 kHz (torque whenever the robot has effort limits), jerk: the
    ``TimedResult``, or None with ``out`` saying why. The timed spline is certified piece by piece
    while retiming (continuous motion; the pieces refused are densified), instead of sampled and
    certified again afterwards."""
    from .timing.checked import time_path

    problem, opts = out.problem, out.options
    t0 = time.perf_counter()
    certify = certified.piece_certifier if certified is not None and not problem.constraints else None
    try:
        timed = time_path(
            problem.robot, path, velocity_scaling=opts.velocity_scaling,
            acceleration_scaling=opts.acceleration_scaling, torque=opts.torque_limits,
            jerk=opts.jerk_scaling, is_collision_free=_collision_free_fn(problem),
            position_lower=lower, position_upper=upper, certify=certify, on_retimed=clearance.start,
        )
    except TimingError as exc:
        out.status, out.message = Status.TIMING_FAILED, f"time parameterization failed: {exc}"
        out.timings["retime"] = time.perf_counter() - t0
        return None
    out.timing = timed
    traj = timed.trajectory
    out.timings["retime"] = time.perf_counter() - t0 - timed.timings.get("check", 0.0) - clearance.start_time
    if traj.path_repairs:
        out.warnings.append(
            f"the timed spline cut a corner into collision; repaired by densifying the path "
            f"({traj.path_repairs} passes, {traj.inserted_waypoints} waypoints inserted)"
        )
    return timed


def _check_answer(out: Outcome, timed: Any, context: PlanningContext, certified: Any,  # noqa: ANN401
                  dense_path: bool) -> bool:
    """The checks of the timed trajectory (limits, collision, the independent one on request),
    recorded in ``out``: False (with the status and message set) when one fails."""
    t1 = time.perf_counter() - timed.timings.get("check", 0.0)
    ok = _check_limits(out, timed) and _check_collisions(out, timed.trajectory, context, certified, dense_path)
    if ok:
        out.timings["check"] = time.perf_counter() - t1
    return ok


def _check_limits(out: Outcome, timed: Any) -> bool:  # noqa: ANN401
    """The limit report of the timed trajectory (checked at 1 kHz while timing) and the torque
    utilisation; False when a limit is violated or it does not start and end at rest."""
    lim = timed.limits
    robot = out.problem.robot
    out.limit_report = lim
    if not lim.ok or not lim.at_rest:
        out.status = Status.TIMING_FAILED
        out.message = f"the timed trajectory violates a limit: {lim.summary()}"
        return False
    util = lim.torque_utilisation  # checked at 1 kHz whenever the robot has effort limits
    if util is not None:
        out.torque_per_joint_pct = {n: 100.0 * float(u) for n, u in zip(robot.joint_names, util, strict=True)}
        out.peak_torque_pct = max(out.torque_per_joint_pct.values())
    return True


def _check_collisions(out: Outcome, traj: Any, context: PlanningContext, certified: Any,  # noqa: ANN401
                      dense_path: bool) -> bool:
    """The collision checks of the path and of the timed trajectory, listed in ``out.checks``;
    False when the timed trajectory fails one."""
    from .timing import TimingOptions, collision_samples

    problem, opts = out.problem, out.options
    out.checks.extend(_path_checks(problem, out.plan))
    # the timed spline, certified free as a continuous motion (it leaves the checked polyline);
    # free when retiming certified this very spline
    if certified is not None:
        tc = certified.validate_trajectory(traj)
        if not tc.ok:
            out.status = Status.INVALID_PATH
            out.message = f"the timed trajectory failed the certified check on spline piece {tc.segment}: {tc.evidence}"
            return False
        out.checks.append("timed trajectory: certified free (continuous motion, coal + sphere bounds)")
    else:
        out.checks.append(f"timed trajectory: {problem.checker.backend} at {TimingOptions().collision_step:g} rad "
                          "(during retiming)" + ("; not certifiable: its path grazes a body" if dense_path else ""))
    if not opts.independent_check:
        return True
    # independent collision check along the timed spline
    indep = context.validator
    _t, qs = collision_samples(traj, max_step=opts.independent_step, rate_hz=100.0)
    ok = indep.is_valid_batch(qs)
    out.independent_samples = len(qs)
    if not ok.all():
        k = int(np.argmin(ok))
        out.status = Status.INVALID_PATH
        out.message = (f"the timed trajectory failed the independent {indep.backend} check at "
                       f"t={_t[k]:.3f} s: {indep.explain(qs[k])}")
        return False
    out.checks.append(f"timed trajectory: independent {indep.backend} check at {opts.independent_step:g} rad "
                      f"({len(qs)} samples)")
    return True


def _analyse(out: Outcome, path: np.ndarray, clearance: _Clearance) -> Any:  # noqa: ANN401
    """Analysis of the checked trajectory: trapezoidal baseline, singularities (the
    ``SingularityResult``, returned and kept in ``out``), clearance (``clearance``: the profile
    begun on the trajectory while it was checked)."""
    from .singularity import SingularityOptions, filter_trajectory, robot_jacobians
    from .timing import trapezoidal

    problem, opts = out.problem, out.options
    robot, traj = problem.robot, out.timing.trajectory
    scaled_v = robot.velocity_limits * opts.velocity_scaling
    scaled_a = robot.acceleration_limits * opts.acceleration_scaling
    try:
        out.trapezoidal_duration = float(trapezoidal(path, scaled_v, scaled_a).duration)
    except TimingError as exc:  # pragma: no cover - same inputs as retime
        out.warnings.append(f"trapezoidal baseline failed: {exc}")
    sopts = SingularityOptions(policy=opts.singularity_policy,
                               min_manipulability=opts.min_manipulability, min_sigma=opts.min_sigma)
    sing = filter_trajectory(traj, robot.jacobian, options=sopts, rate_hz=opts.analysis_rate_hz,
                             jacobians_fn=robot_jacobians(robot))
    out.singularity = sing
    clearance.record(traj)
    return sing


def _replan_away(out: Outcome, context: PlanningContext, why: str) -> Outcome:
    """The singularity "replan" policy: plan again with near-singular configurations treated as
    invalid (once); the first answer's timings kept as ``first_*``."""
    from dataclasses import replace as _replace

    from .planning.guard import SingularityGuard

    problem, opts = out.problem, out.options
    guard = SingularityGuard(problem.planner_checker, opts.min_manipulability)
    again = _replace(problem, planning_checker=guard)  # type: ignore[arg-type]  # a checker proxy
    again_context = context.for_problem(again)
    again_context.replan_round = context.replan_round + 1
    second = run(again, opts, context=again_context)
    second.warnings.insert(0, f"first trajectory rejected ({why}); re-planned with "
                              f"manipulability >= {opts.min_manipulability:g} enforced")
    for name, val in out.timings.items():
        second.timings[f"first_{name}"] = val
    if second.status is not Status.SOLVED:
        second.status = Status.REJECTED_SINGULARITY
        second.message = f"re-planning away from the singularity failed ({second.message or second.status.value}); {why}"
    return second


def _certified(problem: PlanningProblem, context: PlanningContext) -> Any:  # noqa: ANN401
    """The problem's certified validator (a CertifiedValidator, built once in ``context``), or None
    when it cannot be built for this robot (e.g. helical joints) or the problem asks for discrete
    edge validation."""
    if problem.settings.edge_validation != "certified":
        return None
    from .errors import BackendNotFound

    try:
        return context.certified_validator
    except (BackendNotFound, ImportError):  # pragma: no cover - no numba / unsupported joints
        return None


def _path_checks(problem: PlanningProblem, res: PlanResult) -> list[str]:
    """What the returned path was checked with (solve's validate_for_return)."""
    s = problem.settings
    v = res.validation
    first = (f"path: certified free (continuous motion, {problem.checker.backend} + sphere bounds)"
             if getattr(v, "method", "") == "certified"
             else f"path: {problem.checker.backend} at {s.validation_resolution:g} rad")
    out = [first]
    if s.validation_backend != problem.checker.backend:
        out.append(f"path: independent {s.validation_backend} check at {s.validation_resolution:g} rad")
    return out


class _Clearance:
    """The clearance profile of the answer's trajectory at ``options.clearance_samples`` times,
    computed once. ``start(traj)`` (time_path's ``on_retimed``) begins it on each timed trajectory:
    with the compiled certified search the profile runs on the library's own thread while the
    trajectory's limits, its checks and the singularity filter run here; ``record(traj)`` puts it
    in the outcome (computing it now if it was begun on another trajectory, or never)."""

    def __init__(self, out: Outcome, certified: Any) -> None:  # noqa: ANN401
        self.out, self.certified = out, certified
        self.traj: Any = None
        self.ts: np.ndarray | None = None
        self.pending: Any = None  # () -> (d, arg)
        self.start_time = 0.0  # [s] spent beginning it (counted in "analysis")

    def _samples(self, traj: Any) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN401
        ts = np.linspace(0.0, traj.duration, max(2, self.out.options.clearance_samples))
        return ts, traj.sample(ts)[0]

    def start(self, traj: Any) -> None:  # noqa: ANN401
        if self.certified is None or self.certified.native_search is None:
            return  # computed in record(), as it always was
        t0 = time.perf_counter()
        self.finish()
        self.ts, qs = self._samples(traj)
        self.traj, self.pending = traj, self.certified.clearance_profile_start(qs)
        self.start_time += time.perf_counter() - t0

    def finish(self) -> Any:  # noqa: ANN401
        """Wait for the profile begun last (its (d, arg), or None)."""
        pending, self.pending = self.pending, None
        return pending() if pending is not None else None

    def record(self, traj: Any) -> None:  # noqa: ANN401
        out, certified = self.out, self.certified
        if traj is self.traj and self.pending is not None:
            ts, (d, arg) = self.ts, self.finish()
            pairs = [certified.pair_names(int(a)) if a >= 0 else ("", "") for a in arg]
        else:
            self.finish()
            ts, qs = self._samples(traj)
            d, pairs = _clearance(out.problem, qs, certified)
        assert ts is not None
        out.clearance_pairs = pairs
        out.clearance_t, out.clearance = ts, d
        if np.isfinite(d).any():
            k = int(np.nanargmin(d))
            out.min_clearance, out.min_clearance_time = float(d[k]), float(ts[k])
            out.min_clearance_pair = out.clearance_pairs[k]


def _clearance(problem: PlanningProblem, qs: np.ndarray, certified: Any) -> tuple[np.ndarray, list[tuple[str, str]]]:  # noqa: ANN401
    """The clearance of each row of ``qs`` and its closest pair. From the sphere model's distance
    bounds, with coal's exact distance only for the pairs that can be the closest; the plain coal
    query per state otherwise."""
    if certified is not None:
        d, arg = certified.clearance_profile(qs)
        return d, [certified.pair_names(int(a)) if a >= 0 else ("", "") for a in arg]
    if hasattr(problem.checker, "closest"):
        rows = [problem.checker.closest(q) for q in qs]
        return np.array([r[0] for r in rows]), [(r[1], r[2]) for r in rows]
    return np.array([problem.checker.min_distance(q) for q in qs]), [("", "")] * len(qs)
