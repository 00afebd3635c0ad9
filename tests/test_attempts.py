"""num_planning_attempts (PlannerSettings.attempts): several OMPL attempts within one budget,
the shortest solution kept (manipplan.planning.attempts)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipplan.errors import PlanningError
from manipplan.planning import attempts as att
from manipplan.planning.problem import PlannerSettings, Status
from manipplan.planning.protocol import PlannerOutput


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _fake(clock: _Clock, results: list[tuple[float, float | None]]):
    """solve_once that takes ``results[k][0]`` seconds of the fake clock and returns a straight
    path of length ``results[k][1]`` (None: not solved); records (budget, seed) of each call."""
    calls: list[tuple[float, int]] = []

    def solve_once(budget: float, seed: int) -> PlannerOutput:
        k = len(calls)
        calls.append((budget, seed))
        took, length = results[k]
        took = budget if took is None else took  # None: an anytime planner, uses all it gets
        clock.t += min(took, budget)
        if length is None or took > budget:
            return PlannerOutput(status=Status.TIMEOUT, plan_time=min(took, budget), vertices=10)
        return PlannerOutput(status=Status.SOLVED, path=np.array([[0.0], [length]]), plan_time=took, vertices=10,
                             n_motion_checks=5)

    return solve_once, calls


def _length(p: np.ndarray) -> float:
    return float(np.abs(np.diff(p[:, 0])).sum())


def test_shortest_of_the_attempts_is_kept_and_counters_add_up(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(att.time, "perf_counter", clock)
    solve_once, calls = _fake(clock, [(0.1, 3.0), (0.2, 2.0), (0.1, 2.0)])
    out = att.run_attempts(solve_once, 3, 1.0, 7, full_time=False, length=_length)
    assert out.status is Status.SOLVED and _length(out.path) == 2.0
    assert out.extra["attempt_kept"] == 2  # the tie with attempt 3 goes to the earlier one
    assert out.extra["attempts"] == 3 and out.extra["attempt_lengths"] == [3.0, 2.0, 2.0]
    assert [s for _b, s in calls] == [7, 8, 9]  # a seed per attempt
    # a planner that stops at its first solution gets all the time left for each attempt
    assert [round(b, 9) for b, _s in calls] == [1.0, 0.9, 0.7]
    assert out.vertices == 30 and out.n_motion_checks == 15 and math.isclose(out.plan_time, 0.4)
    note = att.describe(out.extra, 1.0)
    assert "3 attempts" in note and "attempt 2" in note


def test_full_time_planners_share_the_budget_and_time_runs_out(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(att.time, "perf_counter", clock)
    solve_once, calls = _fake(clock, [(None, 5.0), (None, 4.0), (None, 4.5)])  # each uses all it gets
    out = att.run_attempts(solve_once, 3, 1.5, 0, full_time=True, length=_length)
    assert [round(b, 9) for b, _s in calls] == [0.5, 0.5, 0.5] and clock.t == pytest.approx(101.5)
    assert out.status is Status.SOLVED and _length(out.path) == 4.0 and out.extra["attempt_kept"] == 2
    # a first attempt that takes the whole budget leaves none for the second
    clock2 = _Clock()
    monkeypatch.setattr(att.time, "perf_counter", clock2)
    solve_once, calls = _fake(clock2, [(2.0, None), (0.1, 1.0)])
    out = att.run_attempts(solve_once, 2, 1.0, 0, full_time=False, length=_length)
    assert len(calls) == 1 and out.status is Status.TIMEOUT and out.extra["attempts"] == 1
    assert "1 of 2 attempts" in att.describe(out.extra, 1.0) and "none solved" in att.describe(out.extra, 1.0)


def test_one_attempt_is_a_plain_call():
    calls = []

    def solve_once(budget: float, seed: int) -> PlannerOutput:
        calls.append((budget, seed))
        return PlannerOutput(status=Status.TIMEOUT)

    out = att.run_attempts(solve_once, 1, 2.5, 3, full_time=False, length=_length)
    assert calls == [(2.5, 3)] and "attempts" not in out.extra and att.describe(out.extra, 2.5) == ""


def test_settings_refuse_bad_attempts():
    assert PlannerSettings(attempts=3).attempts == 3
    for bad in (0, -1, 2.0, True, 10**6):
        with pytest.raises(PlanningError, match="attempts"):
            PlannerSettings(attempts=bad)


def test_moveit_request_attempts_plan_twice_and_keep_the_shortest(mbm_dir, panda):
    """The MBM requests ask for 2 attempts: both run within the budget, the shorter raw path is
    the one simplified and returned; the report's notes say so. --attempts-like override: 1."""
    from manipplan.paths import path_length
    from manipplan.planning.solve import solve
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    sc, rq = mbm_pairs(mbm_dir / "panda" / "bookshelf_small")[0]
    mp = load_moveit(sc, rq)
    assert mp.attempts == 2
    prob = problem_from_moveit(mp, panda, time_limit=2.0, seed=4, name="RRTConnect")
    assert prob.settings.attempts == 2
    assert any("num_planning_attempts 2" in n for n in prob.notes)
    res = solve(prob)
    assert res.solved, res.message
    assert res.extra["attempts"] == 2 and res.extra["attempts_requested"] == 2
    lengths = res.extra["attempt_lengths"]
    assert res.extra["attempt_kept"] == 1 + int(np.nanargmin(lengths))
    assert res.length_raw == pytest.approx(np.nanmin(lengths), abs=1e-5)
    assert res.length_raw == pytest.approx(path_length(prob.robot, res.raw_path))
    assert any("the shortest kept" in n for n in res.notes)
    one = problem_from_moveit(mp, panda, time_limit=2.0, seed=4, name="RRTConnect", attempts=1)
    assert one.settings.attempts == 1 and any("num_planning_attempts 2 not used" in n for n in one.notes)
    r1 = solve(one)
    assert r1.solved and "attempts" not in r1.extra
