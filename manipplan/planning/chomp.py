"""CHOMP-style trajectory optimisation (Ratliff et al., "CHOMP: Gradient optimization
techniques for efficient motion planning", ICRA 2009).

The trajectory is ``K`` joint-space waypoints ``xi`` (K, dof) between the fixed start and goal,
on a uniform time grid ``dt = 1 / (K + 1)`` over [0, 1]. The objective is

    U(xi) = U_smooth + lambda * U_obs
    U_smooth = 1/2 * integral |xi'(t)|^2 dt      = 1 / (2 dt) * sum_k |xi_{k+1} - xi_k|^2
    U_obs    = integral sum_b c(d_b(xi(t))) dt  = dt * sum_k sum_b c(d_b(xi_k))
               (times |x_b'(t)|, the workspace speed of the ball, with ``velocity_weighting``)

where ``b`` runs over the *control points*: the covering spheres of the robot's collision meshes
(and attached objects) that the fast coal checker builds (``FastCoalChecker.model``: centre in
its joint frame, radius). ``d_b`` is the signed distance from ball ``b`` to the nearest world
obstacle it is checked against (allowed-collision pairs are skipped), minus the checker's
padding; obstacles are solid primitives with analytic signed distance and gradient (box, sphere,
cylinder, capsule; meshes as their local bounding box, as the broadphase does). ``c`` is CHOMP's
cost: 0 for d > eps, (eps - d)^2 / (2 eps) for 0 <= d <= eps, eps / 2 - d for d < 0.

The gradient of the ball cost is mapped to joint space through the Pinocchio Jacobian of the
ball centre (world-aligned joint Jacobian shifted to the point: ``J_p = J_lin + J_ang x (p - o)``).
The update is CHOMP's covariant step ``xi <- xi - eta * M^-1 grad U`` with the smoothness metric
``M = A / dt`` (A = tridiag(-1, 2, -1), inverted once), so the smoothness part is exactly
``eta * (xi - straight line)``; the step is capped at ``max_step`` rad per waypoint and
projected onto the joint limits.

The balls cover the link meshes (conservative) and self-collision is not in the objective, so
the optimiser never decides validity: iterates are checked densely with the problem's planning
checker at ``settings.resolution`` and only a checked iterate is ever returned as valid.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from .control_points import ControlPoints, control_points, primitive_sdf  # noqa: F401  (public here too)
from .params import resolve_params, spec_defaults
from .problem import Status
from .protocol import PlannerOutput, nearest_goal, refuse_constraints

if TYPE_CHECKING:
    from ..collision.base import CollisionChecker
    from ..paths import PathCheck
    from ..robot import Robot
    from .context import PlanningContext
    from .problem import PlanningProblem


# Dense checks of iterates (the optimiser's objective never decides validity). The objective
# falls monotonically, so the final iterate of an attempt is always checked; on the way, iterates
# are checked every _CHECK_EVERY iterations, or every _CHECK_NEAR while no valid iterate is known
# and every ball is at most _CHECK_MARGIN deep (the balls over-approximate the links).
_CHECK_MARGIN = 0.03  # [m]
_CHECK_EVERY = 10
_CHECK_NEAR = 2
_CONVERGED_RTOL = 1e-5  # relative objective change per iteration that counts as stalled
_CONVERGED_ITERS = 5
SUBSTEPS = 2  # obstacle-cost samples per trajectory segment (waypoints and midpoints)
LIMIT_MARGIN = 0.02  # [rad] optimised waypoints keep this far inside the joint limits


# --------------------------------------------------------------------------- objective
def chomp_cost(d: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """CHOMP's obstacle cost c(d) and dc/dd (Ratliff et al. 2009, eq. 14)."""
    with np.errstate(invalid="ignore"):
        c = np.where(d < 0, 0.5 * eps - d, np.where(d <= eps, (eps - d) ** 2 / (2 * eps), 0.0))
        dc = np.where(d < 0, -1.0, np.where(d <= eps, (d - eps) / eps, 0.0))
    return c, dc


@dataclass(frozen=True)
class ObstacleStats:
    """Sphere-model summary of a trajectory."""

    min_clearance: float  # [m] smallest ball clearance over the interior waypoints
    n_penetrating: int  # (waypoint, ball) pairs with clearance < 0


