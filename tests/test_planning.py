from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.errors import PlanningError
from manipplan.paths import densify, path_length, validate_path
from manipplan.planning import PlannerSettings, Status, available_planners, build_problem, solve
from manipplan.scene.model import Obstacle, Pose, PoseGoal, Scene, Shape

GOAL = np.array([1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8])


@pytest.fixture(scope="module")
def wall_scene():
    return Scene(obstacles=(
        Obstacle("table", Shape("box", size=(1.2, 1.2, 0.05)), Pose((0.5, 0.0, -0.03))),
        Obstacle("wall", Shape("box", size=(0.05, 0.6, 0.5)), Pose((0.5, 0.0, 0.3))),
    ))


@pytest.fixture(scope="module")
def fcl_checker(panda, wall_scene):
    return make_checker(panda, wall_scene, "fcl")


def test_every_bound_planner_is_registered():
    from manipplan.planning.ompl_bridge import bound_planners

    assert set(bound_planners()) <= set(available_planners())
    assert {"RRTConnect", "RRTstar", "BITstar", "PRM", "KPIECE1", "FMT", "AORRTC"} <= set(available_planners())


@pytest.mark.parametrize("name", available_planners())
def test_conformance_every_planner(name, panda, wall_scene, fcl_checker):
    """Each planner: solved and collision-free under the independent backend, or an honest status."""
    prob = build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(name=name, time_limit=1.0, seed=1))
    if name.startswith("Grid"):  # C-space grids are for 2-3 joints: a clear error for 7
        with pytest.raises(PlanningError, match="max_dof"):
            solve(prob)
        return
    res = solve(prob)
    assert isinstance(res.status, Status)
    assert res.planner == name
    if res.status is Status.SOLVED:
        assert res.path is not None
        np.testing.assert_allclose(res.path[0], panda.home, atol=1e-9)
        np.testing.assert_allclose(res.path[-1], GOAL, atol=1e-6)
        check = validate_path(panda, fcl_checker, res.path, resolution=0.01)
        assert check.ok, check.evidence
        assert res.length <= res.length_raw + 1e-9
        assert res.timings["plan"] > 0 and res.n_checks > 0
    else:
        assert res.path is None and res.message
    # the fast tree planners must solve this easy problem
    if name in ("RRTConnect", "BKPIECE1", "PRM"):
        assert res.status is Status.SOLVED, res.message


def test_same_seed_same_path(panda, wall_scene):
    def run(seed):
        return solve(build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(seed=seed, simplify=False)))

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.raw_path, b.raw_path)
    assert a.raw_path.shape != c.raw_path.shape or not np.array_equal(a.raw_path, c.raw_path)


def test_start_in_collision_reports_pair(panda, wall_scene):
    shelf = Obstacle("Shelf2", Shape("box", size=(0.2, 0.2, 0.2)), Pose((0.307, 0.0, 0.59)))  # around the hand
    scene = Scene(obstacles=(*wall_scene.obstacles, shelf))
    res = solve(build_problem(panda, scene, panda.home, GOAL))
    assert res.status is Status.INVALID_START and res.path is None
    assert "start state collides" in res.message and "obstacle 'Shelf2'" in res.message
    assert "panda_hand" in res.message and "depth" in res.message


def test_goal_outside_limits(panda, wall_scene):
    g = GOAL.copy()
    g[3] = 0.5
    res = solve(build_problem(panda, wall_scene, panda.home, g))
    assert res.status is Status.INVALID_GOAL and "panda_joint4" in res.message


def test_unreachable_pose_goal(panda, wall_scene):
    goal = PoseGoal(Pose((2.5, 0.0, 0.5)))
    res = solve(build_problem(panda, wall_scene, panda.home, goal, PlannerSettings(time_limit=0.3)))
    assert res.status is Status.NO_IK_SOLUTION
    assert "no IK solution" in res.message and "position error" in res.message


def test_pose_goal_via_ik_goal_set(panda, wall_scene, fcl_checker):
    T = panda.fk(GOAL)
    from manipplan.scene.model import Pose as P

    goal = PoseGoal(P.from_matrix(T))
    prob = build_problem(panda, wall_scene, panda.home, goal, PlannerSettings(seed=2))
    assert len(prob.q_goals) >= 2  # a goal set
    res = solve(prob)
    assert res.status is Status.SOLVED
    Tend = panda.fk(res.path[-1])
    assert np.linalg.norm(Tend[:3, 3] - T[:3, 3]) <= 1e-3
    assert validate_path(panda, fcl_checker, res.path).ok


