"""The compiled certified search (mpnative.cpp ``mpn_certify``) against the Python search of
manipplan.collision.certified.search: the same verdicts (and refused configurations) on real MBM
paths and timed splines, on crafted near-contact segments and on budget refusals; its
certificates hold under an independent python-fcl check at 0.01 rad; without the library the
Python search answers."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker, native
from manipplan.collision.certified import CertifiedValidator
from manipplan.paths import validate_path

SCENES = Path(__file__).resolve().parents[1] / "scenes"


@pytest.fixture(scope="module")
def lib():
    lb = native.library()
    if lb is None:
        pytest.skip(f"compiled library unavailable: {native.status().reason}")
    return lb


def _pair(checker):  # noqa: ANN001, ANN202
    c = CertifiedValidator(checker, search="native")
    p = CertifiedValidator(checker, search="python")
    assert c.native_search is not None and p.native_search is None
    return c, p


def _same_check(a, b) -> None:  # noqa: ANN001 - two CertifiedPathCheck
    assert a.ok == b.ok, (a.evidence, b.evidence)
    assert a.segment == b.segment
    assert a.n_checked == b.n_checked and a.n_exact == b.n_exact
    assert a.evidence == b.evidence or "clearance" in a.evidence  # contact: clearances to round-off
    if a.first_invalid_q is not None:
        np.testing.assert_allclose(a.first_invalid_q, b.first_invalid_q, rtol=0, atol=1e-12)
    if np.isfinite(b.min_clearance):
        assert a.min_clearance == pytest.approx(b.min_clearance, rel=1e-9, abs=1e-12)


def _recorded(prob):  # noqa: ANN001, ANN202
    """The answer of ``pipeline.run`` and the paths / splines its validator was asked about (timed
    trajectories, and the geometries retiming certified beside TOPP-RA)."""
    from manipplan.pipeline import PipelineOptions, run

    paths, trajs = [], []
    V = CertifiedValidator
    vp, up, ub = V.validate_path, V.uncertified_pieces, V.uncertified_pieces_begin

    def rec_path(self, robot, path):  # noqa: ANN001, ANN202
        paths.append(np.array(path, dtype=float))
        return vp(self, robot, path)

    def rec_pieces(self, traj):  # noqa: ANN001, ANN202
        trajs.append(traj)
        return up(self, traj)

    def rec_begin(self, traj):  # noqa: ANN001, ANN202
        trajs.append(traj)
        return ub(self, traj)

    V.validate_path, V.uncertified_pieces, V.uncertified_pieces_begin = rec_path, rec_pieces, rec_begin
    try:
        out = run(prob, PipelineOptions())
    finally:
        V.validate_path, V.uncertified_pieces, V.uncertified_pieces_begin = vp, up, ub
    return out, paths, trajs


@pytest.mark.parametrize(("robot_name", "name"), [("panda", "table_pick"), ("panda", "box"),
                                                   ("panda", "bookshelf_small"), ("ur5", "box")])
def test_compiled_and_python_search_agree_on_mbm_answers(lib, mbm_dir, panda, robot_name, name):
    """Every path and timed spline the pipeline certified on an MBM problem: the same answer from
    both searches (verdict, refused piece, configurations evaluated, exact queries, smallest
    clearance); what the compiled search certifies is free under python-fcl at 0.01 rad. The UR5
    (its own URDF, a mimic gripper whose mirrored links share mesh files) gets the compiled search too."""
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit
    from manipplan.timing import collision_samples

    robot = panda if robot_name == "panda" else Robot.load(str(mbm_dir / "ur5" / "robot" / "ur5.urdf"))
    sc, rq = mbm_pairs(mbm_dir / robot_name / name)[1]
    prob = problem_from_moveit(load_moveit(sc, rq), robot, time_limit=1.0, seed=0)
    out, paths, trajs = _recorded(prob)
    assert paths and trajs
    c, p = _pair(prob.checker)
    fcl = make_checker(prob.robot, prob.scene, "fcl")
    for path in paths:
        a, b = c.validate_path(prob.robot, path), p.validate_path(prob.robot, path)
        _same_check(a, b)
        if a.ok:
            assert validate_path(prob.robot, fcl, path, resolution=0.01).ok
    n_pieces = 0
    for tr in trajs:
        pa, pp = c.uncertified_pieces(tr), p.uncertified_pieces(tr)
        np.testing.assert_array_equal(pa, pp)
        n_pieces += len(tr._spline.x) - 1
        _same_check(c.validate_trajectory(tr), p.validate_trajectory(tr))
        if not len(pa):
            _t, qs = collision_samples(tr, max_step=0.01, rate_hz=100.0)
            assert fcl.is_valid_batch(qs).all()
    assert n_pieces >= 3
    assert c.n_queries == p.n_queries and c.n_exact == p.n_exact and c.n_hull == p.n_hull
    # the clearance profile of the answer (analysis), compiled and in Python
    _t, qs = collision_samples(out.trajectory, max_step=0.05, rate_hz=20.0)
    dc, ac = c.clearance_profile(qs)
    dp, ap = p.clearance_profile(qs)
    np.testing.assert_array_equal(ac, ap)
    np.testing.assert_allclose(dc, dp, rtol=0, atol=1e-12)
    assert c.n_exact == p.n_exact and c.n_hull == p.n_hull
    k = int(np.argmin(dc))  # the minimum is coal's mesh distance
    assert dc[k] == pytest.approx(float(c.exact_distances(qs[k])[ac[k]]), abs=1e-12)


def test_compiled_and_python_search_agree_near_contact(lib, mbm_dir, panda):
    """Random segments on an MBM table scene, many of them starting within a few cm of the world
    (certified with millimetres to spare, or refused), in one path and one at a time: the same
    verdicts and refused configurations; every refusal of the compiled search is real."""
    from dataclasses import replace

    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    sc, rq = mbm_pairs(mbm_dir / "panda" / "table_pick")[0]
    prob = problem_from_moveit(load_moveit(sc, rq), panda)
    robot, checker = prob.robot, prob.checker
    c, p = _pair(checker)
    near = make_checker(robot, replace(checker.scene, padding=0.03))
    rng = np.random.default_rng(3)
    segs = []
    while len(segs) < 40:
        a = robot.random_q(rng)
        if len(segs) % 2 == 0 and near.is_valid(a):
            continue
        b = np.clip(a + rng.normal(size=robot.dof) * 0.3, robot.lower, robot.upper)
        if checker.is_valid(a) and checker.is_valid(b):
            segs.append((a, b))
    verdicts = []
    for a, b in segs:
        ca, pa = c._check(a, b), p._check(a, b)
        assert ca[0] == pa[0] and ca[2] == pa[2]
        verdicts.append(ca[0])
        if not ca[0]:
            np.testing.assert_allclose(ca[1], pa[1], rtol=0, atol=1e-12)
            assert ca[3]["pair"] == pa[3]["pair"] and ca[3]["reason"] == pa[3]["reason"]
            assert not checker.is_valid(ca[1]) or checker.min_distance(ca[1], include_self=True) <= 2e-4
        else:
            assert ca[3]["min_clearance"] == pytest.approx(pa[3]["min_clearance"], rel=1e-9, abs=1e-12)
    assert 5 <= sum(verdicts) <= len(verdicts) - 5  # both kinds
    path = np.array([x for a, b in segs[:8] for x in (a, b)])
    _same_check(c.validate_path(robot, path), p.validate_path(robot, path))


def test_crafted_grazing_segments_and_a_refusal(lib):
    """The thin-wall scene: a sweep toward the 1.5 mm sheet, stopped at fractions that straddle
    where certification stops being possible (down to contact), and the sweep through it (must be
    refused: the refused configuration touches the wall under coal). Both searches agree on each."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(SCENES / "panda_thin_wall.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    qa = robot.q_from_dict(dict(spec.start))
    qb = robot.q_from_dict(dict(spec.goal.values))
    c, p = _pair(checker)
    # the last fraction of the sweep that is certified (bisection on the compiled search)
    lo, hi = 0.0, 1.0
    assert c.segment_valid(qa, qa) and not c.segment_valid(qa, qb)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if c.segment_valid(qa, qa + mid * (qb - qa)) else (lo, mid)
    n_ok = n_bad = 0
    for f in (lo - 1e-3, lo - 1e-6, lo, hi, hi + 1e-6, hi + 1e-3, 0.5 * (hi + 1.0), 1.0):
        b = qa + f * (qb - qa)
        ca, pa = c._check(qa, b), p._check(qa, b)
        assert ca[0] == pa[0] and ca[2] == pa[2], f
        n_ok += ca[0]
        n_bad += not ca[0]
        if not ca[0]:
            np.testing.assert_allclose(ca[1], pa[1], rtol=0, atol=1e-12)
            assert not checker.is_valid(ca[1]) or checker.min_distance(ca[1]) <= c.touch_tolerance + 1e-5
    assert n_ok >= 3 and n_bad >= 3
    chk_c = c.validate_path(robot, np.array([qa, qb]))
    chk_p = p.validate_path(robot, np.array([qa, qb]))
    assert not chk_c.ok and "thin_wall" in chk_c.evidence
    _same_check(chk_c, chk_p)


