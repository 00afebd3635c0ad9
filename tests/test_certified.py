"""Certified edge validation (manipplan.collision.certified): tunnelling through a thin wall,
conservativeness of the motion bound, and no false "free" on random MBM segments."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.collision.certified import CertifiedValidator, make_certified_checker
from manipplan.errors import PlanningError
from manipplan.paths import segment_valid, validate_path
from manipplan.planning.problem import PlannerSettings

SCENES = Path(__file__).resolve().parents[1] / "scenes"


@pytest.fixture(scope="module")
def wall():
    """(robot, scene, checker, validator, q_start, q_goal) of scenes/panda_thin_wall.yaml."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(SCENES / "panda_thin_wall.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    qa = robot.q_from_dict(dict(spec.start))
    qb = robot.q_from_dict(dict(spec.goal.values))
    return robot, spec.scene, checker, CertifiedValidator(checker), qa, qb


@pytest.fixture(scope="module")
def table_pick(mbm_dir):
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    sc, rq = mbm_pairs(mbm_dir / "panda" / "table_pick")[0]
    prob = problem_from_moveit(load_moveit(sc, rq), Robot.load("panda"))
    return prob.robot, prob.checker, CertifiedValidator(prob.checker)


def test_thin_wall_tunnels_through_fixed_resolution(wall):
    robot, scene, checker, cert, qa, qb = wall
    assert checker.is_valid(qa) and checker.is_valid(qb)
    # every sample at 0.01 rad (and the planner's 0.03 rad) misses the 1.5 mm sheet, for both backends
    assert validate_path(robot, checker, [qa, qb], resolution=0.01).ok
    assert validate_path(robot, checker, [qa, qb], resolution=0.03).ok
    assert validate_path(robot, make_checker(robot, scene, "fcl"), [qa, qb], resolution=0.01).ok
    # ... yet the straight motion goes through it
    assert not validate_path(robot, checker, [qa, qb], resolution=0.001).ok

    ok, q_bad, n = cert.check_segment(qa, qb)
    assert not ok and q_bad is not None and 0 < n < 200
    # the named configuration is in (or touching) the wall
    assert not checker.is_valid(q_bad) or checker.min_distance(q_bad) <= cert.touch_tolerance
    assert "thin_wall" in checker.explain(q_bad)
    assert not cert.segment_valid(qa, qb)
    chk = cert.validate_path(robot, np.array([qa, qb]))
    assert not chk.ok and chk.segment == 0 and "thin_wall" in chk.evidence


def test_free_segments_are_certified(wall):
    robot, _scene, checker, cert, qa, _qb = wall
    qc = qa.copy()
    qc[0] = -0.1  # the same sweep, stopping short of the sheet
    ok, q_bad, n = cert.check_segment(qa, qc)
    assert ok and q_bad is None and n >= 1
    # a path of several segments, and degenerate inputs
    path = np.array([qa, qc, robot.home])
    assert validate_path(robot, checker, path, 0.001).ok
    assert cert.validate_path(robot, path).ok
    assert cert.validate_path(robot, qa[None]).ok
    assert cert.check_segment(qa, qa)[0]


def test_refusals_carry_evidence_and_budget(wall):
    robot, _scene, checker, _cert, qa, qb = wall
    tight = CertifiedValidator(checker, max_configs=1)
    ok, q_bad, n = tight.check_segment(qa, qb)
    assert not ok and q_bad is not None and n <= 1
    chk = tight.validate_path(robot, np.array([qa, qb]))
    assert not chk.ok and "not certified" in chk.evidence
    bad = qa.copy()
    bad[3] = 1.0  # outside joint 4's limits
    assert tight.validate_path(robot, np.array([qa, bad])).limit_violation
    with pytest.raises(ValueError, match="touch_tolerance"):
        CertifiedValidator(checker, touch_tolerance=0.0)


