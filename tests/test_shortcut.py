"""The compiled path shortcut (``mpn_shortcut`` through ``SphereBroadphaseChecker.shortcut_path``)
is ``paths.shortcut``'s Python loop run in the library: the same path, bit for bit, and the same
states checked, on planned paths of the bundled scenes and on jagged paths of an arm with
continuous joints (kinova) and of a 9-joint two-arm robot (numpy sums 8 values and more pairwise,
fewer in order: both kinds of rows); and what it returns is collision-free under python-fcl at
0.01 rad, starts and ends where the input does, and is no longer than it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.paths import path_length, shortcut, validate_path

REPO = Path(__file__).resolve().parents[1]


def _both(monkeypatch, robot, checker, raw, seed, **kw):
    """(Python loop's path, compiled path, their states checked) with the same draws."""
    outs, checks = [], []
    for flag in ("0", "1"):
        monkeypatch.setenv("MANIPPLAN_NATIVE_SHORTCUT", flag)
        n0 = checker.n_checks
        outs.append(shortcut(robot, checker.is_valid, raw, resolution=0.03, time_limit=30.0,
                             rng=np.random.default_rng(seed), **kw))
        checks.append(checker.n_checks - n0)
    return outs[0], outs[1], checks


def _assert_good(robot, scene, raw, out):
    np.testing.assert_array_equal(out[0], raw[0])
    np.testing.assert_array_equal(out[-1], raw[-1])
    assert path_length(robot, out) <= path_length(robot, raw) + 1e-12
    check = validate_path(robot, make_checker(robot, scene, "fcl"), out, resolution=0.01)
    assert check.ok, check.evidence


def _planned(robot, scene, checker, rng, seed):
    """A raw RRTConnect path (not simplified) between random free configurations whose straight
    segment is blocked."""
    from manipplan.planning import PlannerSettings, build_problem, solve

    while True:
        a, b = robot.random_q(rng), robot.random_q(rng)
        if checker.is_valid(a) and checker.is_valid(b) and not checker.segment_valid(a, b, 0.03):
            res = solve(build_problem(robot, scene, a, b, PlannerSettings(seed=seed, simplify=False, time_limit=2.0)))
            if res.raw_path is not None:
                return res.raw_path


@pytest.mark.parametrize("name", ["panda_bookshelf", "ur5_table", "xarm7_shelf", "planar_3r_shelf"])
def test_compiled_shortcut_is_the_python_loop_on_planned_paths(lib, monkeypatch, name):
    from manipplan.planning import solve
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(REPO / "scenes" / f"{name}.yaml"))
    res = solve(prob)
    assert res.raw_path is not None and len(res.raw_path) > 2, res.message
    checker = prob.planner_checker
    assert checker.native is not None, checker.native_reason
    for seed in (0, 1, 2):
        py, c, checks = _both(monkeypatch, prob.robot, checker, res.raw_path, seed)
        np.testing.assert_array_equal(py, c)
        assert checks[0] == checks[1] > 0
    _assert_good(prob.robot, prob.scene, res.raw_path, c)


@pytest.mark.parametrize("which", ["kinova", "dual"])
def test_compiled_shortcut_is_the_python_loop_with_continuous_joints_and_many_joints(lib, monkeypatch, tmp_path,
                                                                                     which):
    from test_any_robot import dual_arm

    from manipplan.robot import Robot
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    robot = Robot.load("kinova") if which == "kinova" else Robot.load(dual_arm(tmp_path))
    assert robot.continuous.any() and robot.dof == (6 if which == "kinova" else 9)
    posts = tuple(Obstacle(f"post{i}", Shape("cylinder", radius=0.04, length=1.2),
                           Pose((0.35 * np.cos(t), 0.35 * np.sin(t), 0.6)))
                  for i, t in enumerate(np.linspace(0.0, 2 * np.pi, 7)[:-1]))
    scene = Scene(obstacles=posts)
    checker = make_checker(robot, scene, "coal")
    assert checker.native is not None, checker.native_reason
    rng = np.random.default_rng(3)
    with_points = 0
    for k in range(4):
        raw = _planned(robot, scene, checker, rng, k)
        kw = {} if k < 2 else {"max_attempts": 15, "patience": 4, "min_gain": 1e-2}
        py, c, checks = _both(monkeypatch, robot, checker, raw, k, **kw)
        np.testing.assert_array_equal(py, c)
        assert checks[0] == checks[1] > 0
        _assert_good(robot, scene, raw, c)
        with_points += any(not (row == raw).all(axis=1).any() for row in c)
    # points on the paths' segments, not only their waypoints: the draws' arithmetic was compared
    assert with_points >= 2, with_points


