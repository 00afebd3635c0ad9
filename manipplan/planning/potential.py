"""Artificial potential field planner for manipulators (Khatib 1986; Siciliano et al.,
*Robotics*, §12.7: potentials built in the workspace, acting on control points of the arm).

The total potential at a group configuration ``q`` is

    U(q) = U_att(q) + f(q) * sum_b U_rep,b(q)

* attractive, on the tool frame (the goal's frame, default the tip): ``k_position / 2 *
  |p - p_goal|^2`` plus ``k_orientation * (1 - cos theta)`` with theta the angle of
  ``R_goal^T R``, and, in joint space, ``k_joint / 2 * |q - q_goal|^2`` (which picks the goal
  configuration among the arm's redundant ones; set it to 0 for a pure workspace field). The
  goal pose is FK of the goal-set member nearest the start (for a pose goal: that IK solution).
* repulsive (Khatib), on the control points along the links: the covering spheres of the collision
  meshes (see :class:`~manipplan.planning.chomp.ControlPoints`), with rho the clearance of a
  sphere to its nearest obstacle, ``U_rep,b = eta / 2 * (1/rho - 1/rho0)^2`` within the influence
  distance ``rho0`` (continued linearly below 1 cm, so spheres already touching an obstacle
  --- they over-approximate the links --- get a large but finite push).
* ``f(q)`` fades the repulsion out near the goal: 0 within ``goal_fade`` rad of the goal
  configuration, 1 beyond twice that, a smoothstep between (goals close to obstacles, e.g. a
  grasp between objects on a shelf, are otherwise unreachable: the "goal non-reachable with
  obstacles nearby" problem; Ge & Cui fade the repulsion likewise). Inside that ball the field
  is purely attractive and every step is still collision-checked.

Forces are mapped to joint space with Jacobian transposes: ``tau = -grad U = -sum_i J_i^T
grad_x U_i`` (J_i the Pinocchio Jacobian of control point i, of the tip frame for the attractive
term). The planner integrates ``q <- q + tau`` (Euler, unit gain) with the step clipped to ``step``
rad (max norm) and the joint limits, checks every step densely with the planning checker, and
stops when

* ``|q - q_goal| < goal_tolerance``: the exact goal is appended (that segment checked too);
  status ``solved``;
* the configuration moved less than ``stall_tolerance`` rad over ``stall_iterations``
  iterations away from the goal, or every shortened step collides: a local minimum. With
  ``random_walks`` > 0 it escapes by random walks of ``walk_steps`` steps (the randomized
  potential field of Barraquand & Latombe); otherwise, or when they are used up, status
  ``timeout`` with the place: "potential field stuck in a local minimum at q=[...], tip 0.23 m
  from the goal, nearest obstacle 'X' at 0.04 m";
* ``max_iterations`` or the time limit: status ``timeout``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .chomp import joint_box
from .control_points import ControlPoints, control_points
from .params import resolve_params, spec_defaults
from .problem import Status
from .protocol import PlannerOutput, nearest_goal, refuse_constraints

if TYPE_CHECKING:
    from ..robot import Robot
    from .context import PlanningContext
    from .problem import PlanningProblem


RHO_MIN = 0.01  # [m] below this the repulsive potential continues linearly


@dataclass(frozen=True)
class FieldValue:
    """The potential at one configuration, with what the messages need."""

    U: float
    grad: np.ndarray  # (dof,) dU/dq; the joint "torque" is -grad
    U_attractive: float
    U_repulsive: float
    tip_error: float  # [m] tool position error
    min_clearance: float  # [m] smallest control-sphere clearance (inf without obstacles)


def repulsive(rho: np.ndarray, eta: float, rho0: float) -> tuple[np.ndarray, np.ndarray]:
    """Khatib's repulsive potential of clearances ``rho`` and dU/drho (0 beyond ``rho0``;
    continued linearly below :data:`RHO_MIN`)."""
    r = np.maximum(rho, RHO_MIN)
    inside = rho < rho0
    inv = np.where(inside, 1.0 / r - 1.0 / rho0, 0.0)
    U = 0.5 * eta * inv**2
    dU = -eta * inv / r**2
    U = U + dU * (np.minimum(rho, RHO_MIN) - RHO_MIN)  # linear below RHO_MIN, unchanged above
    return np.where(inside, U, 0.0), np.where(inside, dU, 0.0)


def fade(r: float, a: float) -> tuple[float, float]:
    """Repulsion factor f(r) and df/dr at joint distance ``r`` from the goal: 0 within ``a``,
    1 beyond ``2 a``, smoothstep (C1) between."""
    if r <= a:
        return 0.0, 0.0
    if r >= 2 * a:
        return 1.0, 0.0
    t = (r - a) / a
    return t * t * (3 - 2 * t), 6 * t * (1 - t) / a


class PotentialField:
    """U(q) and its gradient; see the module docstring."""

    def __init__(self, robot: Robot, points: ControlPoints, q_goal: np.ndarray, T_goal: np.ndarray,
                 frame: str | None = None, *, k_position: float, k_orientation: float, k_joint: float,
                 eta: float, rho0: float, goal_fade: float) -> None:
        self.robot = robot
        self.points = points
        self.q_goal = np.asarray(q_goal, dtype=float)
        self.T_goal = np.asarray(T_goal, dtype=float)
        self.frame = frame or robot.tip_frame
        self.k_position, self.k_orientation, self.k_joint = float(k_position), float(k_orientation), float(k_joint)
        self.eta, self.rho0, self.goal_fade = float(eta), float(rho0), float(goal_fade)

    def attractive(self, q: np.ndarray) -> tuple[float, np.ndarray, float]:
        """(U_att, dU_att/dq, tool position error [m])."""
        robot = self.robot
        T = robot.fk(q, self.frame)
        J = robot.jacobian(q, self.frame)
        e = T[:3, 3] - self.T_goal[:3, 3]
        Rg = self.T_goal[:3, :3]
        M = T[:3, :3] @ Rg.T
        a = np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
        dq = robot.distance(self.q_goal, q)
        U = (0.5 * self.k_position * float(e @ e) + 0.5 * self.k_orientation * (3.0 - float(np.trace(M)))
             + 0.5 * self.k_joint * float(dq @ dq))
        g = self.k_position * J[:3].T @ e + 0.5 * self.k_orientation * J[3:].T @ a + self.k_joint * dq
        return U, g, float(np.linalg.norm(e))

    def repulsive(self, q: np.ndarray) -> tuple[float, np.ndarray, float]:
        """(f * sum U_rep, its gradient, smallest sphere clearance)."""
        C, J = self.points.kinematics(q[None], jacobians=True)
        assert J is not None
        d, g, _near = self.points.clearance(C[0])
        fin = np.isfinite(d)
        dmin = float(d[fin].min()) if fin.any() else math.inf
        Ub, dUb = repulsive(np.where(fin, d, np.inf), self.eta, self.rho0)
        S = float(Ub.sum())
        grad = np.einsum("bi,bij->j", dUb[:, None] * g, J[0])
        if self.goal_fade > 0:
            dq = self.robot.distance(self.q_goal, q)
            r = float(np.linalg.norm(dq))
            f, df = fade(r, self.goal_fade)
            if f < 1.0:
                grad = f * grad + (S * df / r) * dq if r > 0 else f * grad
                S *= f
        return S, grad, dmin

    def evaluate(self, q: np.ndarray) -> FieldValue:
        Ua, ga, tip = self.attractive(q)
        Ur, gr, dmin = self.repulsive(q)
        return FieldValue(Ua + Ur, ga + gr, Ua, Ur, tip, dmin)


def _fmt_q(q: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in q) + "]"


@dataclass
class _Walk:
    """Where the descent of :func:`plan_apf` got to."""

    q: np.ndarray
    path: list[np.ndarray]
    status: str = ""  # "reached", "stuck" or "timeout"
    why: str = ""
    blocked: str = ""
    walks: int = 0
    iterations: int = 0


def _descend(problem: PlanningProblem, field: PotentialField, p: dict[str, Any], qg: np.ndarray,
             box: tuple[np.ndarray, np.ndarray], t0: float) -> _Walk:
    """Steepest descent of ``field`` from the start, a random walk out of each local minimum
    (stalled, or every shortened step collides) while ``random_walks`` remain."""
    s, robot, pc = problem.settings, problem.robot, problem.planner_checker
    rng = np.random.default_rng(s.seed)
    step, res = float(p["step"]), problem.dense_resolution
    N, stall_tol = int(p["stall_iterations"]), float(p["stall_tolerance"])
    w = _Walk(problem.q_start.copy(), [problem.q_start.copy()])
    window = [w.q.copy()]  # the configuration at the start of each iteration since the last escape
    walks_left = int(p["random_walks"])
    for it in range(1, int(p["max_iterations"]) + 1):
        w.iterations = it
        if time.perf_counter() - t0 > s.time_limit:
            w.status, w.why = "timeout", f"time limit {s.time_limit:g} s reached"
            return w
        if float(np.linalg.norm(robot.distance(w.q, qg))) < p["goal_tolerance"]:
            w.status = "reached"
            return w
        stuck = len(window) > N and float(np.linalg.norm(robot.distance(window[-1 - N], w.q))) < stall_tol
        if stuck or w.blocked:
            if walks_left <= 0:
                w.status = "stuck"
                return w
            walks_left -= 1  # randomized escape
            w.walks += 1
            w.q = _random_walk(robot, pc, w.q, int(p["walk_steps"]), step, box, res, rng, w.path)
            window, w.blocked = [w.q.copy()], ""
            continue
        qn = _descent_step(robot, pc, w.q, -field.evaluate(w.q).grad, step, box, res)
        if qn is None:
            w.blocked = "every shortened descent step collides"
            continue
        w.q = robot.wrap(qn)
        w.path.append(w.q.copy())
        window.append(w.q.copy())
    w.status, w.why = "timeout", f"max_iterations ({p['max_iterations']}) reached"
    return w


def _apf_output(problem: PlanningProblem, field: PotentialField, p: dict[str, Any], qg: np.ndarray,
                w: _Walk, U_start: float) -> PlannerOutput:
    """The planner output of a descent: the path (plus the last segment to the goal when it is
    free), or TIMEOUT with where it stopped, why, and the nearest obstacle."""
    from ..paths import segment_valid

    robot, pc, res = problem.robot, problem.planner_checker, problem.dense_resolution
    params = {k: str(val) for k, val in p.items()}
    extra: dict[str, Any] = {"iterations": w.iterations, "random_walks_used": w.walks, "potential_start": U_start}
    q, status, why = w.q, w.status, w.why
    dist_q = float(np.linalg.norm(robot.distance(q, qg)))
    if status == "reached":
        if segment_valid(robot, pc.is_valid, q, qg, res) and pc.is_valid(qg):
            out = np.array([*w.path, qg.copy()])
            extra.update(potential_end=field.evaluate(qg).U)
            return PlannerOutput(status=Status.SOLVED, path=out, params=params, vertices=len(out), extra=extra)
        status, why = "stuck", "the last segment to the goal collides"
    v = field.evaluate(q)
    extra.update(potential_end=v.U, tip_error=v.tip_error, joint_distance=dist_q)
    where = (f"q={_fmt_q(q)}, tip {v.tip_error:.2f} m from the goal (joint distance {dist_q:.2f} rad), "
             f"{_nearest(problem, field.points, q)}")
    if status == "stuck":
        N, stall_tol = int(p["stall_iterations"]), float(p["stall_tolerance"])
        cause = why or w.blocked or (f"moved less than {stall_tol:g} rad in {N} iterations")
        esc = f" after {w.walks} random walk(s)" if w.walks else ""
        msg = f"APF: potential field stuck in a local minimum at {where}{esc} ({cause}; {w.iterations} iterations)"
    else:
        msg = f"APF: {why} at {where}"
    return PlannerOutput(status=Status.TIMEOUT, message=msg, params=params, extra=extra)


def plan_apf(problem: PlanningProblem, context: PlanningContext | None = None) -> PlannerOutput:
    """The "APF" planner (see the module docstring); ``context`` supplies the control points."""
    refuse_constraints(problem, "APF")
    from ..scene.model import PoseGoal

    t0 = time.perf_counter()
    p = resolve_params("APF", spec_defaults("APF"), problem.settings.params)
    robot = problem.robot
    qg = nearest_goal(problem, problem.q_start)
    goal = problem.goal
    frame = goal.frame if isinstance(goal, PoseGoal) else None
    points = context.control_points if context is not None else control_points(problem)
    field = PotentialField(robot, points, qg, robot.fk(qg, frame), frame, k_position=p["k_position"],
                           k_orientation=p["k_orientation"], k_joint=p["k_joint"], eta=p["eta"], rho0=p["rho0"],
                           goal_fade=p["goal_fade"])
    U_start = field.evaluate(problem.q_start).U
    # limits shrunk by a margin (widened to the goal): a step never moves closer to a limit
    walk = _descend(problem, field, p, qg, joint_box(robot, qg), t0)
    return _apf_output(problem, field, p, qg, walk, U_start)


def _box(q: np.ndarray, box: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The margin box, widened to include ``q`` (a step never moves closer to a limit)."""
    return np.minimum(box[0], q), np.maximum(box[1], q)


