"""Planning problems and results, built apart from solving.

:func:`build_problem` resolves the start and goal against the robot (named states, joint
dicts, lists, pose goals → IK goal sets) and validates them, but never raises for an infeasible
start/goal: that is a :class:`Status` of the result, with the evidence.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import RobotError
from ..settings import (
    CONSTRAINED_RESOLUTION,
    DEFAULT_RESOLUTION_MAX,
    MOVEIT_SEGMENT_FRACTION,
    SEED_MAX,
    TIME_LIMIT_MAX,
    Backend,
    EdgeValidation,
    PlannerSettings,
)

__all__ = ["SEED_MAX", "TIME_LIMIT_MAX", "Backend", "EdgeValidation", "PlannerSettings", "PlanResult",
           "PlanningProblem", "Status", "build_problem", "default_resolution"]

if TYPE_CHECKING:
    from ..collision.base import CollisionChecker
    from ..robot import Robot
    from ..scene.model import Goal, Scene


class Status(enum.StrEnum):
    """Outcome of planning (and later stages). ``str`` values are what JSON and the DB store."""

    SOLVED = "solved"
    APPROXIMATE = "approximate"  # the planner only got close; no valid path is returned
    TIMEOUT = "timeout"
    NO_PATH = "no_path"  # the planner proved there is no path (e.g. an exhaustive grid search)
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    NO_IK_SOLUTION = "no_ik_solution"
    INVALID_PATH = "invalid_path"  # a path was found but failed re-validation and could not be repaired
    TIMING_FAILED = "timing_failed"
    REJECTED_SINGULARITY = "rejected_singularity"
    CRASHED = "crashed"

    @property
    def ok(self) -> bool:
        return self is Status.SOLVED


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """Everything a planner needs; built by :func:`build_problem`, checked by tests without OMPL.

    Immutable: derive variants with :func:`dataclasses.replace`. What is computed from a problem
    while solving it (validators, control points, the replan round) lives in a
    :class:`~manipplan.planning.context.PlanningContext`, never on the problem.
    """

    robot: Robot
    scene: Scene
    checker: CollisionChecker
    q_start: np.ndarray
    goal: Goal | None
    q_goals: tuple[np.ndarray, ...]  # the goal set (one entry for joint goals)
    settings: PlannerSettings
    issue: Status | None = None  # set when start/goal are infeasible
    evidence: str = ""
    ik_time_s: float = 0.0
    planning_checker: CollisionChecker | None = None  # padded checker the planner uses (None: checker)
    notes: tuple[str, ...] = ()
    constraints: tuple[Any, ...] = ()  # planning.constraints.OrientationConstraint, ...

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_goals", tuple(self.q_goals))
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "constraints", tuple(self.constraints))
        if self.settings.resolution is None:  # MoveIt's default step, for this robot
            step = CONSTRAINED_RESOLUTION if self.constraints else default_resolution(self.robot)
            object.__setattr__(self, "settings", replace(self.settings, resolution=step))

    @property
    def planner_checker(self) -> CollisionChecker:
        return self.planning_checker if self.planning_checker is not None else self.checker

    @property
    def resolution(self) -> float:
        """[rad] the planner's motion-check step (``settings.resolution``, set when the problem
        was made if it was None)."""
        assert self.settings.resolution is not None  # set in __post_init__
        return float(self.settings.resolution)

    @property
    def dense_resolution(self) -> float:
        """[rad] the step of planning's other dense checks (the shortcutter's, the non-OMPL
        planners'): ``settings.dense_resolution``, or ``resolution`` when finer."""
        return min(self.resolution, float(self.settings.dense_resolution))


def default_resolution(robot: Robot) -> float:
    """[rad] MoveIt's default motion-check step for ``robot``, as a step of this library's metric.

    MoveIt checks motions every ``longest_valid_segment_fraction`` (0.005 by default) of the group's
    maximum extent, in its own joint-space metric: the sum of the joints' distances, and of their
    ranges for the extent (a continuous joint's range 2 pi). This library measures steps by the
    Euclidean norm over the group, which is at most the sum and at least the sum over sqrt(dof):
    the step here is MoveIt's divided by sqrt(dof), so that no motion is checked more coarsely than
    MoveIt would check it; at most ``DEFAULT_RESOLUTION_MAX``. The Panda: 0.063 rad; a UR5 with
    joints of +-pi: 0.077 (+-2 pi: 0.154, capped)."""
    lower = np.asarray(robot.lower, dtype=float)
    upper = np.asarray(robot.upper, dtype=float)
    span = np.where(np.asarray(robot.continuous, dtype=bool), 2.0 * math.pi, upper - lower)
    n = max(1, len(span))
    step = MOVEIT_SEGMENT_FRACTION * float(np.sum(span)) / math.sqrt(n)
    if not (math.isfinite(step) and step > 0):
        return DEFAULT_RESOLUTION_MAX
    return min(step, DEFAULT_RESOLUTION_MAX)