class ChompObjective:
    """U(xi) = U_smooth + weight * U_obs for interior waypoints xi (K, dof); see the module doc."""

    def __init__(self, points: ControlPoints, q_start: np.ndarray, q_goal: np.ndarray, waypoints: int, *,
                 epsilon: float, weight: float, velocity_weighting: bool = False,
                 substeps: int = SUBSTEPS) -> None:
        K = int(waypoints)
        if K < 1:
            raise PlanningError("CHOMP needs at least one interior waypoint")
        if int(substeps) < 1:
            raise PlanningError("CHOMP substeps must be >= 1")
        self.points = points
        self.K = K
        self.dt = 1.0 / (K + 1)
        self.q_start = np.asarray(q_start, dtype=float)
        self.q_goal = np.asarray(q_goal, dtype=float)
        self.epsilon = float(epsilon)
        self.weight = float(weight)
        self.velocity_weighting = bool(velocity_weighting)
        A = 2.0 * np.eye(K) - np.eye(K, k=1) - np.eye(K, k=-1)
        self.A = A
        self.A_inv = np.linalg.inv(A)
        s = np.arange(1, K + 1, dtype=float)[:, None] * self.dt
        self.line = self.q_start + s * (self.q_goal - self.q_start)
        C_ends, _ = points.kinematics(np.vstack([self.q_start, self.q_goal]), jacobians=False)
        self._C_start, self._C_goal = C_ends[0], C_ends[1]
        # obstacle samples: `substeps` per segment, on the joint-space polyline (start and goal
        # excluded: their cost is constant); W maps [start; xi; goal] to the samples
        sub = int(substeps)
        self.substeps = sub
        S = (K + 1) * sub - 1
        W = np.zeros((S, K + 2))
        for j in range(1, S + 1):
            i, r = divmod(j, sub)
            W[j - 1, i] = 1.0 - r / sub
            if r:
                W[j - 1, i + 1] = r / sub
        self._W = W
        self._W_int = W[:, 1:-1].copy()
        self.h = self.dt / sub  # [time] between samples

    def smoothness(self, xi: np.ndarray) -> tuple[float, np.ndarray]:
        """U_smooth and its gradient (K, dof)."""
        full = np.vstack([self.q_start, xi, self.q_goal])
        D = np.diff(full, axis=0)
        return 0.5 / self.dt * float(np.sum(D * D)), (self.A @ (xi - self.line)) / self.dt

    def samples(self, xi: np.ndarray) -> np.ndarray:
        """The configurations (S, dof) the obstacle cost is evaluated at."""
        return self._W @ np.vstack([self.q_start, xi, self.q_goal])

    def obstacle(self, xi: np.ndarray, gradient: bool = True) -> tuple[float, np.ndarray | None, ObstacleStats]:
        """U_obs (unweighted), its gradient (K, dof) and sphere statistics (over the samples)."""
        pts = self.points
        Qs = self.samples(xi)
        oMi = pts.joint_placements(Qs)
        C = pts.centres(oMi)
        d, g, _near = pts.clearance(C)  # (S, B)
        c, dc = chomp_cost(d, self.epsilon)
        fin = d[np.isfinite(d)]
        stats = ObstacleStats(float(fin.min()) if fin.size else math.inf, int(np.sum(d < 0)))
        h = self.h
        if not self.velocity_weighting:
            U = h * float(c.sum())
            Gx = (h * dc)[..., None] * g if gradient else None
        else:
            full = np.concatenate([self._C_start[None], C, self._C_goal[None]], axis=0)
            v = (full[2:] - full[:-2]) / (2 * h)  # (S, B, 3) ball velocity at each sample
            sp = np.linalg.norm(v, axis=-1)
            U = h * float(np.sum(c * sp))
            Gx = None
            if gradient:
                u = v / np.where(sp > 0, sp, 1.0)[..., None]
                Wv = 0.5 * c[..., None] * u  # d(h c_s |v_s|) / d x_{s+1} (and minus for x_{s-1})
                Gx = (h * sp * dc)[..., None] * g
                Gx[1:] += Wv[:-1]
                Gx[:-1] -= Wv[1:]
        if not gradient or Gx is None:
            return U, None, stats
        # only balls with a nonzero workspace gradient need a Jacobian
        n, b = np.nonzero(np.any(Gx != 0.0, axis=-1))
        Gs = np.zeros((len(Qs), len(self.q_start)))
        if len(n):
            J = pts.point_jacobians(oMi, C, n, b)  # (M, 3, dof)
            np.add.at(Gs, n, np.einsum("mi,mij->mj", Gx[n, b], J))
        return U, self._W_int.T @ Gs, stats

    def value(self, xi: np.ndarray) -> float:
        """U(xi) with this objective's weight."""
        return self.smoothness(xi)[0] + self.weight * self.obstacle(xi, gradient=False)[0]