def test_budget_refusals_agree(lib):
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(SCENES / "panda_thin_wall.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    qa = robot.q_from_dict(dict(spec.start))
    qc = qa.copy()
    qc[0] = -0.1  # free (certified with the default budget)
    for budget in (1, 3, 7):
        c = CertifiedValidator(checker, max_configs=budget, search="native")
        p = CertifiedValidator(checker, max_configs=budget, search="python")
        ca, pa = c._check(qa, qc), p._check(qa, qc)
        assert ca[0] == pa[0] and ca[2] == pa[2] and ca[3] == pa[3]
        if not ca[0]:
            np.testing.assert_allclose(ca[1], pa[1], rtol=0, atol=1e-12)
            assert "not certified within" in ca[3]["reason"]
    assert CertifiedValidator(checker, search="native").segment_valid(qa, qc)


def test_python_search_answers_without_the_library(monkeypatch):
    """MANIPPLAN_NATIVE=off: no compiled search (``search="native"`` says why); the default
    validator certifies with the Python search and pin's distances."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    monkeypatch.setenv("MANIPPLAN_NATIVE", "off")
    monkeypatch.setattr(native, "_STATE", {})
    spec = load_scene(SCENES / "panda_thin_wall.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    qa = robot.q_from_dict(dict(spec.start))
    qb = robot.q_from_dict(dict(spec.goal.values))
    with pytest.raises(native.NativeUnavailable, match="MANIPPLAN_NATIVE=off"):
        CertifiedValidator(checker, search="native")
    v = CertifiedValidator(checker)
    assert v.native_search is None and v.distances.native is None
    assert not v.segment_valid(qa, qb)
    qc = qa.copy()
    qc[0] = -0.1
    assert v.segment_valid(qa, qc)
    with pytest.raises(ValueError, match="search must be one of"):
        CertifiedValidator(checker, search="fast")


def test_piece_bounds_lie_between_hull_and_mesh_distances(lib, mbm_ur5_problem):
    """The compiled search's piece bound of a pair (its meshes' convex pieces, couple by couple) is
    a lower bound on coal's mesh distance and at least the hulls' distance, on the MBM UR5's
    meshes (its base and upper arm, forearm and wrist_2: always within a few cm of each other's
    hull) at random and near-start states; with a stop, a value at or below it ends the search."""
    prob = mbm_ur5_problem("bookshelf_small")
    v = CertifiedValidator(prob.checker)
    nat = v.distances.native
    assert nat is not None and nat.piece_meshes >= 10
    pairs = np.flatnonzero(~v.distances.hull_exact)
    rng = np.random.default_rng(8)
    Q = np.vstack([[prob.robot.random_q(rng) for _ in range(30)],
                   np.clip(prob.q_start + rng.normal(scale=0.3, size=(30, prob.robot.dof)),
                           prob.robot.lower, prob.robot.upper)])
    tighter = 0
    for q in Q:
        hull = nat.distances(q, pairs, hull=True)
        mesh = nat.distances(q, pairs)
        pb = nat.piece_bounds(q, pairs, np.full(len(pairs), -np.inf))
        has = np.isfinite(pb)
        assert has.any()
        # within GJK's tolerance (1e-6, relative), well inside the 1e-5 the search subtracts
        tol = 2e-6 * (1.0 + np.abs(mesh[has]))
        assert (pb[has] >= hull[has] - tol).all(), (hull[has] - pb[has]).max()
        assert (pb[has] <= mesh[has] + tol).all(), (pb[has] - mesh[has]).max()
        tighter += int((pb[has] > hull[has] + 1e-4).sum())
        # with a stop: the same bound where it is above the stop, else some value at or below it
        stop = np.full(len(pairs), 0.05)
        ps = nat.piece_bounds(q, pairs, stop)[has]
        above = pb[has] > 0.05
        np.testing.assert_array_equal(ps[above], pb[has][above])
        assert (ps[~above] <= 0.05).all()
    assert tighter > 20  # the pieces bound some pairs better than their hulls


def test_certificate_begun_on_the_library_thread_answers_as_the_call(lib):
    """``uncertified_pieces_begin`` (the spline certified on the library's thread while the caller
    goes on) gives what ``uncertified_pieces`` gives: the same refused pieces, the same
    configurations evaluated and exact queries, the spline remembered for ``validate_trajectory``;
    with the Python search it answers when read. Another call on the validator while a certificate
    runs waits for it (the model is not shared mid-search)."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene
    from manipplan.timing import retime

    spec = load_scene(SCENES / "panda_thin_wall.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    qa, qb = robot.q_from_dict(dict(spec.start)), robot.q_from_dict(dict(spec.goal.values))
    qc = qa.copy()
    qc[0] = -0.1

    def timed(path):  # noqa: ANN001, ANN202
        return retime(np.asarray(path, dtype=float), robot.velocity_limits, robot.acceleration_limits,
                      joint_names=robot.joint_names)

    through, free = timed([qa, qb]), timed([qa, qc, robot.home])
    for search in ("native", "python"):
        now, later = CertifiedValidator(checker, search=search), CertifiedValidator(checker, search=search)
        for traj in (through, free):
            want = now.uncertified_pieces(traj)
            finish = later.uncertified_pieces_begin(traj)
            t_end = time.perf_counter() + 10.0
            while not finish.ready() and time.perf_counter() < t_end:  # a poll: never waits
                time.sleep(1e-4)
            assert finish.ready()
            got = finish()
            np.testing.assert_array_equal(got, want)
            assert (later.n_queries, later.n_exact) == (now.n_queries, now.n_exact)
            n = later.n_queries
            assert later.validate_trajectory(traj).ok == (len(want) == 0) and later.n_queries == n  # remembered
        assert len(now.uncertified_pieces(through)) >= 1 and len(now.uncertified_pieces(free)) == 0
    v = CertifiedValidator(checker, search="native")
    finish = v.uncertified_pieces_begin(through)
    assert v.validate_path(robot, np.array([qa, qc])).ok  # waits for the certificate running
    assert len(finish()) >= 1