@dataclass
class PlanResult:
    """What planning produced. ``path`` is set only when ``status`` is SOLVED and it passed
    re-validation; ``raw_path`` is what the planner returned (before simplification)."""

    status: Status
    planner: str
    params: dict[str, Any]
    seed: int
    path: np.ndarray | None = None
    raw_path: np.ndarray | None = None
    message: str = ""
    timings: dict[str, float] = field(default_factory=dict)  # plan, simplify, validate, ik [s]
    n_checks: int = 0  # validity checks during planning
    n_motion_checks: int = 0
    planner_data_vertices: int = 0
    length_raw: float = math.nan  # [rad]
    length: float = math.nan  # [rad]
    validation: Any = None  # paths.PathCheck of the returned path
    q_start: np.ndarray | None = None
    q_goal: np.ndarray | None = None  # the goal-set member reached
    extra: dict[str, Any] = field(default_factory=dict)  # method-specific figures (e.g. CHOMP objective)
    notes: list[str] = field(default_factory=list)  # found while solving (e.g. a non-certifiable touch)

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED and self.path is not None


def _resolve_joint_spec(robot: Robot, value: Any, what: str) -> np.ndarray:
    if value is None or isinstance(value, bool):
        raise RobotError(f"{what}: expected joint values (a named state, {{joint: value}} or a list of "
                         f"{robot.dof} numbers), got {value!r}")
    if isinstance(value, dict):
        bad = [k for k, v in value.items() if isinstance(v, bool) or not isinstance(v, int | float | np.number)]
        if bad:
            raise RobotError(f"{what}: joint {bad[0]!r}: expected a number, got {value[bad[0]]!r}")
    if isinstance(value, str):
        return robot.named_state(value)
    if isinstance(value, dict):
        return robot.q_from_dict(value, what=what)
    if hasattr(value, "values") and isinstance(value.values, dict):  # JointGoal
        return robot.q_from_dict(value.values, what=what)
    if hasattr(value, "name") and type(value).__name__ == "NamedGoal":
        return robot.named_state(value.name)
    if hasattr(value, "values") and isinstance(value.values, tuple | list):  # list-style goal
        value = value.values
    if isinstance(value, bytes | bytearray) or (
        isinstance(value, list | tuple) and any(isinstance(x, bool | str | bytes) or x is None for x in value)
    ):
        raise RobotError(f"{what}: expected {robot.dof} numbers ({', '.join(robot.joint_names)}), got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise RobotError(
            f"{what}: expected a named state, {{joint: value}} or {robot.dof} numbers "
            f"({', '.join(robot.joint_names)}), got {type(value).__name__} {value!r:.80}"
        ) from None
    if arr.shape != (robot.dof,):
        got = f"{arr.size}" if arr.ndim <= 1 else f"an array of shape {arr.shape}"
        raise RobotError(
            f"{what}: expected {robot.dof} values ({', '.join(robot.joint_names)}), got {got}"
        )
    bad = [f"{n}={x}" for n, x in zip(robot.joint_names, arr, strict=True) if not np.isfinite(x)]
    if bad:
        raise RobotError(f"{what}: joint values must be finite numbers; got {', '.join(bad)}")
    return arr


def build_problem(
    robot: Robot,
    scene: Scene,
    start: Any,
    goal: Any,
    settings: PlannerSettings | None = None,
    *,
    checker: CollisionChecker | None = None,
    constraints: tuple[Any, ...] | list[Any] = (),
) -> PlanningProblem:
    """Resolve and check start and goal; make the collision checker(s). Raises only on bad input
    (unknown joints, wrong lengths, NaN); an infeasible start/goal is recorded in ``issue``.

    Start and goal are judged with the scene as given. The planner gets a checker padded by
    ``settings.planning_padding`` when start and goal allow it.
    """
    prob = _build_problem(robot, scene, start, goal, settings, checker=checker,
                          constraints=tuple(constraints))
    pad = prob.settings.planning_padding
    if prob.issue is None and pad > 0 and (scene.obstacles or scene.attached):
        from ..collision import make_checker

        padded = make_checker(robot, replace(scene, padding=scene.padding + pad), prob.settings.backend)
        if padded.is_valid(prob.q_start):
            goals = tuple(g for g in prob.q_goals if padded.is_valid(g))
            if goals:
                return replace(prob, q_goals=goals, planning_checker=padded)
        return replace(prob, notes=(
            *prob.notes,
            f"start or goal is closer than the planning padding ({pad * 1000:.1f} mm) to an obstacle; "
            "planned without padding",
        ))
    return prob