def test_motion_bound_is_conservative(table_pick):
    """For random segments, no pair's exact distance shrinks by more than the bound."""
    robot, _checker, cert = table_pick
    rng = np.random.default_rng(7)
    for _ in range(40):
        a = robot.random_q(rng)
        b = np.clip(a + rng.normal(size=robot.dof) * 0.5, robot.lower, robot.upper)
        s, ds = rng.uniform(0.0, 1.0), rng.uniform(-0.15, 0.15)
        d0 = cert.exact_distances(a + s * (b - a))
        d1 = cert.exact_distances(a + (s + ds) * (b - a))
        bound = cert.motion_bound(a, b, s, ds)
        free = d0 > 0
        assert np.all(np.maximum(d1, 0.0)[free] >= d0[free] - bound[free] - 1e-6)


def _random_segments(robot, checker, rng, n, scale, near=None):  # noqa: ANN001, ANN202
    """n segments between configurations valid under ``checker`` (with ``near``, a checker padded by a
    few cm: segments starting that close to the world)."""
    out = []
    while len(out) < n:
        a = robot.random_q(rng)
        if near is not None and near.is_valid(a):
            continue
        b = np.clip(a + rng.normal(size=robot.dof) * scale, robot.lower, robot.upper)
        if checker.is_valid(a) and checker.is_valid(b):
            out.append((a, b))
    return out


def _assert_refusal_is_real(checker, q_bad) -> None:  # noqa: ANN001
    assert not checker.is_valid(q_bad) or checker.min_distance(q_bad, include_self=True) <= 2e-4


def test_certified_never_says_free_when_dense_sampling_collides(table_pick):
    """Property: certified True ⇒ no collision at 0.001 rad; refusals name a bad configuration."""
    from dataclasses import replace

    robot, checker, cert = table_pick
    rng = np.random.default_rng(11)
    near = make_checker(robot, replace(checker.scene, padding=0.03))
    segments = _random_segments(robot, checker, rng, 30, 0.35) + _random_segments(robot, checker, rng, 40, 0.2, near)
    n_free = n_refused = n_close = 0
    for a, b in segments:
        chk = cert.validate_path(robot, np.array([a, b]))
        if chk.ok:
            n_free += 1
            n_close += chk.min_clearance < 0.01
            assert validate_path(robot, checker, [a, b], resolution=0.001).ok
        else:
            n_refused += 1
            _assert_refusal_is_real(checker, chk.first_invalid_q)
    # enough of each kind, including segments certified with less than 1 cm to spare somewhere
    assert n_free >= 20 and n_refused >= 5 and n_close >= 5, (n_free, n_refused, n_close)


def test_batched_pieces_agree_with_one_segment_at_a_time(table_pick):
    """validate_path certifies all segments in one search: same verdict per segment as the
    one-segment search (segment_valid), and the first refused segment is the one reported."""
    robot, checker, cert = table_pick
    rng = np.random.default_rng(5)
    segs = _random_segments(robot, checker, rng, 24, 0.3)
    n_bad = 0
    for k in range(0, len(segs) - 3, 4):  # paths of 4 random segments (joined end to start)
        path = [segs[k][0]]
        for a, b in segs[k:k + 4]:
            path += [a, b]
        path = np.array(path)
        one = [cert.segment_valid(a, b) for a, b in zip(path[:-1], path[1:], strict=True)]
        chk = cert.validate_path(robot, path)
        assert chk.ok == all(one)
        if not chk.ok:
            n_bad += 1
            assert chk.segment == one.index(False)
            _assert_refusal_is_real(checker, chk.first_invalid_q)
    assert n_bad >= 1


def test_self_collisions_are_caught(panda):
    """Empty scene: only self pairs. Segments with a self-colliding sample are refused, and
    certified ones are free at 0.001 rad."""
    checker = make_checker(panda)
    cert = CertifiedValidator(checker)
    rng = np.random.default_rng(5)
    n_colliding = n_free = 0
    for a, b in _random_segments(panda, checker, rng, 300, 1.5):
        discrete = validate_path(panda, checker, [a, b], resolution=0.01).ok
        if discrete and n_free >= 15:
            continue
        ok, q_bad, _n = cert.check_segment(a, b)
        if not discrete:
            n_colliding += 1
            assert not ok
            _assert_refusal_is_real(checker, q_bad)
        elif ok:
            n_free += 1
            assert validate_path(panda, checker, [a, b], resolution=0.001).ok
        if n_colliding >= 5 and n_free >= 15:
            break
    assert n_colliding >= 5 and n_free >= 15, (n_colliding, n_free)


