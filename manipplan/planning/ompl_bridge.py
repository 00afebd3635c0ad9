"""The OMPL bridge: the only module that imports ``ompl``.

* State space: one ``RealVectorStateSpace`` with the joint limits when every group joint is
  bounded; otherwise a compound space with one subspace per joint (``SO2StateSpace`` for
  continuous joints, so they wrap).
* State validity: the collision checker (counts every call).
* Motion validity: a Python ``MotionValidator`` that checks a segment at ``resolution`` [rad]
  (Euclidean joint-space step) in bisection order, instead of OMPL's default of a fraction of
  the space extent (~0.17 rad for a 7-DOF arm, too coarse).
* Seeding: ``ompl.util.RNG.setSeed`` before the bridge's ``SpaceInformation.setup``. Every OMPL
  random generator takes its seed, when it is built, from one process-wide seed sequence;
  ``setSeed`` restarts that sequence (after the first generator OMPL logs an error, silenced
  here, but the wheel still restarts it: measured). Generators built before the call (the
  samplers ``setup`` allocates) would keep seeds from the clock, so the bridge seeds first: the
  same problem and seed plan the same path, in a fresh process or a warm one, whatever the
  process planned or checked before (tests: ``test_same_seed_same_path*``).
"""

from __future__ import annotations

import functools
import math
import re
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PlanningError
from ..paths import walk_segment
from .problem import PlanningProblem, Status
from .protocol import PlannerOutput, unknown_parameter

if TYPE_CHECKING:
    from .registry import PlannerSpec

_ob = _og = _ou = None
_LOG_LEVELS = ("debug", "info", "warn", "error", "none")
_log_level = "warn"  # OMPL's console messages at this level and above are printed


def set_log_level(level: str) -> None:
    """OMPL's C++ console logging: ``debug``, ``info``, ``warn`` (the default), ``error`` or
    ``none`` (``manipplan plan --quiet``). Applied now if ompl is loaded, else when it is."""
    global _log_level
    if level not in _LOG_LEVELS:
        raise PlanningError(f"OMPL log level must be one of {', '.join(_LOG_LEVELS)}, got {level!r}")
    _log_level = level
    if _ou is not None:
        _ou.setLogLevel(getattr(_ou, f"LOG_{level.upper()}"))


def _ompl():  # noqa: ANN202
    global _ob, _og, _ou
    if _ob is None:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        ou.setLogLevel(getattr(ou, f"LOG_{_log_level.upper()}"))
        _ob, _og, _ou = ob, og, ou
    return _ob, _og, _ou


def _seed(ou: Any, seed: int) -> None:  # noqa: ANN401
    """``ou.RNG.setSeed(seed + 1)`` (OMPL treats 0 as "random"), without the error OMPL logs once
    a generator exists (the seed sequence is restarted all the same; see the module docstring)."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)
    ou.setLogLevel(level)


def bound_planners() -> list[str]:
    """Names of the geometric planners the installed ``ompl`` wheel binds."""
    ob, og, _ = _ompl()
    out = []
    for name in dir(og):
        cls = getattr(og, name)
        if isinstance(cls, type) and name[0].isupper() and hasattr(cls, "solve") and hasattr(cls, "setProblemDefinition"):
            out.append(name)
    return sorted(out)


# OMPL parameter names whose setter is not "set" + CamelCase(name)
_SETTER_ALIASES = {
    "delay_collision_checking": "setDelayCC",
    "number_sampling_attempts": "setNumSamplingAttempts",
    "ordering_batch_size": "setBatchSize",
    "use_admissible_heuristic": "setAdmissibleCostToCome",
    "use_k_nearest": ("setKNearest", "setUseKNearest", "setNearestK"),
    "nearest_k": "setNearestK",
    "delay_rewiring_to_first_solution": "setDelayRewiringUntilInitialSolution",
    "drop_unconnected_samples_on_prune": "setDropSamplesOnPrune",
    "find_approximate_solutions": "setConsiderApproximateSolutions",
    "prune_threshold_as_fractional_cost_change": "setPruneThresholdFraction",
    "stop_on_each_solution_improvement": "setStopOnSolnImprovement",
    "use_graph_pruning": "setPruning",
    "use_just_in_time_sampling": "setJustInTimeSampling",
    "use_strict_queue_ordering": "setStrictQueueOrdering",
    "failed_expansion_score_factor": "setFailedExpansionCellScoreFactor",
    "cache_cc": "setCacheCC",
    "extended_fmt": "setExtendedFMT",
}


def _setter_for(planner: Any, name: str):  # noqa: ANN202
    cands = _SETTER_ALIASES.get(name, ())
    cands = (cands,) if isinstance(cands, str) else tuple(cands)
    camel = "set" + "".join(p.capitalize() for p in name.split("_"))
    for c in (*cands, camel):
        if hasattr(planner, c):
            return getattr(planner, c)
    return None


def planner_parameters(planner: Any) -> dict[str, str]:
    """The planner's declared parameters and their current values (from ``printSettings``)."""
    try:
        text = planner.printSettings()
    except Exception:  # pragma: no cover - binding differences
        return {}
    out = dict(re.findall(r"^\s*(\w+) = (.*)$", text or "", re.M))
    if "range" not in out and hasattr(planner, "getRange"):
        out["range"] = str(planner.getRange())
    return out


