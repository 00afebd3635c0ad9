"""CHOMP's objective and its optimiser (the maths: :mod:`manipplan.planning.chomp`).

:class:`ChompObjective` is U(xi) = U_smooth + lambda * U_obs over the control points
(:mod:`manipplan.planning.control_points`), with its analytic gradient; :func:`optimise` is the
covariant gradient descent with backtracking, a trust region, restarts, and dense checks of the
iterates (the objective never decides validity).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import PlanningError
from .control_points import ControlPoints

if TYPE_CHECKING:
    from ..paths import PathCheck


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