def test_bad_planner_and_parameter(panda, wall_scene):
    with pytest.raises(PlanningError, match="Did you mean 'RRTConnect'"):
        solve(build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(name="RRTConect")))
    with pytest.raises(PlanningError, match="unknown parameter 'rnage'.*range"):
        solve(build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(params={"rnage": 0.3})))
    with pytest.raises(PlanningError, match="time_limit must be a positive number"):
        PlannerSettings(time_limit=0)


def test_planner_parameter_applied(panda, wall_scene):
    res = solve(build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(params={"range": 0.3})))
    assert float(res.params["range"]) == pytest.approx(0.3)


def test_continuous_joint_robot_plans(wall_scene):
    from manipplan.robot import Robot

    k = Robot.load("kinova")
    start = k.home
    goal = start.copy()
    goal[0] = start[0] + 3.0  # the short way round wraps through -pi
    goal = k.wrap(goal)
    res = solve(build_problem(k, Scene(), start, goal, PlannerSettings(seed=0)))
    assert res.status is Status.SOLVED
    # wrapping: the path length is the short way (< 3.3 rad), not 2*pi - 3
    assert res.length < 3.3


def test_densify_and_length(panda):
    path = np.array([panda.home, GOAL])
    d = densify(panda, path, 0.01)
    assert np.max(np.linalg.norm(np.diff(d, axis=0), axis=1)) <= 0.01 + 1e-12
    assert path_length(panda, d) == pytest.approx(path_length(panda, path))


def test_orientation_constraint_keeps_tool_upright(panda, fcl_checker):
    """ProjectedStateSpace planning: every dense state keeps the hand axis within tolerance."""
    from manipplan.ik import solve_ik
    from manipplan.paths import densify
    from manipplan.planning.constraints import OrientationConstraint

    c = OrientationConstraint(axis=(0, 0, 1), direction=(0, 0, -1), tolerance=0.05)
    T = panda.fk(panda.home)
    T[:3, 3] += [0.0, 0.35, -0.15]
    goal = solve_ik(panda, T, q_seed=panda.home, rng=0).q
    post = Scene(obstacles=(Obstacle("post", Shape("box", size=(0.1, 0.05, 0.3)), Pose((0.32, 0.17, 0.45))),))
    prob = build_problem(panda, post, panda.home, goal, PlannerSettings(time_limit=5, seed=0), constraints=(c,))
    res = solve(prob)
    assert res.status is Status.SOLVED, res.message
    dense = densify(panda, res.path, 0.01)
    assert max(c.angle(panda, q) for q in dense) <= 0.05
    assert validate_path(panda, make_checker(panda, post, "fcl"), res.path).ok
    # an unconstrained plan of the same problem is free to tilt the hand
    free = solve(build_problem(panda, post, panda.home, goal, PlannerSettings(time_limit=5, seed=0)))
    assert free.status is Status.SOLVED


def test_constraint_violated_at_start_is_reported(panda, wall_scene):
    from manipplan.planning.constraints import OrientationConstraint

    c = OrientationConstraint(axis=(0, 0, 1), direction=(1, 0, 0), tolerance=0.05)  # hand pointing along x
    res = solve(build_problem(panda, wall_scene, panda.home, GOAL, constraints=(c,)))
    assert res.status is Status.INVALID_START and "angle" in res.message


def test_constraint_jacobian_matches_finite_differences(panda):
    from manipplan.planning.constraints import OrientationConstraint

    c = OrientationConstraint(axis=(0, 1, 0), direction=(0, 0.6, 0.8))
    q = panda.random_q(np.random.default_rng(0))
    J = c.jacobian(panda, q)
    h = 1e-6
    fd = np.array([(c.function(panda, q + h * e) - c.function(panda, q - h * e)) / (2 * h) for e in np.eye(7)]).T
    assert np.abs(J - fd).max() < 1e-6


def test_lin_moves_the_tool_on_a_straight_line(panda):
    T = panda.fk(panda.home)
    T[:3, 3] += [0.1, 0.2, -0.2]
    res = solve(build_problem(panda, Scene(), panda.home, PoseGoal(Pose.from_matrix(T)), PlannerSettings(name="LIN")))
    assert res.status is Status.SOLVED, res.message
    from manipplan.paths import densify

    P = np.array([panda.fk(q)[:3, 3] for q in densify(panda, res.path, 0.005)])
    a, b = P[0], T[:3, 3]
    dev = np.linalg.norm(np.cross(P - a, b - a), axis=1) / np.linalg.norm(b - a)
    assert dev.max() < 1e-3  # within 1 mm of the line, also between waypoints
    assert np.linalg.norm(P[-1] - b) < 1e-3
    steps = np.abs(np.diff(res.path, axis=0)).max()
    assert steps <= 0.1 + 1e-9  # continuity