def _coerce(value: Any, current: str | None) -> Any:
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        low = value.strip().lower()
        if low in ("true", "false"):
            return low == "true"
        try:
            return float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            return value
    if current is not None and current.strip() in ("0", "1") and isinstance(value, int):
        return value
    return value


def _joint_box(ob: Any, robot: Any) -> Any:  # noqa: ANN401
    """A RealVectorStateSpace bounded by the group's joint limits."""
    n = robot.dof
    space = ob.RealVectorStateSpace(n)
    b = ob.RealVectorBounds(n)
    for i in range(n):
        b.setLow(i, float(robot.lower[i]))
        b.setHigh(i, float(robot.upper[i]))
    space.setBounds(b)
    return space


class OmplBridge:
    """OMPL objects for one :class:`PlanningProblem` (build once, solve with any planner)."""

    def __init__(self, problem: PlanningProblem) -> None:
        ob, og, ou = _ompl()
        _seed(ou, problem.settings.seed)  # before si.setup(), which starts OMPL's generator
        self.ob, self.og, self.ou = ob, og, ou
        self.problem = problem
        robot = problem.robot
        self.robot = robot
        n = robot.dof
        self.n = n
        self.constrained = bool(problem.constraints)
        self.compound = bool(robot.continuous.any()) and not self.constrained
        if self.constrained:
            self._init_constrained(problem)
            return
        if not self.compound:
            space = _joint_box(ob, robot)
        else:
            space = ob.CompoundStateSpace()
            for i in range(n):
                if robot.continuous[i]:
                    space.addSubspace(ob.SO2StateSpace(), 1.0)
                else:
                    sub = ob.RealVectorStateSpace(1)
                    b = ob.RealVectorBounds(1)
                    b.setLow(float(robot.lower[i]))
                    b.setHigh(float(robot.upper[i]))
                    sub.setBounds(b)
                    space.addSubspace(sub, 1.0)
        self.space = space
        si = ob.SpaceInformation(space)
        self.si = si
        checker = problem.planner_checker
        res = problem.resolution
        self.n_valid = 0
        self.n_motion = 0
        bridge = self

        def is_valid_np(q: np.ndarray) -> bool:
            bridge.n_valid += 1
            return bool(checker.is_valid(q))

        from ..collision.broadphase import SphereBroadphaseChecker

        # the callbacks run for every state and motion the planner checks: the compiled checker
        # reads the values out of OMPL's states itself (states of this n-dimensional joint box)
        fast = checker.indexed_calls() if isinstance(checker, SphereBroadphaseChecker) and not self.compound else None
        # OMPL's motion validators may assume the motion's start valid (a tree vertex or a checked
        # state): the compiled walks skip it
        if fast is not None:
            state_valid, motion_valid = fast

            def is_valid(state: Any) -> bool:
                bridge.n_valid += 1
                return state_valid(state)

            def motion(s1: Any, s2: Any) -> bool:
                return motion_valid(s1, s2, res)
        else:
            # for the plain joint box (no continuous joint) the state's values are read in one
            # slice, without to_np's dispatch
            to_np = bridge.to_np if self.compound else (lambda s: np.array(s[0:n]))

            def is_valid(state: Any) -> bool:
                bridge.n_valid += 1
                return bool(checker.is_valid(to_np(state)))

            seg = getattr(checker, "segment_valid", None)
            if isinstance(checker, SphereBroadphaseChecker):
                seg = functools.partial(checker.segment_valid, start_valid=True)
                if not self.compound:  # it takes the states' values as they come: no arrays per call
                    to_np = lambda s: s[0:n]  # noqa: E731

            def motion(s1: Any, s2: Any) -> bool:
                if seg is not None:  # compiled: the whole segment in one call
                    return bool(seg(to_np(s1), to_np(s2), res))
                return walk_segment(robot, is_valid_np, to_np(s1), to_np(s2), res)

        class _Motion(ob.MotionValidator):  # type: ignore[misc, name-defined]
            def checkMotion(self, s1: Any, s2: Any, *args: Any) -> bool:  # noqa: N802
                bridge.n_motion += 1
                return motion(s1, s2)

        si.setStateValidityChecker(is_valid)
        self._mv = _Motion(si)
        si.setMotionValidator(self._mv)
        si.setup()
        self._is_valid_cb = is_valid

    def _init_constrained(self, problem: PlanningProblem) -> None:
        """ProjectedStateSpace over the joint box (continuous joints bounded to [-pi, pi])."""
        ob = self.ob
        robot, n = self.robot, self.n
        cons = list(problem.constraints)
        ambient = _joint_box(ob, robot)
        co_dim = 2 * len(cons)
        tol = max(1e-4, min(math.sin(c.tolerance) for c in cons) * 0.5)

        from .constraints import compiled_stack

        fj = compiled_stack(robot, cons)  # compiled f(q), J(q) of all constraints, stacked
        one = fj.parts[0] if fj.parts is not None and len(fj.parts) == 1 else None

        class _Con(ob.Constraint):  # type: ignore[misc, name-defined]
            def function(self, x: Any, out: Any) -> None:
                out[:] = fj.function(np.asarray(x, dtype=float))

            def jacobian(self, x: Any, out: Any) -> None:
                out[:, :] = fj.jacobian(np.asarray(x, dtype=float))

            if one is not None:  # one compiled constraint: the whole Newton projection in one call
                def project(self, x: Any) -> bool:
                    q = np.array(x, dtype=float)
                    ok = one.project(q, self.getTolerance(), self.getMaxIterations())
                    x[:] = q
                    return ok

        self._con = _Con(n, co_dim, tol)
        css = ob.ProjectedStateSpace(ambient, self._con)
        css.setDelta(max(1e-3, 2.0 * problem.resolution))
        csi = ob.ConstrainedSpaceInformation(css)
        checker = problem.planner_checker
        bridge = self
        self.n_valid = 0
        self.n_motion = 0

        def is_valid_np(q: np.ndarray) -> bool:
            bridge.n_valid += 1
            return bool(checker.is_valid(q))

        def is_valid(state: Any) -> bool:
            return is_valid_np(bridge.to_np(state))

        csi.setStateValidityChecker(is_valid)
        csi.setup()
        self.space, self.si, self._ambient = css, csi, ambient
        self._mv = None
        self._is_valid_cb = is_valid

    def simplify(self, path: np.ndarray, time_limit: float) -> np.ndarray:
        """OMPL's PathSimplifier.simplify on ``path`` (the baseline our shortcutter is compared
        with in scripts/bench_speed.py)."""
        og = self.og
        p = og.PathGeometric(self.si)
        for q in path:
            p.append(self.new_state(q))
        og.PathSimplifier(self.si).simplify(p, float(time_limit))
        return self.states_array(p.getStates())

    def close(self) -> None:
        """Break the Python <-> C++ reference cycles (callbacks hold the bridge, OMPL holds the
        callbacks) so the OMPL objects are freed now, not leaked at interpreter exit."""
        ob = self.ob
        try:
            self.si.setStateValidityChecker(ob.AllValidStateValidityChecker(self.si))
        except Exception:  # pragma: no cover
            pass
        self._mv = None
        self._is_valid_cb = None
        self.si = None
        self.space = None

    # -- state conversion ------------------------------------------------------------------
    def states_array(self, states: Any) -> np.ndarray:  # noqa: ANN401 - OMPL states
        """(len(states), n) values of OMPL states: one array of the joint box's slices (half
        the time of an array per state), else :meth:`to_np` per state."""
        if not self.constrained and not self.compound:
            n = self.n
            return np.array([s[0:n] for s in states], dtype=float).reshape(-1, n)
        return np.array([self.to_np(s) for s in states])

    def to_np(self, s: Any) -> np.ndarray:
        if self.constrained:
            return np.array([s[i] for i in range(self.n)])
        if not self.compound:
            return np.array(s[0 : self.n])
        q = np.empty(self.n)
        for i in range(self.n):
            q[i] = s[i].value if self.robot.continuous[i] else s[i][0]
        return q

    def set_state(self, s: Any, q: np.ndarray) -> None:
        if self.constrained:
            s.copy([float(v) for v in q])
            return
        if not self.compound:
            s[0 : self.n] = [float(v) for v in q]
            return
        for i in range(self.n):
            if self.robot.continuous[i]:
                s[i].value = float(q[i])
            else:
                s[i][0] = float(q[i])

    def new_state(self, q: np.ndarray) -> Any:
        s = self.si.allocState()
        self.set_state(s, q)
        return s

    # -- solving ---------------------------------------------------------------------------
    def make_planner(self, spec: PlannerSpec, params: dict[str, Any]) -> tuple[Any, dict[str, str]]:
        name = spec.name
        cls = getattr(self.og, spec.ompl_class, None)
        if cls is None:
            raise PlanningError(f"planner {name!r} is not bound by the installed ompl wheel")
        planner = cls(self.si)
        merged = {**spec.defaults, **params}
        current = planner_parameters(planner)
        for k, v in merged.items():
            setter = _setter_for(planner, k)
            if setter is None:
                known = sorted(set(current) | set(spec.defaults))
                raise PlanningError(
                    f"planner {name}: unknown parameter {k!r}; parameters: {', '.join(known) or '(none)'}"
                )
            try:
                setter(_coerce(v, current.get(k)))
            except (TypeError, ValueError) as exc:
                raise PlanningError(f"planner {name}: bad value {v!r} for parameter {k!r}: {exc}") from exc
        return planner, current

    def solve(self, spec: PlannerSpec, params: dict[str, Any], time_limit: float, seed: int) -> PlannerOutput:
        """Plan from the problem's start to its goal set with the OMPL planner of ``spec``."""
        ob, ou = self.ob, self.ou
        # seed before anything samples; OMPL complains (harmlessly) when re-seeding a process
        _seed(ou, seed)
        self.n_valid = 0
        self.n_motion = 0
        pdef = ob.ProblemDefinition(self.si)
        start = self.new_state(self.problem.q_start)
        pdef.addStartState(start)
        goals = [self.new_state(q) for q in self.problem.q_goals]
        if len(goals) == 1:
            pdef.setGoalState(goals[0])
        else:
            gs = ob.GoalStates(self.si)
            for g in goals:
                gs.addState(g)
            pdef.setGoal(gs)
        if spec.optimizing:
            obj = ob.PathLengthOptimizationObjective(self.si)
            if not self.problem.settings.params.get("optimize_full_time", False) and spec.stop_at_first:
                obj.setCostThreshold(ob.Cost(float("inf")))
            pdef.setOptimizationObjective(obj)
        params = {k: v for k, v in params.items() if k != "optimize_full_time"}
        planner, _ = self.make_planner(spec, params)
        planner.setProblemDefinition(pdef)
        planner.setup()
        used = planner_parameters(planner)
        t0 = time.perf_counter()
        try:
            st = planner.solve(ob.timedPlannerTerminationCondition(float(time_limit)))
        except Exception as exc:  # a validity callback raised, or OMPL threw
            return PlannerOutput(status=Status.CRASHED, params=used, plan_time=time.perf_counter() - t0,
                                 n_motion_checks=self.n_motion, message=f"{type(exc).__name__}: {exc}")
        dt = time.perf_counter() - t0
        pd = ob.PlannerData(self.si)
        try:
            planner.getPlannerData(pd)
            nv = int(pd.numVertices())
        except Exception:  # pragma: no cover
            nv = 0
        code = st.getStatus()
        PS = ob.PlannerStatus
        path = None
        if pdef.hasExactSolution():
            p = pdef.getSolutionPath()
            if self.constrained:  # states along the manifold, at most delta apart
                p.interpolate()
            path = self.states_array(p.getStates())
            status = Status.SOLVED
        elif pdef.hasApproximateSolution() or code == PS.APPROXIMATE_SOLUTION:
            status = Status.APPROXIMATE
        elif code == PS.INVALID_START:
            status = Status.INVALID_START
        elif code == PS.INVALID_GOAL:
            status = Status.INVALID_GOAL
        elif code == PS.CRASH:
            status = Status.CRASHED
        else:
            status = Status.TIMEOUT
        msg = "" if path is not None else f"OMPL: {st.asString() if hasattr(st, 'asString') else st}"
        return PlannerOutput(status=status, path=path, vertices=nv, params=used, plan_time=dt,
                             n_motion_checks=self.n_motion, message=msg)