# --------------------------------------------------------------------------- optimiser
@dataclass
class ChompRun:
    """What :func:`optimise` did."""

    xi: np.ndarray  # best valid iterate, else the last one
    valid: bool
    objective: float  # U(xi) at the base weight
    iterations: int
    timed_out: bool
    check: PathCheck | None  # the last failed dense check (evidence), if no valid iterate
    stats: ObstacleStats | None
    attempts: int


@dataclass
class _Best:
    """The lowest-objective iterate that passed the dense check so far, and the last failed check."""

    validate: Callable[[np.ndarray], PathCheck]
    xi: np.ndarray | None = None
    U: float = math.inf
    last_check: PathCheck | None = None

    def offer(self, xi: np.ndarray, U: float) -> None:
        """Check ``xi`` (objective ``U`` at the base weight); keep it if valid and better."""
        chk = self.validate(xi)
        if chk.ok:
            if U < self.U:
                self.xi, self.U = xi.copy(), U
        else:
            self.last_check = chk


@dataclass
class _Descent:
    """One descent attempt's settings (see :func:`optimise`) and the running step count."""

    obj: ChompObjective
    lower: np.ndarray
    upper: np.ndarray
    learning_rate: float
    max_step: float
    iterations: int
    t_end: float
    steps: int = 0

    def line_search(self, xi: np.ndarray, direction: np.ndarray, scale: float, alpha: float, U: float,
                    weight: float) -> tuple | None:
        """Backtracking along ``direction``: the first step (halving ``alpha``) that lowers U (no
        limit cycles); (cand, Us, Uo, Go, stats, alpha), or None at a (local) minimum."""
        obj = self.obj
        while alpha > 1e-3:
            cand = np.clip(xi + alpha * scale * direction, self.lower, self.upper)
            Us2, _ = obj.smoothness(cand)
            Uo2, Go2, st2 = obj.obstacle(cand)
            if Us2 + weight * Uo2 < U:
                return cand, Us2, Uo2, Go2, st2, alpha
            alpha *= 0.5
        return None

    def run(self, xi: np.ndarray, weight: float, best: _Best) -> tuple[np.ndarray, ObstacleStats, bool]:
        """Covariant descent from ``xi`` at obstacle weight ``weight``, offering iterates to ``best``
        (dense checks spaced as the module constants say). Returns (last iterate, its obstacle
        statistics, timed out)."""
        obj, base_w = self.obj, self.obj.weight
        Us, _ = obj.smoothness(xi)
        Uo, Go, stats = obj.obstacle(xi)
        alpha, stall = 1.0, 0
        for it in range(self.iterations):
            if time.perf_counter() > self.t_end:
                return xi, stats, True
            U_base = Us + base_w * Uo
            every = _CHECK_NEAR if best.xi is None and stats.min_clearance > -_CHECK_MARGIN else _CHECK_EVERY
            if it % every == 0 and U_base < best.U - 1e-12:
                best.offer(xi, U_base)
            if Go is None:
                raise PlanningError("CHOMP: the obstacle cost returned no gradient")
            U = Us + weight * Uo
            direction = -((xi - obj.line) + weight * obj.dt * (obj.A_inv @ Go))  # -M^-1 grad U
            m = float(np.abs(direction).max())
            if m < 1e-12:
                break
            scale = min(self.learning_rate, self.max_step / m)  # trust region: <= max_step per waypoint
            self.steps += 1
            found = self.line_search(xi, direction, scale, alpha, U, weight)
            if found is None:  # no descent along the covariant direction: a (local) minimum
                break
            xi, Us2, Uo2, Go, stats, alpha = found
            gain = U - (Us2 + weight * Uo2)
            Us, Uo = Us2, Uo2
            alpha = min(1.0, 2.0 * alpha)
            stall = stall + 1 if gain <= _CONVERGED_RTOL * max(1.0, abs(U)) else 0
            if stall >= _CONVERGED_ITERS:
                break
        return xi, stats, False