def test_lin_blocked_by_obstacle_reports_where(panda):
    T = panda.fk(panda.home)
    T[:3, 3] += [0.0, 0.3, 0.0]
    mid = panda.fk(panda.home)[:3, 3] + [0.0, 0.15, 0.0]
    wall = Scene(obstacles=(Obstacle("wall", Shape("box", size=(0.3, 0.02, 0.3)), Pose(tuple(mid))),))
    res = solve(build_problem(panda, wall, panda.home, PoseGoal(Pose.from_matrix(T)),
                              PlannerSettings(name="LIN", planning_padding=0.0)))
    assert res.status is Status.INVALID_PATH
    assert "LIN: the line collides" in res.message and "wall" in res.message


def test_compiled_constraint_matches_pinocchio(panda):
    """The compiled f, J, angle and Newton projection agree with the Pinocchio-based ones."""
    from manipplan.planning.constraints import OrientationConstraint

    rng = np.random.default_rng(4)
    for c in (OrientationConstraint(axis=(0, 1, 0), direction=(0, 0.6, 0.8)),
              OrientationConstraint(axis=(0, 0, 1), direction=(0, 0, -1), frame="panda_hand", tolerance=0.05)):
        fc = c.compiled(panda)
        Q = np.array([panda.random_q(rng) for _ in range(20)])
        for q in Q:
            assert np.allclose(fc.function(q), c.function(panda, q), atol=1e-12)
            assert np.allclose(fc.jacobian(q), c.jacobian(panda, q), atol=1e-12)
        assert np.allclose(fc.angles(Q), [c.angle(panda, q) for q in Q], atol=1e-9)
        for q in Q[:10]:
            x = q.copy()
            if fc.project(x, 1e-6, 50):  # converged: on the constraint (to the tolerance)
                assert np.linalg.norm(c.function(panda, x)) <= 1e-6
                a = c.angle(panda, x)  # f = 0 holds on the axis and on its opposite
                assert a < 1e-5 or a > np.pi - 1e-5


def test_upright_cup_scene_solves_with_the_cup_upright_at_every_sample():
    """scenes/panda_upright_cup.yaml at its own budget: the timed trajectory keeps the hand axis
    within the tolerance at every 1 kHz sample, and is collision-free under python-fcl."""
    from pathlib import Path

    from manipplan.pipeline import run
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene
    from manipplan.timing import collision_samples

    spec = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "panda_upright_cup.yaml")
    # the properties, not the speed: a budget well above the scene's 5 s keeps the test
    # deterministic on a loaded machine (10/10 seeds at 5 s: scripts/bench_constrained.py)
    for seed in (0, 7):
        prob = problem_from_spec(spec, seed=seed, time_limit=30.0)
        out = run(prob)
        assert out.status is Status.SOLVED, out.message
        (c,) = prob.constraints
        _t, q, _qd, _qdd = out.trajectory.sample_uniform(1000.0)
        assert max(c.angle(prob.robot, x) for x in q) <= c.tolerance + 1e-9
        _t, qs = collision_samples(out.trajectory, max_step=0.01)
        assert make_checker(prob.robot, prob.scene, "fcl").is_valid_batch(qs).all()


