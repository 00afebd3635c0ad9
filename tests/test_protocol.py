"""The planner protocol, immutable problems and the planning context."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.errors import PlanningError
from manipplan.paths import validate_path
from manipplan.planning import (
    Backend,
    EdgeValidation,
    Planner,
    PlannerOutput,
    PlannerSettings,
    PlannerSpec,
    PlanningContext,
    Status,
    build_problem,
    get_planner,
    register_planner,
    solve,
    unregister_planner,
)
from manipplan.scene.model import Obstacle, Pose, Scene, Shape

WALL = Scene(obstacles=(Obstacle("wall", Shape("box", size=(0.05, 0.6, 0.5)), Pose((0.5, 0.0, 0.3))),))
GOAL = np.array([1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8])


class StraightLine(Planner):
    """The straight joint-space line start → goal, whatever is in the way (solve() must catch it)."""

    def solve(self, problem, context):  # noqa: ANN001, ANN201
        return PlannerOutput(status=Status.SOLVED, path=np.array([problem.q_start, problem.q_goals[0]]),
                             params={"step": str(self.check_params(problem.settings.params)["step"])},
                             vertices=2, extra={"evidence": "line"})


@pytest.fixture
def line_planner():  # noqa: ANN201
    spec = PlannerSpec("TestStraightLine", "manipplan", defaults={"step": 0.1}, simplify=False,
                       description="test: the straight joint-space line")
    register_planner(spec, StraightLine(spec))
    yield spec.name
    unregister_planner(spec.name)


def test_problem_is_frozen_and_replace_keeps_everything(panda):  # noqa: ANN001
    prob = build_problem(panda, WALL, panda.home, GOAL, PlannerSettings(seed=3))
    with pytest.raises(dataclasses.FrozenInstanceError):
        prob.q_goals = ()  # type: ignore[misc]
    q = panda.home + 0.01
    other = dataclasses.replace(prob, q_start=q)
    np.testing.assert_array_equal(other.q_start, q)
    assert other.settings is prob.settings and other.planning_checker is prob.planning_checker
    assert other.q_goals is prob.q_goals and isinstance(prob.q_goals, tuple)
    assert not hasattr(prob, "_validator") and not hasattr(prob, "_control_points")


def test_registered_planner_goes_through_revalidation(panda, line_planner):  # noqa: ANN001
    # free space: the line is returned, re-validated, with the planner's parameters and evidence
    free_goal = panda.home.copy()
    free_goal[0] += 1.5
    res = solve(build_problem(panda, Scene(), panda.home, free_goal, PlannerSettings(name=line_planner)))
    assert res.status is Status.SOLVED and res.planner == line_planner
    assert res.params == {"step": "0.1"} and res.extra["evidence"] == "line"
    assert validate_path(panda, make_checker(panda, Scene(), "fcl"), res.path, 0.01).ok
    # a ball where the tool passes halfway along the line: the planner says SOLVED, solve()
    # refuses the path with the evidence
    tool_mid = panda.fk(0.5 * (panda.home + free_goal))[:3, 3]
    ball = Scene(obstacles=(Obstacle("ball", Shape("sphere", radius=0.04), Pose(tuple(tool_mid))),))
    prob = build_problem(panda, ball, panda.home, free_goal, PlannerSettings(name=line_planner))
    assert prob.issue is None, prob.evidence
    res = solve(prob)
    assert res.status is Status.INVALID_PATH and res.path is None
    assert "ball" in res.message and res.raw_path is not None
    # parameters are checked by the planner: unknown name, bad value
    with pytest.raises(PlanningError, match="has no parameter 'stpe'; did you mean 'step'"):
        get_planner(line_planner).check_params({"stpe": 1})
    with pytest.raises(PlanningError, match="expected a number > 0"):
        get_planner(line_planner).check_params({"step": -1})


def test_planner_output_is_typed():
    with pytest.raises(TypeError, match="must be a Status"):
        PlannerOutput(status="solved", path=np.zeros((2, 7)))  # type: ignore[arg-type]
    with pytest.raises(PlanningError, match="SOLVED without a path"):
        PlannerOutput(status=Status.SOLVED)
    with pytest.raises(PlanningError, match="a path with status timeout"):
        PlannerOutput(status=Status.TIMEOUT, path=np.zeros((2, 7)))


def test_settings_enums_accept_the_old_strings():
    s = PlannerSettings(backend="coal", validation_backend="fcl", edge_validation="discrete")
    assert s.backend is Backend.COAL and s.validation_backend is Backend.FCL
    assert s.edge_validation is EdgeValidation.DISCRETE and s.edge_validation == "discrete"
    with pytest.raises(PlanningError, match="edge_validation must be one of discrete, certified"):
        PlannerSettings(edge_validation="continuous")
    with pytest.raises(PlanningError, match=r"backend must be a collision backend \(coal, coal-plain, fcl"):
        PlannerSettings(backend="bullet")
    assert PlannerSettings(backend="coal-plain").backend is Backend.COAL_PLAIN


def test_context_builds_derived_objects_once(panda):  # noqa: ANN001
    prob = build_problem(panda, WALL, panda.home, GOAL, PlannerSettings(validation_backend="fcl"))
    ctx = PlanningContext(prob)
    v = ctx.validator
    assert v is ctx.validator and v.backend == "fcl" and v is not prob.checker
    assert ctx.control_points is ctx.control_points
    # a variant with another planning checker shares the validators, not the control points
    variant = ctx.for_problem(dataclasses.replace(prob, planning_checker=prob.checker))
    assert variant.validator is v and variant.replan_round == 0
    assert variant.control_points is not ctx.control_points


def test_certified_validator_prefetched_on_another_thread(panda, monkeypatch):  # noqa: ANN001
    """solve() begins the certified validator's build on another thread before the shortcutter's
    compiled call; the first access waits for it and gets that one object (built once), and a build
    that fails there is built again, and raises, at the access (as without the prefetch)."""
    import threading

    from manipplan.planning import solve

    prob = build_problem(panda, WALL, panda.home, GOAL, PlannerSettings(seed=3))
    ctx = PlanningContext(prob)
    built: list[str] = []
    real = PlanningContext._build_certified

    def counted(self):  # noqa: ANN001, ANN202
        built.append(threading.current_thread().name)
        return real(self)

    monkeypatch.setattr(PlanningContext, "_build_certified", counted)
    res = solve(prob, ctx)
    assert res.solved and res.validation.method == "certified"
    assert built == ["manipplan-certified-validator"]  # on its own thread, once
    v = ctx.certified_validator
    assert built == ["manipplan-certified-validator"] and ctx.for_problem(prob).certified_validator is v

    calls = {"n": 0}

    def failing(self):  # noqa: ANN001, ANN202
        calls["n"] += 1
        raise RuntimeError(f"build {calls['n']} failed")

    monkeypatch.setattr(PlanningContext, "_build_certified", failing)
    ctx2 = PlanningContext(prob)
    ctx2.prefetch_certified_validator()
    ctx2.prefetch_certified_validator()  # begun already: nothing more
    with pytest.raises(RuntimeError, match="build 2 failed"):
        _ = ctx2.certified_validator
    assert calls["n"] == 2
