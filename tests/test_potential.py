"""Artificial potential field planner: reaching goals, getting stuck (and saying so), gradients."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.errors import PlanningError
from manipplan.paths import validate_path
from manipplan.planning import PlannerSettings, Status, build_problem, solve
from manipplan.planning.chomp import control_points
from manipplan.planning.potential import PotentialField, fade, repulsive
from manipplan.scene.model import Obstacle, Pose, PoseGoal, Scene, Shape

GOAL = np.array([1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8])
SMALL = Scene(obstacles=(Obstacle("ball", Shape("sphere", radius=0.07), Pose((0.40, 0.27, 0.53))),))
# a wall between two mirror-image configurations (joint 1 at -0.7 and +0.7)
WALL = Scene(obstacles=(Obstacle("wall", Shape("box", size=(0.7, 0.04, 0.6)), Pose((0.47, 0.0, 0.3))),))


def _mirror_pair(panda):
    qs, qg = panda.home.copy(), panda.home.copy()
    qs[0], qg[0] = -0.7, 0.7
    qs[6] = qg[6] = 0.0
    return qs, qg


def _apf(panda, scene, start, goal, **kw):
    return solve(build_problem(panda, scene, start, goal, PlannerSettings(name="APF", **kw)))


def test_apf_reaches_a_goal_in_free_space(panda):
    res = _apf(panda, Scene(), panda.home, GOAL)
    assert res.status is Status.SOLVED, res.message
    np.testing.assert_allclose(res.raw_path[-1], GOAL)  # the exact goal is appended
    assert validate_path(panda, make_checker(panda, Scene(), "fcl"), res.path).ok


def test_apf_goes_around_a_small_obstacle(panda):
    fcl = make_checker(panda, SMALL, "fcl")
    assert not validate_path(panda, fcl, np.array([panda.home, GOAL])).ok  # the straight line collides
    res = _apf(panda, SMALL, panda.home, GOAL)
    assert res.status is Status.SOLVED, res.message
    assert validate_path(panda, fcl, res.raw_path, resolution=0.01).ok
    assert validate_path(panda, fcl, res.path, resolution=0.01).ok


def test_apf_reaches_a_pose_goal(panda):
    T = panda.fk(GOAL)
    res = _apf(panda, Scene(), panda.home, PoseGoal(Pose.from_matrix(T)))
    assert res.status is Status.SOLVED, res.message
    np.testing.assert_allclose(panda.fk(res.path[-1])[:3, 3], T[:3, 3], atol=2e-3)


def test_apf_gets_stuck_behind_a_wall_and_says_so(panda):
    qs, qg = _mirror_pair(panda)
    fcl = make_checker(panda, WALL, "fcl")
    assert fcl.is_valid(qs) and fcl.is_valid(qg)
    assert not validate_path(panda, fcl, np.array([qs, qg])).ok
    res = _apf(panda, WALL, qs, qg, time_limit=5.0)
    assert res.status is not Status.SOLVED and res.path is None
    assert res.status is Status.TIMEOUT
    msg = res.message
    assert "local minimum" in msg and "q=[" in msg
    assert "from the goal" in msg and "nearest obstacle 'wall'" in msg
    assert res.extra["joint_distance"] > 0.1
    # a sampling planner does solve it: the failure is the method's, not the problem's
    rrt = solve(build_problem(panda, WALL, qs, qg, PlannerSettings(name="RRTConnect", time_limit=2.0)))
    assert rrt.solved


def test_apf_is_deterministic_with_the_seed(panda):
    qs, qg = _mirror_pair(panda)
    # the iteration budget ends both runs, not the clock: a time limit reached at different
    # iterations on a loaded machine would make two seeded runs differ
    kw = dict(seed=4, time_limit=60.0, params={"random_walks": 2, "max_iterations": 400})
    a = _apf(panda, WALL, qs, qg, **kw)
    b = _apf(panda, WALL, qs, qg, **kw)
    assert a.status == b.status and a.message == b.message
    assert a.extra["iterations"] == b.extra["iterations"]
    assert a.extra["random_walks_used"] >= 1


def test_total_potential_gradient_matches_finite_differences(panda):
    prob = build_problem(panda, WALL, *_mirror_pair(panda), PlannerSettings(name="APF"))
    cp = control_points(prob)
    qg = prob.q_goals[0]
    field = PotentialField(panda, cp, qg, panda.fk(qg), k_position=1.0, k_orientation=0.3, k_joint=0.2,
                           eta=1e-4, rho0=0.15, goal_fade=0.3)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(400):
        q = panda.random_q(rng)
        C, _ = cp.kinematics(q[None], jacobians=False)
        d = cp.clearance(C[0])[0]
        if not (0.02 < d.min() < 0.12):
            continue  # want repulsion active and away from the 1 cm linear continuation
        v = field.evaluate(q)
        h = 1e-6
        fd = np.array([(field.evaluate(q + h * e).U - field.evaluate(q - h * e).U) / (2 * h)
                       for e in np.eye(panda.dof)])
        assert v.U_repulsive > 0
        assert np.linalg.norm(v.grad - fd) / np.linalg.norm(fd) < 1e-5
        checked += 1
        if checked == 3:
            break
    assert checked == 3
    # inside the fade band around the goal
    q = qg + 0.45 / np.sqrt(panda.dof)
    v = field.evaluate(q)
    fd = np.array([(field.evaluate(q + 1e-6 * e).U - field.evaluate(q - 1e-6 * e).U) / 2e-6
                   for e in np.eye(panda.dof)])
    assert np.linalg.norm(v.grad - fd) / np.linalg.norm(fd) < 1e-5


def test_repulsive_potential_and_fade():
    rho = np.array([0.005, 0.01, 0.05, 0.1, 0.2, np.inf])
    U, dU = repulsive(rho, 1e-4, 0.1)
    assert U[0] > U[1] > U[2] > 0 and U[3] == U[4] == U[5] == 0
    assert dU[0] == pytest.approx(dU[1])  # linear below 1 cm
    assert np.isfinite(U).all() and np.isfinite(dU).all()
    assert fade(0.1, 0.3) == (0.0, 0.0) and fade(0.7, 0.3) == (1.0, 0.0)
    f, df = fade(0.45, 0.3)
    assert f == pytest.approx(0.5) and df > 0


def test_unknown_apf_parameter(panda):
    with pytest.raises(PlanningError, match="unknown parameter 'rho_0'.*rho0.*step"):
        _apf(panda, SMALL, panda.home, GOAL, params={"rho_0": 0.1})
    with pytest.raises(PlanningError, match="step.*> 0"):
        _apf(panda, SMALL, panda.home, GOAL, params={"step": 0})