def optimise(
    obj: ChompObjective,
    xi0: np.ndarray,
    *,
    validate: Callable[[np.ndarray], PathCheck],
    lower: np.ndarray,
    upper: np.ndarray,
    learning_rate: float,
    max_step: float,
    iterations: int,
    t_end: float,
    start_valid: bool = False,
    restarts: int = 0,
    rng: np.random.Generator | None = None,
) -> ChompRun:
    """Covariant gradient descent from ``xi0``; returns the lowest-objective iterate that passed
    ``validate`` (a dense path check), else the last iterate with the last failed check.

    When an attempt converges (or runs out of iterations) with no valid iterate and
    ``restarts`` remain, the next attempt raises the obstacle weight x4 (first) or restarts from
    the straight line plus a smooth random perturbation drawn from N(0, A^-1) (then).
    """
    rng = rng or np.random.default_rng(0)
    base_w = obj.weight
    xi = np.clip(xi0, lower, upper)
    best = _Best(validate)
    if start_valid:
        best.xi, best.U = xi.copy(), obj.value(xi)
    descent = _Descent(obj, lower, upper, learning_rate, max_step, iterations, t_end)
    attempt = 0
    weight = base_w
    L = np.linalg.cholesky(obj.A_inv)
    while True:
        xi, stats, timed_out = descent.run(xi, weight, best)
        if not timed_out or best.xi is None:  # the final iterate (after the last step)
            Uf = obj.smoothness(xi)[0] + base_w * obj.obstacle(xi, gradient=False)[0]
            if Uf < best.U:
                best.offer(xi, Uf)
        if best.xi is not None or timed_out or attempt >= restarts:
            break
        attempt += 1
        if attempt == 1:
            weight = 4.0 * base_w
        else:
            noise = L @ rng.standard_normal(xi.shape)
            noise *= 0.5 / max(1e-9, float(np.abs(noise).max()))  # [rad] largest displacement
            xi = np.clip(obj.line + noise, lower, upper)
    if best.xi is not None:
        return ChompRun(best.xi, True, best.U, descent.steps, timed_out, None, stats, attempt + 1)
    U_last = obj.smoothness(xi)[0] + base_w * obj.obstacle(xi, gradient=False)[0]
    return ChompRun(xi, False, U_last, descent.steps, timed_out, best.last_check, stats, attempt + 1)


