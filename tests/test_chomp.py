"""CHOMP trajectory optimisation: gradients, the planner, the smoother, parameters, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.errors import PlanningError
from manipplan.paths import validate_path
from manipplan.planning import PlannerSettings, Status, build_problem, get_planner_spec, solve
from manipplan.planning.chomp import (
    ChompObjective,
    chomp_cost,
    chomp_smooth,
    control_points,
    primitive_sdf,
    resample_keep_vertices,
)
from manipplan.scene.model import Obstacle, Pose, Scene, Shape

GOAL = np.array([1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8])
# a ball where the tool passes halfway along the straight joint-space line home -> GOAL
BALL = Scene(obstacles=(Obstacle("ball", Shape("sphere", radius=0.1), Pose((0.40, 0.27, 0.53))),))
MIXED = Scene(obstacles=(
    Obstacle("table", Shape("box", size=(1.2, 1.2, 0.05)), Pose((0.5, 0.0, -0.03))),
    Obstacle("wall", Shape("box", size=(0.05, 0.6, 0.5)), Pose((0.5, 0.0, 0.3))),
    Obstacle("ball", Shape("sphere", radius=0.1), Pose((0.3, 0.3, 0.5))),
    Obstacle("post", Shape("cylinder", radius=0.05, length=0.4), Pose((0.3, -0.3, 0.4))),
    Obstacle("bar", Shape("capsule", radius=0.05, length=0.3), Pose((0.0, 0.4, 0.4), (0.3, 0.0, 0.0, 0.95))),
))


@pytest.fixture(scope="module")
def ball_problem_fcl(panda):
    return make_checker(panda, BALL, "fcl")


def _problem(panda, scene, name="CHOMP", **kw):
    return build_problem(panda, scene, panda.home, GOAL, PlannerSettings(name=name, **kw))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.mark.parametrize("kind,param", [(0, (0.2, 0.1, 0.3)), (1, (0.2, 0.0, 0.0)), (2, (0.1, 0.2, 0.0)),
                                        (3, (0.1, 0.2, 0.0))])
def test_primitive_signed_distance_gradient(kind, param, rng):
    x = rng.uniform(-0.5, 0.5, (300, 3))
    d, g = primitive_sdf(kind, np.array(param), x)
    assert (d < 0).any() and (d > 0).any()
    h = 1e-6
    fd = np.stack([(primitive_sdf(kind, np.array(param), x + h * e)[0]
                    - primitive_sdf(kind, np.array(param), x - h * e)[0]) / (2 * h) for e in np.eye(3)], axis=1)
    assert _rel(g, fd) < 1e-5
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-9)


def test_chomp_cost_is_ratliffs():
    eps = 0.1
    c, dc = chomp_cost(np.array([-0.2, 0.0, 0.05, 0.1, 0.3]), eps)
    np.testing.assert_allclose(c, [0.25, 0.05, 0.0125, 0.0, 0.0])
    np.testing.assert_allclose(dc, [-1.0, -1.0, -0.5, 0.0, 0.0])


def test_control_point_jacobians_match_pinocchio(panda, rng):
    cp = control_points(_problem(panda, MIXED))
    Q = panda.random_q(rng, 4)
    C, J = cp.kinematics(Q)
    for n in range(len(Q)):
        Cp, Jp = cp.kinematics_pinocchio(Q[n])
        np.testing.assert_allclose(C[n], Cp, atol=1e-12)
        np.testing.assert_allclose(J[n], Jp, atol=1e-12)


def test_numba_and_numpy_clearance_agree(panda, rng):
    cp = control_points(_problem(panda, MIXED))
    C, _ = cp.kinematics(panda.random_q(rng, 6), jacobians=False)
    d1, g1, k1 = cp.clearance(C)
    cp.use_kernel = False
    try:
        d2, g2, k2 = cp.clearance(C)
    finally:
        cp.use_kernel = True
    np.testing.assert_allclose(d1, d2, atol=1e-12)
    np.testing.assert_allclose(g1, g2, atol=1e-12)
    assert (k1 == k2).all()


@pytest.mark.parametrize("velocity_weighting", [False, True])
def test_obstacle_cost_gradient_matches_finite_differences(panda, velocity_weighting):
    """Analytic gradient of the obstacle cost (spheres -> primitives, Jacobian transposes)."""
    cp = control_points(_problem(panda, MIXED))
    obj = ChompObjective(cp, panda.home, GOAL, 6, epsilon=0.1, weight=1.0, velocity_weighting=velocity_weighting)
    xi = obj.line + np.random.default_rng(0).normal(0.0, 0.1, obj.line.shape)
    U, G, stats = obj.obstacle(xi)
    assert U > 0 and stats.n_penetrating > 0  # inside and near obstacles: every branch of c(d)
    h = 1e-6
    fd = np.zeros_like(xi)
    for i in range(xi.shape[0]):
        for j in range(xi.shape[1]):
            e = np.zeros_like(xi)
            e[i, j] = h
            fd[i, j] = (obj.obstacle(xi + e, False)[0] - obj.obstacle(xi - e, False)[0]) / (2 * h)
    assert _rel(G, fd) < 1e-5
    Us, Gs = obj.smoothness(xi)
    fds = np.zeros_like(xi)
    for i in range(xi.shape[0]):
        for j in range(xi.shape[1]):
            e = np.zeros_like(xi)
            e[i, j] = h
            fds[i, j] = (obj.smoothness(xi + e)[0] - obj.smoothness(xi - e)[0]) / (2 * h)
    assert _rel(Gs, fds) < 1e-5


def test_chomp_solves_through_an_obstacle(panda, ball_problem_fcl):
    line = np.array([panda.home, GOAL])
    assert not validate_path(panda, ball_problem_fcl, line).ok  # the straight-line seed collides
    res = solve(_problem(panda, BALL, time_limit=3.0))
    assert res.status is Status.SOLVED, res.message
    assert validate_path(panda, ball_problem_fcl, res.path, resolution=0.01).ok
    np.testing.assert_allclose(res.path[0], panda.home)
    np.testing.assert_allclose(res.path[-1], GOAL)
    ex = res.extra
    assert ex["objective_after"] < ex["objective_before"]
    assert ex["iterations"] > 0
    assert len(res.path) == 42  # not shortcut afterwards (simplify=False)


def test_chomp_reports_collision_evidence_when_it_stops_early(panda):
    res = solve(_problem(panda, BALL, params={"iterations": 1, "restarts": 0}))
    assert res.status is Status.APPROXIMATE and res.path is None
    assert "collides" in res.message and "'ball'" in res.message and "segment" in res.message
    assert res.extra["objective_before"] >= res.extra["objective_after"]


def test_chomp_respects_the_time_limit(panda):
    res = solve(_problem(panda, BALL, time_limit=0.05, params={"iterations": 100000}))
    # the clock, not the iteration cap, ended the optimisation (100000 iterations take minutes)
    assert res.extra["iterations"] < 100000
    assert res.status in (Status.SOLVED, Status.TIMEOUT)
    if res.status is Status.TIMEOUT:
        assert "time limit" in res.message


def test_smoother_reduces_the_objective_of_an_rrtconnect_path(panda, ball_problem_fcl):
    prob = _problem(panda, BALL, name="RRTConnect", seed=3, simplify=False)
    raw = solve(prob)
    assert raw.solved
    sm = chomp_smooth(prob, raw.path, time_limit=2.0)
    assert sm.improved, sm.message
    assert sm.objective_after < sm.objective_before
    assert validate_path(panda, ball_problem_fcl, sm.path, resolution=0.01).ok
    np.testing.assert_allclose(sm.path[0], raw.path[0])
    np.testing.assert_allclose(sm.path[-1], raw.path[-1])


def test_resampling_keeps_the_polyline():
    P = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    R = resample_keep_vertices(P, 8)
    assert any(np.allclose(r, P[1]) for r in R)  # the corner is kept
    assert len(R) == 9 and np.allclose(R[0], P[0]) and np.allclose(R[-1], P[-1])


def test_rrtconnect_chomp_planner(panda, ball_problem_fcl):
    res = solve(_problem(panda, BALL, name="RRTConnect+CHOMP", seed=1))
    assert res.status is Status.SOLVED, res.message
    assert validate_path(panda, ball_problem_fcl, res.path, resolution=0.01).ok
    assert res.extra["objective_after"] <= res.extra["objective_before"]
    assert "iterations" in res.extra and "smoothed" in res.extra


def test_same_seed_same_result(panda):
    # budgets far above what the runs need: the iteration caps end them, not the clock (a loaded
    # machine would otherwise cut the smoothing at different iterations)
    budget = {"time_limit": 60.0, "simplify_time_limit": 60.0}
    a = solve(_problem(panda, BALL, name="RRTConnect+CHOMP", seed=5, **budget))
    b = solve(_problem(panda, BALL, name="RRTConnect+CHOMP", seed=5, **budget))
    assert a.solved and b.solved
    np.testing.assert_array_equal(a.path, b.path)
    c = solve(_problem(panda, BALL, seed=2, params={"iterations": 30}, **budget))
    d = solve(_problem(panda, BALL, seed=2, params={"iterations": 30}, **budget))
    assert c.status == d.status
    if c.solved:
        np.testing.assert_array_equal(c.path, d.path)


def test_parameters_are_validated(panda):
    with pytest.raises(PlanningError, match="unknown parameter 'itertions'.*iterations.*learning_rate"):
        solve(_problem(panda, BALL, params={"itertions": 5}))
    with pytest.raises(PlanningError, match="learning_rate.*\\(0, 1\\]"):
        solve(_problem(panda, BALL, params={"learning_rate": 2.0}))
    with pytest.raises(PlanningError, match="waypoints.*integer"):
        solve(_problem(panda, BALL, params={"waypoints": 2.5}))
    with pytest.raises(PlanningError, match="unknown parameter 'step'.*range.*shortcut"):
        solve(_problem(panda, BALL, name="RRTConnect+CHOMP", params={"step": 0.1}))
    res = solve(_problem(panda, BALL, params={"waypoints": "20", "velocity_weighting": "false"}))
    assert res.params["waypoints"] == "20" and res.params["velocity_weighting"] == "False"


def test_registered_as_manipplan_methods():
    for name in ("CHOMP", "RRTConnect+CHOMP", "APF"):
        spec = get_planner_spec(name)
        assert spec.family == "manipplan" and spec.description
    assert get_planner_spec("CHOMP").simplify is False
    assert get_planner_spec("RRTConnect+CHOMP").simplify is False
    assert {"iterations", "learning_rate", "obstacle_weight", "epsilon", "waypoints"} <= set(
        get_planner_spec("CHOMP").defaults)