def test_compiled_shortcut_steps_aside_while_states_are_recorded(lib, monkeypatch):
    """With ``record`` set (every checked state kept) the checker offers no compiled shortcut: the
    Python loop runs and records its states, and gives the compiled call's path."""
    from manipplan.planning import solve
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(REPO / "scenes" / "panda_table.yaml"))
    raw = solve(prob).raw_path
    checker = prob.planner_checker
    compiled = shortcut(prob.robot, checker.is_valid, raw, resolution=0.03, time_limit=30.0,
                        rng=np.random.default_rng(5))
    checker.record = []
    try:
        assert checker.shortcut_path(raw, 0.03, np.zeros(200), -1, 25, 1e-3, 1.0) is None
        recorded = shortcut(prob.robot, checker.is_valid, raw, resolution=0.03, time_limit=30.0,
                            rng=np.random.default_rng(5))
        assert len(checker.record) > 0
    finally:
        checker.record = None
    np.testing.assert_array_equal(recorded, compiled)


def test_compiled_shortcut_refuses_bad_arguments(lib):
    from manipplan.collision.native import NativeUnavailable
    from manipplan.robot import Robot
    from manipplan.scene.model import Scene

    robot = Robot.load("panda")
    nat = make_checker(robot, Scene(), "coal").native
    path = np.array([robot.home, robot.home + 0.1, robot.home + 0.2])
    with pytest.raises(ValueError, match="shape"):
        nat.shortcut(path[:, :3], 0.03, np.zeros(10), -1, 25, 1e-3, 1.0)
    with pytest.raises(NativeUnavailable, match="uniforms"):
        nat.shortcut(path, 0.03, np.zeros(10), -1, 25, 1e-3, 1.0)  # 60 attempts need 120 draws
    with pytest.raises(NativeUnavailable, match="resolution"):
        nat.shortcut(path, 0.0, np.zeros(200), -1, 25, 1e-3, 1.0)
    out, checked = nat.shortcut(path, 0.03, np.zeros(200), -1, 25, 1e-3, 1.0)
    np.testing.assert_array_equal(out, path[[0, 2]])  # in a line: the middle waypoint goes
    assert checked > 0


def test_proxies_of_the_checker_shortcut_with_their_own_checks(lib):
    """A checker proxy that forwards its other attributes to the broadphase checker (the
    singularity guard of the "replan" policy; certified edges) is not given the compiled shortcut
    it would forward to: the Python loop runs with the proxy's own checks (manipulability, certified
    segments), each called, and the result keeps them."""
    from manipplan.collision.certified.validator import make_certified_checker
    from manipplan.planning import solve
    from manipplan.planning.guard import SingularityGuard
    from manipplan.resolve import problem_from_spec
    from manipplan.robot import manipulability_of
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(REPO / "scenes" / "panda_bookshelf.yaml"))
    raw = solve(prob).raw_path
    inner = prob.planner_checker
    assert hasattr(inner, "shortcut_path") and inner.native is not None
    robot = prob.robot
    w_min = 0.5 * min(manipulability_of(robot.jacobian(q)) for q in raw)
    guard = SingularityGuard(inner, w_min)
    assert hasattr(guard, "shortcut_path")  # forwarded: the reason for looking at the class
    calls = []
    seg = guard.segment_valid
    guard.segment_valid = lambda a, b, r: calls.append(1) or seg(a, b, r)  # type: ignore[method-assign]
    out = shortcut(robot, guard.is_valid, raw, resolution=0.03, time_limit=30.0, rng=np.random.default_rng(2))
    assert calls  # the guard's segment check ran
    assert all(manipulability_of(robot.jacobian(q)) >= w_min for q in out)
    certified = make_certified_checker(inner)
    n0 = certified.certified.n_segments
    out = shortcut(robot, certified.is_valid, raw, resolution=0.03, time_limit=30.0, rng=np.random.default_rng(2))
    assert certified.certified.n_segments > n0  # certified segments, not the compiled walk
    _assert_good(robot, prob.scene, raw, out)