# --------------------------------------------------------------------------- helpers
def waypoint_box(robot: Robot, q_start: np.ndarray, q_goal: np.ndarray, K: int, *,
                 margin: float = LIMIT_MARGIN, ramp: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """Per-waypoint bounds (K, dof) for K interior waypoints: the joint limits shrunk by
    ``margin`` [rad], relaxed near an end that lies within the margin (linearly over ``ramp`` of
    the trajectory), so the path leaves such an end instead of riding along the limit."""
    lo0, hi0 = joint_box(robot, margin=margin)
    s = (np.arange(1, K + 1, dtype=float) / (K + 1))[:, None]
    w0 = np.clip(1.0 - s / ramp, 0.0, 1.0)  # weight of the start's relaxation
    w1 = np.clip(1.0 - (1.0 - s) / ramp, 0.0, 1.0)
    with np.errstate(invalid="ignore"):  # inf - inf on continuous joints
        lo = lo0 - w0 * np.maximum(0.0, lo0 - q_start) - w1 * np.maximum(0.0, lo0 - q_goal)
        hi = hi0 + w0 * np.maximum(0.0, q_start - hi0) + w1 * np.maximum(0.0, q_goal - hi0)
    lo = np.where(robot.continuous, -np.inf, lo)
    hi = np.where(robot.continuous, np.inf, hi)
    return lo, hi


def joint_box(robot: Robot, *ends: np.ndarray, margin: float = LIMIT_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits shrunk by ``margin`` [rad] (continuous joints: unbounded), widened again
    to contain the given end configurations. Optimised paths are projected onto this box: a path
    riding exactly on a limit makes the timed spline overshoot it."""
    lo = np.where(robot.continuous, -np.inf, robot.lower + margin)
    hi = np.where(robot.continuous, np.inf, robot.upper - margin)
    for q in ends:
        lo = np.minimum(lo, q)
        hi = np.maximum(hi, q)
    return lo, hi


def _unwrap(robot: Robot, path: np.ndarray) -> np.ndarray:
    """The path with continuous joints unwrapped (consecutive differences taken the short way)."""
    path = np.asarray(path, dtype=float)
    out = np.empty_like(path)
    out[0] = path[0]
    for i in range(1, len(path)):
        out[i] = out[i - 1] + robot.distance(path[i - 1], path[i])
    return out


def _assemble(robot: Robot, q_start: np.ndarray, xi: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    mid = robot.wrap(xi) if robot.continuous.any() else xi
    return np.vstack([q_start, mid, q_goal])


def resample_keep_vertices(path: np.ndarray, segments: int) -> np.ndarray:
    """The polyline ``path`` (M, dof) resampled to about ``segments`` segments of similar length,
    keeping every vertex (so the resampled path is the same polyline)."""
    path = np.asarray(path, dtype=float)
    L = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = float(L.sum())
    if total <= 0 or len(path) < 2:
        return path.copy()
    n = np.maximum(1, np.round(segments * L / total).astype(int))
    parts = [path[:1]]
    for i in range(len(L)):
        s = np.arange(1, n[i] + 1, dtype=float)[:, None] / n[i]
        parts.append(path[i] + s * (path[i + 1] - path[i]))
    return np.vstack(parts)


def _validator(problem: PlanningProblem, checker: CollisionChecker, q_start: np.ndarray,
               q_goal: np.ndarray) -> Callable[[np.ndarray], PathCheck]:
    from ..paths import validate_path

    robot = problem.robot
    res = problem.settings.resolution

    def check(xi: np.ndarray) -> PathCheck:
        return validate_path(robot, checker, _assemble(robot, q_start, xi, q_goal), res)

    return check


def _evidence(check: PathCheck | None, n_segments: int) -> str:
    if check is None:
        return "no dense check failed (time ran out first)"
    where = f"segment {check.segment} of {n_segments}" if check.segment is not None else "?"
    return f"{check.evidence or check.limit_violation} on {where}"


# --------------------------------------------------------------------------- planner / smoother
def _points(problem: PlanningProblem, context: PlanningContext | None) -> ControlPoints:
    return context.control_points if context is not None else control_points(problem)


def plan_chomp(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "CHOMP" planner: optimise from the straight joint-space line to the nearest goal."""
    refuse_constraints(problem, "CHOMP")
    s = problem.settings
    t0 = time.perf_counter()
    p = resolve_params("CHOMP", spec_defaults("CHOMP"), s.params)
    robot = problem.robot
    q0 = problem.q_start
    qg = nearest_goal(problem, q0)
    qg_unwrapped = q0 + robot.distance(q0, qg)
    pts = _points(problem, context)
    obj = ChompObjective(pts, q0, qg_unwrapped, p["waypoints"], epsilon=p["epsilon"],
                         weight=p["obstacle_weight"], velocity_weighting=p["velocity_weighting"])
    xi0 = obj.line.copy()
    U0 = obj.value(xi0)
    lo, hi = waypoint_box(robot, q0, qg_unwrapped, obj.K)
    run = optimise(obj, xi0, validate=_validator(problem, problem.planner_checker, q0, qg), lower=lo, upper=hi,
                   learning_rate=p["learning_rate"], max_step=p["max_step"], iterations=p["iterations"],
                   t_end=t0 + s.time_limit, restarts=p["restarts"], rng=np.random.default_rng(s.seed))
    params = {k: str(v) for k, v in p.items()}
    extra: dict[str, Any] = {
        "objective_before": U0,
        "objective_after": run.objective,
        "iterations": run.iterations,
        "attempts": run.attempts,
        "min_sphere_clearance": run.stats.min_clearance if run.stats else math.nan,
    }
    if run.valid:
        return PlannerOutput(status=Status.SOLVED, path=_assemble(robot, q0, run.xi, qg), params=params,
                             vertices=obj.K + 2, extra=extra)
    status = Status.TIMEOUT if run.timed_out else Status.APPROXIMATE
    why = (f"time limit {s.time_limit:g} s reached" if run.timed_out
           else f"converged in collision ({run.attempts} attempt(s))")
    msg = (f"CHOMP: the optimised trajectory still collides after {run.iterations} iterations, {why}: "
           f"{_evidence(run.check, obj.K + 1)}")
    return PlannerOutput(status=status, message=msg, params=params, vertices=obj.K + 2, extra=extra)


@dataclass(frozen=True)
class SmoothResult:
    """What :func:`chomp_smooth` returns: ``path`` is the smoothed path when ``improved``, else
    the input path; the objectives are of the resampled input and of ``path``."""

    path: np.ndarray
    improved: bool
    objective_before: float
    objective_after: float
    iterations: int
    message: str = ""


def chomp_smooth(
    problem: PlanningProblem,
    path: np.ndarray,
    *,
    params: dict[str, Any] | None = None,
    time_limit: float | None = None,
    checker: CollisionChecker | None = None,
    context: PlanningContext | None = None,
) -> SmoothResult:
    """CHOMP-optimise a (valid) path between its ends; keep the result only if it passes the
    dense check with ``checker`` (default: the problem's planning checker) at
    ``settings.resolution``, else return ``path`` unchanged.

    The path is resampled to about ``waypoints`` + 1 segments keeping its vertices (the same
    polyline), so ``objective_before`` is the objective of the input path itself.
    ``params``: the CHOMP parameters (``iterations``, ``learning_rate``, ``obstacle_weight``,
    ``epsilon``, ``waypoints``, ``max_step``, ``velocity_weighting``); ``time_limit`` [s]
    defaults to ``settings.simplify_time_limit``.
    """
    defaults = {k: v for k, v in spec_defaults("CHOMP").items() if k != "restarts"}
    p = resolve_params("chomp_smooth", defaults, params or {})
    t0 = time.perf_counter()
    robot = problem.robot
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if len(path) < 2:
        raise PlanningError("chomp_smooth needs a path of at least 2 waypoints")
    checker = checker or problem.planner_checker
    un = _unwrap(robot, path)
    dense = resample_keep_vertices(un, p["waypoints"] + 1)
    q0, qg = path[0], path[-1]
    obj = ChompObjective(_points(problem, context), un[0], un[-1], len(dense) - 2, epsilon=p["epsilon"],
                         weight=p["obstacle_weight"], velocity_weighting=p["velocity_weighting"])
    U0 = obj.value(dense[1:-1])  # the input path itself
    validate = _validator(problem, checker, q0, qg)
    lo, hi = waypoint_box(robot, un[0], un[-1], obj.K)
    xi0 = np.clip(dense[1:-1], lo, hi)  # off the joint limits (the input may ride on one)
    start_valid = validate(xi0).ok
    budget = problem.settings.simplify_time_limit if time_limit is None else float(time_limit)
    run = optimise(obj, xi0, validate=validate, lower=lo, upper=hi, learning_rate=p["learning_rate"],
                   max_step=p["max_step"], iterations=p["iterations"], t_end=t0 + budget,
                   start_valid=start_valid)
    if run.valid and run.objective < U0 - 1e-12:
        return SmoothResult(_assemble(robot, q0, run.xi, qg), True, U0, run.objective, run.iterations)
    why = "no smoothed iterate passed the dense check" if not run.valid else "no lower-objective valid iterate"
    return SmoothResult(path, False, U0, U0, run.iterations, why)


def plan_rrtconnect_chomp(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "RRTConnect+CHOMP" planner: OMPL RRTConnect, shortcutting, then CHOMP smoothing."""
    refuse_constraints(problem, "RRTConnect+CHOMP")
    from dataclasses import replace

    from ..paths import shortcut
    from .context import PlanningContext
    from .registry import get_planner

    s = problem.settings
    name = "RRTConnect+CHOMP"
    p = resolve_params(name, spec_defaults(name), s.params)
    # RRTConnect through the planner protocol, on the same problem with RRTConnect's settings
    rrt = replace(problem, settings=replace(s, name="RRTConnect", params={"range": p["range"]}))
    out = get_planner("RRTConnect").solve(rrt, context.for_problem(rrt) if context else PlanningContext(rrt))
    params = {k: str(v) for k, v in p.items()}
    if out.path is None:
        return PlannerOutput(status=out.status, params=params, vertices=out.vertices,
                             message=f"RRTConnect+CHOMP: {out.message or 'RRTConnect found no path'}")
    extra: dict[str, Any] = {}
    raw = np.asarray(out.path, dtype=float)
    budget = s.simplify_time_limit
    t0 = time.perf_counter()
    pc = problem.planner_checker
    src = raw
    if p["shortcut"] and len(raw) > 2:
        src = shortcut(problem.robot, pc.is_valid, raw, resolution=s.resolution, time_limit=0.4 * budget,
                       rng=np.random.default_rng(s.seed))
    chomp_p = {k: v for k, v in p.items() if k not in ("range", "shortcut")}
    left = max(0.05, budget - (time.perf_counter() - t0))
    sm = chomp_smooth(problem, src, params=chomp_p, time_limit=left, context=context)
    extra.update({
        "objective_before": sm.objective_before,
        "objective_after": sm.objective_after,
        "iterations": sm.iterations,
        "smoothed": sm.improved,
        "rrt_waypoints": len(raw),
    })
    if not sm.improved and sm.message:
        extra["smoothing_note"] = sm.message
    return PlannerOutput(status=Status.SOLVED, path=sm.path, params=params, vertices=out.vertices, extra=extra)