def _build_problem(robot: Robot, scene: Scene, start: Any, goal: Any, settings: PlannerSettings | None,  # noqa: ANN401
                   *, checker: CollisionChecker | None, constraints: tuple[Any, ...]) -> PlanningProblem:
    """:func:`build_problem` without the padded planning checker."""
    from ..collision import make_checker
    from ..scene.model import PoseGoal

    settings = settings or PlannerSettings()
    checker = checker or make_checker(robot, scene, settings.backend)
    q_start = _resolve_joint_spec(robot, start, "start")
    if not np.all(np.isfinite(q_start)):
        raise RobotError(f"start has non-finite values: {q_start.tolist()}")
    q_start = robot.wrap(q_start)
    prob = PlanningProblem(robot, scene, checker, q_start, goal, (), settings, constraints=constraints)

    def breaks(q: np.ndarray) -> str:
        for c in constraints:
            a = c.angle(robot, q)
            if a > c.tolerance:
                return f"breaks '{c.describe()}' (angle {a:.4f} rad)"
        return ""

    def issue(q: np.ndarray, which: str) -> str:
        """Why ``q`` cannot be the start/goal ("" if it can): limits, collision, constraints."""
        v = robot.limit_violations(q, tol=1e-6)
        if v:
            return f"{which} outside joint limits: " + "; ".join(v)
        if not checker.is_valid(q):
            return f"{which} state collides: " + checker.explain(q)
        b = breaks(q)
        return f"{which} state {b}" if b else ""

    why = issue(q_start, "start")
    if why:
        return replace(prob, issue=Status.INVALID_START, evidence=why)
    if isinstance(goal, PoseGoal):
        return _pose_goal_problem(prob, goal, breaks)

    q_goal = robot.wrap(_resolve_joint_spec(robot, goal, "goal"))
    if not np.all(np.isfinite(q_goal)):
        raise RobotError(f"goal has non-finite values: {q_goal.tolist()}")
    prob = replace(prob, q_goals=(q_goal,))
    why = issue(q_goal, "goal")
    return replace(prob, issue=Status.INVALID_GOAL, evidence=why) if why else prob


def _pose_goal_problem(prob: PlanningProblem, goal: Any, breaks: Any) -> PlanningProblem:
    """``prob`` with the IK goal set of a pose goal, or with NO_IK_SOLUTION and the evidence."""
    import time

    from ..ik import IKOptions, solve_ik_many

    robot, checker, settings, constraints = prob.robot, prob.checker, prob.settings, prob.constraints
    T = goal.pose.matrix()
    point = getattr(goal, "point", None)  # the frame's point that must reach the goal position
    t0 = time.perf_counter()
    res = solve_ik_many(
        robot,
        T,
        count=settings.goal_ik_solutions,
        frame=goal.frame,
        point=point,
        q_seed=prob.q_start,
        rng=np.random.default_rng(settings.seed),
        options=IKOptions(
            position_tolerance=goal.position_tolerance,
            orientation_tolerance=goal.orientation_tolerance,
            max_attempts=60,
            time_limit=max(0.2, 0.5 * settings.time_limit),
        ),
        accept=(lambda q: checker.is_valid(q) and not breaks(q)) if constraints else checker.is_valid,
    )
    ik_time = time.perf_counter() - t0
    if res.success:
        return replace(prob, q_goals=tuple(res.solutions), ik_time_s=ik_time)
    # distinguish unreachable from reachable-but-colliding
    free = solve_ik_many(robot, T, count=1, frame=goal.frame, point=point, rng=np.random.default_rng(settings.seed),
                         options=IKOptions(position_tolerance=goal.position_tolerance,
                                           orientation_tolerance=goal.orientation_tolerance, max_attempts=30))
    if free.success and free.q is not None:
        evidence = f"pose goal reachable only in collision: {checker.explain(free.q)}"
    else:
        evidence = (
            f"no IK solution for the pose goal of {goal.frame or robot.tip_frame}"
            + (f" (point {list(point)} of it)" if point is not None and any(point) else "") + ": best position error "
            f"{res.position_error * 1000:.1f} mm (tolerance {goal.position_tolerance * 1000:.2f} mm), "
            f"orientation error {res.orientation_error:.4f} rad (tolerance {goal.orientation_tolerance:.4f})"
        )
    return replace(prob, issue=Status.NO_IK_SOLUTION, evidence=evidence, ik_time_s=ik_time)