def test_same_seed_same_path_in_a_fresh_process():
    """OMPL seeds its process-wide generator once, at its first random number: the bridge seeds it
    before building anything that draws one, so a fresh process with the same seed plans the same
    path (two attempts of a sampling planner, as the MBM requests ask)."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from manipplan.planning import PlannerSettings, build_problem, solve\n"
        "from manipplan.robot import Robot\n"
        "from manipplan.scene.model import Obstacle, Pose, Scene, Shape\n"
        "r = Robot.load('panda')\n"
        "sc = Scene(obstacles=(Obstacle('wall', Shape('box', size=(0.05, 0.6, 0.5)), Pose((0.5, 0.0, 0.3))),))\n"
        f"goal = np.array({GOAL.tolist()})\n"
        "s = PlannerSettings(name='BKPIECE1', time_limit=2.0, seed=SEED, attempts=2, simplify=False)\n"
        "res = solve(build_problem(r, sc, r.home, goal, s))\n"
        "print(res.status.value, np.round(res.raw_path, 9).tolist())\n"
    )
    runs = [subprocess.run([sys.executable, "-c", code.replace("SEED", str(seed))], capture_output=True,
                           text=True, timeout=120).stdout for seed in (3, 3, 4)]
    assert runs[0].startswith("solved"), runs[0][:300]
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]  # the seed is used


def test_same_seed_same_path_in_a_fresh_process_when_planner_params_are_checked():
    """Checking a scene's planner parameters builds a throw-away OMPL planner (with a generator of
    its own) before the run: the run still plans the same path for the same seed in a fresh
    process, and another seed gives another path."""
    import subprocess
    import sys
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "scenes" / "panda_table.yaml"
    code = (
        "import numpy as np\n"
        "from manipplan.loader import load\n"
        "from manipplan.planning import solve\n"
        f"ld = load({str(scene)!r}, settings={{'name': 'RRT', 'seed': SEED, 'simplify': False, "
        "'params': {'range': 0.4}})\n"
        "res = solve(ld.problem)\n"
        "print(res.status.value, np.round(res.raw_path, 9).tolist())\n"
    )
    runs = [subprocess.run([sys.executable, "-c", code.replace("SEED", str(seed))], capture_output=True,
                           text=True, timeout=120) for seed in (5, 5, 6)]
    out = [r.stdout for r in runs]
    assert out[0].startswith("solved"), (out[0][:300], runs[0].stderr[-2000:])
    assert out[0] == out[1]
    assert out[0] != out[2]  # the seed is used


def test_same_seed_same_path_in_a_warm_process(panda, wall_scene):
    """The bridge restarts OMPL's seed sequence before each solve: in one process, the same problem
    and seed give the same path whatever was planned in between."""
    import numpy as np

    from manipplan.planning import PlannerSettings, build_problem, solve

    def raw(seed: int) -> np.ndarray:
        s = PlannerSettings(name="BKPIECE1", time_limit=2.0, seed=seed, attempts=2, simplify=False)
        res = solve(build_problem(panda, wall_scene, panda.home, GOAL, s))
        assert res.raw_path is not None, res.message
        return res.raw_path

    first = raw(3)
    other = raw(4)
    again = raw(3)
    np.testing.assert_array_equal(first, again)
    assert first.shape != other.shape or not np.array_equal(first, other)


def test_default_motion_resolution_is_moveits_step(panda, wall_scene):
    """Unset, the planner's motion-check step is MoveIt's default (longest_valid_segment_fraction
    0.005 of the group's extent, the sum of its joint ranges) over sqrt(dof): never coarser than
    MoveIt in its own metric; set, it is the user's; a constrained problem keeps 0.03 rad."""
    import math
    from dataclasses import replace
    from types import SimpleNamespace

    from manipplan.planning.constraints import OrientationConstraint
    from manipplan.planning.problem import default_resolution
    from manipplan.settings import CONSTRAINED_RESOLUTION, DEFAULT_RESOLUTION_MAX

    # the Panda's joint ranges from its URDF (franka_description): 0.0633 rad
    ranges = [2 * 2.8973, 2 * 1.7628, 2 * 2.8973, 3.0718 - 0.0698, 2 * 2.8973, 3.7525 + 0.0175, 2 * 2.8973]
    moveit_step = 0.005 * sum(ranges)  # in MoveIt's metric (the sum of the joint distances)
    assert default_resolution(panda) == pytest.approx(moveit_step / math.sqrt(7), rel=1e-4)
    prob = build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(seed=0))
    assert prob.settings.resolution == prob.resolution == pytest.approx(0.0633, abs=1e-4)
    assert prob.dense_resolution == 0.03  # the shortcutter keeps its finer step
    # any motion of Euclidean length `resolution` is at most MoveIt's step in MoveIt's metric
    d = np.ones(7) / math.sqrt(7) * prob.resolution
    assert np.abs(d).sum() <= moveit_step * (1 + 1e-9)
    mine = build_problem(panda, wall_scene, panda.home, GOAL, PlannerSettings(seed=0, resolution=0.01))
    assert mine.resolution == 0.01 and mine.dense_resolution == 0.01  # finer than dense: both
    c = OrientationConstraint(axis=(0, 0, 1), direction=(0, 0, -1), tolerance=0.05)
    cons = replace(prob, constraints=(c,), settings=replace(prob.settings, resolution=None))
    assert cons.resolution == CONSTRAINED_RESOLUTION
    # a continuous joint counts 2 pi; a +-2 pi six-joint arm (MoveIt: 0.154 rad) is capped
    one = SimpleNamespace(lower=np.array([-1.0, 0.0]), upper=np.array([1.0, 0.0]), continuous=np.array([False, True]))
    assert default_resolution(one) == pytest.approx(0.005 * (2.0 + 2 * math.pi) / math.sqrt(2))
    ur = SimpleNamespace(lower=np.full(6, -2 * math.pi), upper=np.full(6, 2 * math.pi), continuous=np.zeros(6, bool))
    assert default_resolution(ur) == DEFAULT_RESOLUTION_MAX
    with pytest.raises(PlanningError, match="resolution"):
        PlannerSettings(resolution=0.0)
    with pytest.raises(PlanningError, match="dense_resolution"):
        PlannerSettings(dense_resolution=-1.0)