def _random_walk(robot: Robot, checker: Any, q: np.ndarray, steps: int, step: float,  # noqa: ANN401
                 box: tuple[np.ndarray, np.ndarray], res: float, rng: np.random.Generator,
                 path: list[np.ndarray]) -> np.ndarray:
    """Up to ``steps`` random steps of length ``step`` (max-norm), each kept only if its segment
    is free; appends them to ``path`` and returns the end configuration."""
    from ..paths import segment_valid

    for _ in range(steps):
        dirn = rng.standard_normal(robot.dof)
        qn = np.clip(q + step * dirn / float(np.abs(dirn).max()), *_box(q, box))
        if segment_valid(robot, checker.is_valid, q, qn, res):
            q = robot.wrap(qn)
            path.append(q.copy())
    return q


def _descent_step(robot: Robot, checker: Any, q: np.ndarray, dq: np.ndarray, step: float,  # noqa: ANN401
                  box: tuple[np.ndarray, np.ndarray], res: float) -> np.ndarray | None:
    """``q + dq`` capped at ``step`` (max-norm) and kept in the box, halved up to 5 times until
    its segment is free; None when every shortened step collides."""
    from ..paths import segment_valid

    m = float(np.abs(dq).max())
    if m > step:
        dq = dq * (step / m)
    for _ in range(5):
        qn = np.clip(q + dq, *_box(q, box))
        if segment_valid(robot, checker.is_valid, q, qn, res):
            return qn
        dq = dq * 0.5
    return None


def _nearest(problem: PlanningProblem, points: ControlPoints, q: np.ndarray) -> str:
    """"nearest obstacle 'X' at 0.04 m" (exact clearance when the checker can tell)."""
    closest = getattr(problem.checker, "closest", None)
    if closest is not None:
        d, a, b = closest(q)
        bodies = problem.checker.bodies
        world = {bd.owner for bd in bodies if bd.kind == "world"}
        static = {bd.owner for bd in bodies if bd.kind != "world" and bd.moving_joint == 0}
        obst, link = (b, a) if b in world else (a, b)
        if obst and link not in static:  # (a base link next to an obstacle says nothing)
            return f"nearest obstacle {obst!r} at {d:.2f} m (from {link})"
    d, link, obst = points.nearest(q)
    if not obst:
        return "no obstacle in the scene"
    return f"nearest obstacle {obst!r} at {d:.2f} m (control sphere on {link})"