def test_attached_objects_move_with_their_link():
    """The cup held in scenes/panda_upright_cup.yaml is part of the moving robot."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(SCENES / "panda_upright_cup.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    cert = CertifiedValidator(checker)
    assert spec.scene.attached and cert.r_max[-1].max() > 0.5  # the cup: last robot-side body
    rng = np.random.default_rng(2)
    for a, b in _random_segments(robot, checker, rng, 30, 0.4):
        ok, q_bad, _n = cert.check_segment(a, b)
        if ok:
            assert validate_path(robot, checker, [a, b], resolution=0.001).ok
        else:
            _assert_refusal_is_real(checker, q_bad)


def test_other_backends_get_a_coal_validator(wall):
    robot, scene, _checker, _cert, qa, qb = wall
    cert = CertifiedValidator(make_checker(robot, scene, "fcl"))
    assert not cert.segment_valid(qa, qb)


def test_settings_and_validate_for_return(wall):
    from manipplan.planning.problem import build_problem
    from manipplan.planning.solve import validate_for_return

    robot, scene, _checker, _cert, qa, qb = wall
    with pytest.raises(PlanningError, match="edge_validation"):
        PlannerSettings(edge_validation="continuous")
    path = np.array([qa, qb])
    disc = build_problem(robot, scene, qa, qb, PlannerSettings(planning_padding=0.0, edge_validation="discrete"))
    assert validate_for_return(disc, path).ok  # tunnelling: the dense checks at 0.01 rad both pass
    cert = build_problem(robot, scene, qa, qb, PlannerSettings(planning_padding=0.0, edge_validation="certified"))
    chk = validate_for_return(cert, path)
    assert not chk.ok and chk.segment == 0 and "thin_wall" in chk.evidence


def test_planning_with_certified_edges(wall):
    """The wrapper's segment_valid is used by the shortcutter and the OMPL motion validator; the
    returned path is certified."""
    from manipplan.planning.problem import build_problem
    from manipplan.planning.solve import solve

    robot, scene, checker, cert, qa, qb = wall
    wrapped = make_certified_checker(checker)
    assert wrapped.backend == checker.backend and wrapped.is_valid(qa)
    assert not segment_valid(robot, wrapped.is_valid, qa, qb, 0.01)  # via the wrapper's segment_valid
    assert segment_valid(robot, checker.is_valid, qa, qb, 0.01)  # the discrete check tunnels
    prob = build_problem(robot, scene, qa, qb, PlannerSettings(planning_padding=0.0, seed=3,
                                                                edge_validation="certified"))
    prob = replace(prob, planning_checker=make_certified_checker(prob.planner_checker))
    res = solve(prob)
    assert res.solved, res.message
    assert cert.validate_path(robot, res.path).ok


def test_max_abs_quadratic_is_exact():
    from manipplan.collision.certified import _max_abs_quadratic

    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b, c = rng.normal(size=(3, 4))
        h = float(rng.uniform(0.01, 2.0))
        u = np.linspace(0.0, h, 20001)[:, None]
        dense = np.abs(a * u * u + b * u + c).max(axis=0)
        got = _max_abs_quadratic(a, b, c, h)
        assert np.all(got >= dense - 1e-12) and np.allclose(got, dense, rtol=1e-6, atol=1e-9)


def _timed(robot, path):
    from manipplan.timing import retime

    return retime(np.asarray(path, dtype=float), robot.velocity_limits, robot.acceleration_limits,
                  joint_names=robot.joint_names)


def test_timed_spline_is_certified_or_refused(wall):
    """The timed trajectory through the thin wall is refused (fine sampling confirms it collides);
    a free one is certified, and fine sampling with both backends agrees."""
    from manipplan.timing import collision_samples

    robot, scene, checker, cert, qa, qb = wall
    through = _timed(robot, [qa, qb])
    fcl = make_checker(robot, scene, "fcl")
    _t, fine = collision_samples(through, max_step=0.0005)
    assert not checker.is_valid_batch(fine).all()
    chk = cert.validate_trajectory(through)
    assert not chk.ok and chk.segment is not None and "thin_wall" in chk.evidence
    assert chk.first_invalid_q is not None
    assert not checker.is_valid(chk.first_invalid_q) or checker.min_distance(chk.first_invalid_q) <= 1e-3
    qc = qa.copy()
    qc[0] = -0.1
    free = _timed(robot, [qa, qc, robot.home])
    ok = cert.validate_trajectory(free)
    assert ok.ok and ok.n_checked > 0, ok.evidence
    _t, fine = collision_samples(free, max_step=0.002)
    assert checker.is_valid_batch(fine).all() and fcl.is_valid_batch(fine).all()
    # a trajectory at rest (one waypoint)
    assert cert.validate_trajectory(_timed(robot, [qa])).ok


def test_uncertified_pieces_and_the_certified_spline_cache(wall):
    """uncertified_pieces lists every refused spline piece (the one through the wall among them)
    and nothing for a free trajectory; a spline it certified is not certified again."""
    from manipplan.timing import collision_samples

    robot, _scene, checker, _cert, qa, qb = wall
    cert = CertifiedValidator(checker)
    through = _timed(robot, [qa, qb])
    bad = cert.uncertified_pieces(through)
    assert len(bad) >= 1
    first = cert.validate_trajectory(through)
    assert not first.ok and first.segment == bad[0]
    # the colliding samples lie on refused pieces
    t, fine = collision_samples(through, max_step=0.0005)
    s, _, _ = through.path_state(t[~checker.is_valid_batch(fine)])
    x = through._spline.x
    assert set(np.searchsorted(x, s, side="right") - 1) <= set(bad.tolist())
    qc = qa.copy()
    qc[0] = -0.1
    free = _timed(robot, [qa, qc, robot.home])
    assert len(cert.uncertified_pieces(free)) == 0
    n = cert.n_queries
    again = cert.validate_trajectory(free)
    assert again.ok and cert.n_queries == n  # answered from the cache
    # the same path timed again: a new spline object with the same geometry, still cached
    assert cert.validate_trajectory(_timed(robot, [qa, qc, robot.home])).ok and cert.n_queries == n
    assert list(cert.uncertified_pieces(through)) == list(bad) and cert.n_queries == n
    qd = qc.copy()
    qd[0] = -0.2
    assert cert.validate_trajectory(_timed(robot, [qa, qd, robot.home])).ok and cert.n_queries > n


def test_the_certified_spline_cache_forgets_on_a_held_joint_change():
    """A spline certified with the fingers at one opening is certified again when they move
    (the certificate depends on the held joints)."""
    from manipplan.robot import Robot
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    robot = Robot.load("panda")
    tip = robot.fk(robot.home)[:3, 3]
    scene = Scene(obstacles=(Obstacle("block", Shape("box", size=(0.1, 0.1, 0.1)), Pose(tuple(tip + [0.0, 0.0, -0.3]))),))
    cert = CertifiedValidator(make_checker(robot, scene))
    q2 = robot.home.copy()
    q2[0] += 0.5
    traj = _timed(robot, [robot.home, q2])
    assert cert.validate_trajectory(traj).ok
    n = cert.n_queries
    assert cert.validate_trajectory(traj).ok and cert.n_queries == n
    finger = robot.fixed_joint_names[0]
    robot.set_fixed_joints({finger: 0.01})
    assert cert.validate_trajectory(traj).ok and cert.n_queries > n


def test_clearance_profile_is_coal_where_it_matters(wall):
    """Below 2 cm (and at the minimum) the profile is coal's exact distance; above, a lower bound
    of it (convex hulls); the closest pair is named."""
    from manipplan.collision.certified import CLEARANCE_EXACT_WITHIN

    robot, _scene, checker, cert, qa, qb = wall
    Q = np.vstack([qa + s * (qb - qa) for s in np.linspace(0, 1, 60)]
                  + [robot.home + s * (qa - robot.home) for s in np.linspace(0, 1, 10)])
    ref = np.array([checker.min_distance(q) for q in Q])
    Q, ref = Q[ref > 1e-3], ref[ref > 1e-3]  # free states, some close to the sheet
    d, arg = cert.clearance_profile(Q)
    near = ref < CLEARANCE_EXACT_WITHIN
    assert near.any() and (~near).any()
    assert np.allclose(d[near], ref[near], atol=1e-6)
    assert np.all(d <= ref + 1e-6) and np.all(d > 0)
    k = int(np.argmin(d))
    assert abs(d[k] - ref.min()) < 1e-6 and np.argmin(ref) == k
    dist, a, b = checker.closest(Q[k])
    assert set(cert.pair_names(int(arg[k]))) == {a, b}


def test_convex_hulls_bound_mesh_distances_from_below(mbm_dir):
    """The certification's lower bounds come from convex hulls of the robot meshes. A hull that
    holds every mesh vertex (coal's buildConvexRepresentation) makes coal's hill-climbing support
    stop at interior vertices and over-estimate the distance: a Robotiq finger tip touching a can
    (MBM UR5 bookshelf_small 0036) read 25.7 mm. Every hull distance must be <= the mesh distance,
    and that state must be refused."""
    from manipplan.collision.certified import _EXACT_TOL
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    d = mbm_dir / "ur5"
    if not (d / "robot" / "ur5.urdf").is_file():
        pytest.skip("no ../shared/mbm/ur5")
    pairs = {rq.name: (sc, rq) for sc, rq in mbm_pairs(d / "bookshelf_small")}
    prob = problem_from_moveit(load_moveit(*pairs["request0036.yaml"]), Robot.load(str(d / "robot" / "ur5.urdf")))
    v = CertifiedValidator(prob.checker)
    q = np.array([-1.19124, -0.852843, -1.976253, -0.085938, 0.276611, -0.34964])
    every = np.arange(len(v._pa))
    exact, hull = v.exact_distances(q), v._hull_raw(q, every)
    assert np.all(hull <= exact + _EXACT_TOL), (hull - exact).max()  # GJK tolerance
    assert exact.min() < 1e-4  # the finger tip touches the can here
    assert not v.segment_valid(q, q)
    # and on random states of the same scene: hulls never above the meshes
    rng = np.random.default_rng(3)
    for qr in rng.uniform(prob.robot.lower, prob.robot.upper, size=(20, prob.robot.dof)):
        assert np.all(v._hull_raw(qr, every) <= v.exact_distances(qr) + _EXACT_TOL)


def test_pair_tables_are_shared_only_by_checkers_with_the_same_pairs(table_pick):
    """build_tables keeps its pairs and coefficients per robot, bodies and checked pairs: a checker
    of the same scene with its obstacles moved gets the very tables an uncached build makes, with
    its own obstacles' poses in the kernel's arguments; one whose scene allows a contact (fewer
    pairs) or is padded gets tables of its own."""
    from manipplan.collision.certified import tables as T

    robot, checker, _cert = table_pick
    scene = checker.scene
    ob = scene.obstacles[0]
    moved = replace(scene, obstacles=(replace(ob, pose=replace(ob.pose, position=tuple(np.add(ob.pose.position, 0.1)))),
                                      *scene.obstacles[1:]))
    allowed = replace(scene, allowed_pairs=scene.allowed_pairs | {frozenset({"panda_hand", ob.name})})
    padded = replace(scene, padding=scene.padding + 0.01)

    def fresh(src):
        T._TABLES_CACHE.clear()
        return T.build_tables(src)

    first = T.build_tables(make_checker(robot, scene))
    for sc in (moved, allowed, padded):
        src = make_checker(robot, sc)
        got, want = T.build_tables(src), fresh(src)
        for f in ("pa", "pb", "pw", "pad", "pin_idx", "no_ub", "mask_a", "mask_b", "Wmax", "Qm", "r_max"):
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f), err_msg=f)
        assert got.names == want.names
        assert got.args[11] is src.model.oinv  # this checker's obstacle poses
        assert not got.Wmax.flags.writeable
        if sc is moved:
            assert got.Wmax is first.Wmax  # shared: the same pairs
            assert not np.array_equal(src.model.oinv, first.args[11])
        else:  # other pairs, or another padding: tables of their own, not the scene's
            assert T.build_tables(src).Wmax is not T.build_tables(make_checker(robot, scene)).Wmax
    assert len(T.build_tables(make_checker(robot, allowed)).pa) == len(first.pa) - 1
