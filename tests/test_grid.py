"""Grid search in C-space (GridAstar / GridDijkstra): optimality, wrap-around, admissibility,
independent validation, honest failures, registry and CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.errors import PlanningError
from manipplan.paths import validate_path
from manipplan.planning import PlannerSettings, Status, build_problem, solve
from manipplan.planning.grid import (
    GridOptions,
    build_grid,
    cell_costs,
    grid_search,
    heuristic,
)
from manipplan.robot import Robot
from manipplan.scene.model import Obstacle, Pose, Scene, Shape

REPO = Path(__file__).resolve().parents[1]
POSTS = REPO / "scenes" / "planar_2r_posts.yaml"
BLOCKED = REPO / "scenes" / "planar_2r_blocked.yaml"


def _problem(path: Path, **settings):
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    return problem_from_spec(load_scene(path), **settings)


@pytest.fixture(scope="module")
def r2() -> Robot:
    return Robot.load("planar_2r")


@pytest.fixture(scope="module")
def posts_results():
    """GridAstar and GridDijkstra on the posts scene (solved once for several tests)."""
    out = {}
    for name in ("GridAstar", "GridDijkstra"):
        prob = _problem(POSTS, name=name)
        out[name] = (prob, solve(prob))
    return out


def test_astar_and_dijkstra_same_cost_astar_expands_fewer(posts_results):
    (_, a), (_, d) = posts_results["GridAstar"], posts_results["GridDijkstra"]
    assert a.status is Status.SOLVED and d.status is Status.SOLVED, (a.message, d.message)
    assert a.extra["grid_cost"] == pytest.approx(d.extra["grid_cost"], abs=1e-6)
    assert a.planner_data_vertices == a.extra["expanded"]  # extra["vertices"] = expanded cells
    assert a.planner_data_vertices < 0.5 * d.planner_data_vertices
    assert a.extra["grid_shape"] == [128, 128] and a.extra["grid_cells"] == 128 * 128


def test_path_is_collision_free_under_fcl(posts_results):
    for prob, res in posts_results.values():
        fcl = make_checker(prob.robot, prob.scene, "fcl")
        for path in (res.raw_path, res.path):
            np.testing.assert_allclose(path[0], prob.q_start, atol=1e-12)
            np.testing.assert_allclose(path[-1], prob.q_goals[0], atol=1e-12)
            check = validate_path(prob.robot, fcl, path, resolution=0.005)
            assert check.ok, check.evidence


def test_astar_cost_is_the_grid_optimum():
    """A*'s grid cost equals the exhaustive Dijkstra cost between the snapped cells (+ the two
    connecting segments) when no edge was rejected."""
    prob = _problem(POSTS)
    grid = build_grid(prob.robot, prob.planner_checker, q_base=prob.q_start, cells_per_joint=96)
    res = grid_search(grid, prob.planner_checker, prob.q_start, prob.q_goals, algorithm="astar")
    assert res.status == "solved"
    s, g = res.cells[0], res.cells[-1]
    truth = cell_costs(grid, s).reshape(-1)[g]
    conn = sum(float(np.linalg.norm(grid.sub_distance(grid.project(q)[0], grid.centres(c)[0])))
               for q, c in ((prob.q_start, s), (prob.q_goals[0], g)))
    if res.edges_rejected == 0:
        assert res.cost == pytest.approx(truth + conn, abs=1e-9)
    else:
        assert res.cost >= truth + conn - 1e-9
    dj = grid_search(grid, prob.planner_checker, prob.q_start, prob.q_goals, algorithm="dijkstra")
    assert dj.cost == pytest.approx(res.cost, abs=1e-9) and res.expanded < dj.expanded


def test_heuristic_is_admissible_and_consistent(r2):
    prob = _problem(POSTS)
    grid = build_grid(r2, prob.planner_checker, q_base=prob.q_start, cells_per_joint=64)
    free = np.flatnonzero(grid.free.reshape(-1))
    rng = np.random.default_rng(5)
    for goal in rng.choice(free, size=4, replace=False):
        cost = cell_costs(grid, int(goal)).reshape(-1)  # undirected: cost to the goal
        cells = rng.choice(free, size=400, replace=False)
        h = heuristic(grid, cells, [goal])
        reach = np.isfinite(cost[cells])
        assert reach.sum() > 100
        assert np.all(h[reach] <= cost[cells][reach] + 1e-9)
        assert np.any(h[reach] < cost[cells][reach] - 0.1)  # obstacles make real paths longer
    # consistency: h(u) <= c(u, v) + h(v) for neighbours, across the +-pi seam too
    goal = [int(free[0])]
    for u in rng.choice(free, size=200, replace=False):
        cu = np.array(np.unravel_index(u, grid.shape))
        for o in ((1, 0), (0, 1), (1, 1), (-1, 1)):
            cv = cu + np.array(o)
            cv[0] %= grid.shape[0]  # joint1 wraps
            if not 0 <= cv[1] < grid.shape[1]:
                continue
            v = np.ravel_multi_index(tuple(cv), grid.shape)
            step = float(np.linalg.norm(np.array(o) * grid.step))
            assert heuristic(grid, [u], goal)[0] <= step + heuristic(grid, [v], goal)[0] + 1e-12


def test_wrap_around_continuous_joint_is_used(r2):
    """joint1 is continuous: from 2.8 to -2.8 rad the way across +-pi (0.68 rad) is taken; with
    that way blocked the path must go the long way round (> 5 rad)."""
    side = Obstacle("side_post", Shape("box", size=(0.12, 0.12, 0.3)), Pose((0.0, 0.75, 0.0)))
    open_scene = Scene(obstacles=(side,))
    start, goal = np.array([2.8, 0.3]), np.array([-2.8, 0.3])
    res = solve(build_problem(r2, open_scene, start, goal, PlannerSettings(name="GridAstar", simplify=False)))
    assert res.status is Status.SOLVED, res.message
    assert res.length == pytest.approx(2 * math.pi - 5.6, abs=0.05)
    jumps = np.abs(np.diff(res.path[:, 0]))
    assert jumps.max() > math.pi  # the stored angles wrap from +pi to -pi
    fcl = make_checker(r2, open_scene, "fcl")
    assert validate_path(r2, fcl, res.path).ok
    # block the seam: a post behind the shoulder (at angle pi)
    seam = Obstacle("seam_post", Shape("box", size=(0.12, 0.12, 0.3)), Pose((-0.35, 0.0, 0.0)))
    res2 = solve(build_problem(r2, Scene(obstacles=(side, seam)), start, goal,
                               PlannerSettings(name="GridAstar", simplify=False, time_limit=5)))
    assert res2.status is Status.SOLVED, res2.message
    assert res2.length > 5.0
    assert np.abs(np.diff(res2.path[:, 0])).max() < math.pi


def test_no_path_is_reported_honestly():
    for name in ("GridAstar", "GridDijkstra"):
        prob = _problem(BLOCKED, name=name)
        assert prob.issue is None  # start and goal are valid
        res = solve(prob)
        assert res.status is Status.NO_PATH and res.path is None  # proven, not "approximate"
        assert "no path in the C-space grid at this resolution" in res.message
        assert "expanded" in res.message and "closest" in res.message
        assert "time limit" not in res.message  # the grid was exhausted, the clock did not stop it
        assert res.extra["expanded"] > 1000 and res.extra["searches"] >= 1


def test_timeout_is_timeout(r2):
    prob = _problem(POSTS, name="GridAstar", time_limit=1e-5)
    res = solve(prob)
    assert res.status is Status.TIMEOUT and "time limit" in res.message


def test_more_joints_than_max_dof_is_a_clear_error(panda):
    prob = build_problem(panda, Scene(), panda.home, panda.home + 0.1, PlannerSettings(name="GridAstar"))
    with pytest.raises(PlanningError, match=r"max_dof=3.*sampling planner.*joints="):
        solve(prob)
    with pytest.raises(PlanningError, match="4 joints were chosen"):
        solve(build_problem(panda, Scene(), panda.home, panda.home, PlannerSettings(
            name="GridDijkstra", params={"joints": "panda_joint1,panda_joint2,panda_joint3,panda_joint4"})))


def test_params_are_validated_and_parsed():
    with pytest.raises(PlanningError, match="unknown parameter 'cells_per_jont'.*Did you mean 'cells_per_joint'"):
        GridOptions.from_params({"cells_per_jont": 3})
    with pytest.raises(PlanningError, match="integers >= 2"):
        GridOptions.from_params({"cells_per_joint": "1"})
    assert GridOptions.from_params({"cells_per_joint": "64"}).cells_per_joint == 64
    assert GridOptions.from_params({"cells_per_joint": "64,32", "joints": "a, b"}).cells_per_joint == (64, 32)
    assert GridOptions.from_params({"joints": "a, b"}).joints == ("a", "b")
    assert GridOptions.from_params({"cells_per_joint": "auto", "joints": "all"}) == GridOptions()
    prob = _problem(POSTS, name="GridAstar", params={"cells_per_joint": "64,48"})
    res = solve(prob)
    assert res.status is Status.SOLVED and res.extra["grid_shape"] == [64, 48]
    with pytest.raises(PlanningError, match="'joint9' is not a planning-group joint.*joint1, joint2"):
        solve(_problem(POSTS, name="GridAstar", params={"joints": "joint1,joint9"}))


def test_three_joints_planar_3r():
    prob = _problem(REPO / "scenes" / "planar_3r_shelf.yaml", name="GridAstar", params={"cells_per_joint": 32})
    a = solve(prob)
    assert a.status is Status.SOLVED, a.message
    assert a.extra["grid_shape"] == [32, 32, 32]
    d = solve(_problem(REPO / "scenes" / "planar_3r_shelf.yaml", name="GridDijkstra",
                       params={"cells_per_joint": 32}))
    assert d.extra["grid_cost"] == pytest.approx(a.extra["grid_cost"], abs=1e-6)
    assert a.extra["expanded"] < d.extra["expanded"]
    fcl = make_checker(prob.robot, prob.scene, "fcl")
    assert validate_path(prob.robot, fcl, a.path).ok


def test_joint_slice_of_a_7dof_arm():
    """Two Panda joints searched, the other five held at the start values."""
    prob = _problem(REPO / "scenes" / "panda_cspace_pillar.yaml", params={"joints": "panda_joint1,panda_joint2",
                                                                          "cells_per_joint": 64})
    res = solve(prob)
    assert res.status is Status.SOLVED, res.message
    assert np.ptp(res.path[:, 2:], axis=0).max() < 1e-12
    fcl = make_checker(prob.robot, prob.scene, "fcl")
    assert validate_path(prob.robot, fcl, res.path).ok
    # a goal that moves another joint is not in the slice: an honest status
    g = prob.q_goals[0].copy()
    g[3] += 0.2
    bad = solve(build_problem(prob.robot, prob.scene, prob.q_start, g, prob.settings))
    assert bad.status is Status.INVALID_GOAL and "panda_joint4" in bad.message


def test_registered_and_cli_plan():
    from manipplan.cli import main
    from manipplan.planning import available_planners

    assert {"GridAstar", "GridDijkstra"} <= set(available_planners())
    assert main(["plan", str(POSTS), "--planner", "GridAstar", "--quiet"]) == 0
    assert main(["plan", str(BLOCKED), "--quiet"]) == 1


def test_coal_answers_do_not_depend_on_query_history(r2):
    """Regression: Pinocchio enables coal's cached GJK guess; with it, a 25 mm box-box penetration
    was sometimes reported free depending on the previous query. The checker turns it off."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(BLOCKED)
    robot = robot_for_spec(spec)
    q = np.array([-math.pi / 2, -0.623])  # link1 25 mm into post_right
    rng = np.random.default_rng(0)
    for backend in ("coal",):
        c = make_checker(robot, spec.scene, backend)
        wrong = 0
        for _ in range(500):
            c.is_valid(np.array([rng.uniform(-math.pi, math.pi), rng.uniform(-2.9, 2.9)]))
            wrong += c.is_valid(q)
        assert wrong == 0


def test_python_kernel_matches_compiled(r2):
    """The search kernel runs unchanged without numba (slowly): same costs, same expansions."""
    from manipplan.planning import grid_kernel as K  # the compiled kernel
    from manipplan.planning import grid_search as G  # the search that runs it

    prob = _problem(POSTS)
    grid = build_grid(r2, prob.planner_checker, q_base=prob.q_start, cells_per_joint=24)
    free = np.flatnonzero(grid.free.reshape(-1))
    offs = G._offsets(2)
    args = (grid.free.reshape(-1).copy(), np.array(grid.shape, dtype=np.int64), grid.wrap.copy(), grid.step.copy(),
            np.ascontiguousarray(offs), G._offset_costs(grid), np.zeros(grid.n_cells, dtype=np.uint32), int(free[0]),
            np.array([free[-1]], dtype=np.int64), np.array([0.1]), True)
    py = K._search_kernel(*args)
    nb = G._kernel()(*args)
    assert py[3] == nb[3] and py[5] == nb[5]
    assert py[4] == pytest.approx(nb[4], abs=1e-12)
    np.testing.assert_allclose(py[1], nb[1])