def check_params(spec: PlannerSpec, params: dict[str, Any], *, where: str = "params") -> None:
    """Refuse parameters the OMPL planner of ``spec`` does not have, and values its setters refuse,
    on a throw-away 1-D space (no problem needed). ``where`` prefixes the error."""
    if not params:
        return
    try:
        ob, og, _ = _ompl()
    except ImportError:  # pragma: no cover - no ompl: solve() says so
        return
    cls = getattr(og, spec.ompl_class, None)
    if cls is None:
        return  # solve() reports the planner as not bound
    space = ob.RealVectorStateSpace(1)
    bounds = ob.RealVectorBounds(1)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    planner = cls(ob.SpaceInformation(space))
    current = planner_parameters(planner)
    known = sorted(set(current) | set(spec.defaults) | {"optimize_full_time"})
    for k, v in params.items():
        if k == "optimize_full_time":
            continue
        setter = _setter_for(planner, k)
        if setter is None:
            raise unknown_parameter(where, spec.name, k, known)
        value = _coerce(v, current.get(k))
        cur = current.get(k, "")
        numeric = bool(re.fullmatch(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?", cur.strip()))
        want = ("a number or true/false" if cur.strip() in ("0", "1") else "a number") if numeric else "a value"
        default = spec.defaults.get(k, cur)
        if isinstance(default, int | float) and not isinstance(default, bool):
            want = "a number"
        if isinstance(value, float) and not math.isfinite(value):
            raise PlanningError(f"{where}: planner {spec.name} parameter {k!r}: expected a finite number, got {v!r}")
        try:
            setter(value)
        except (TypeError, ValueError, OverflowError):
            raise PlanningError(f"{where}: planner {spec.name} parameter {k!r}: expected {want}"
                                + (f" (default {default})" if default != "" else "") + f", got {v!r}") from None
