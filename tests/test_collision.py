from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.errors import BackendNotFound, SceneError
from manipplan.robot import Robot
from manipplan.scene.model import AttachedObject, Obstacle, Pose, Scene, Shape


def _table_scene(**kw) -> Scene:
    return Scene(
        obstacles=(
            Obstacle("table", Shape("box", size=(1.2, 1.2, 0.05)), Pose((0.5, 0.0, -0.03))),
            Obstacle("post", Shape("cylinder", radius=0.05, length=0.6), Pose((0.45, 0.3, 0.3))),
            Obstacle("ball", Shape("sphere", radius=0.08), Pose((0.3, -0.4, 0.5))),
            Obstacle("bar", Shape("capsule", radius=0.03, length=0.4), Pose((0.6, 0.0, 0.7), (0.7071068, 0, 0, 0.7071068))),
        ),
        **kw,
    )


@pytest.mark.parametrize("robot_name", ["panda", "ur5", "kinova"])
def test_backends_agree_on_random_configurations(robot_name):
    robot = Robot.load(robot_name)
    scene = _table_scene()
    coal, fcl = make_checker(robot, scene, "coal"), make_checker(robot, scene, "fcl")
    rng = np.random.default_rng(0)
    Q = robot.random_q(rng, 400)
    a, b = coal.is_valid_batch(Q), fcl.is_valid_batch(Q)
    assert 0.05 < a.mean() < 0.98  # the sample exercises both outcomes
    assert np.array_equal(a, b), np.flatnonzero(a != b)


def test_named_evidence_and_depth(panda):
    scene = Scene(obstacles=(Obstacle("Shelf2", Shape("box", size=(0.2, 0.2, 0.2)), Pose((0.307, 0.0, 0.59))),))
    c = make_checker(panda, scene)
    q = panda.home  # the hand sits inside the box
    assert not c.is_valid(q)
    contacts = c.contacts(q)
    assert contacts and all(x.depth >= 0 for x in contacts)
    assert any("Shelf2" in (x.a, x.b) for x in contacts)
    text = c.explain(q)
    assert "obstacle 'Shelf2'" in text and "depth" in text and "mm" in text
    f = make_checker(panda, scene, "fcl")
    assert {frozenset((x.a, x.b)) for x in f.contacts(q)} == {frozenset((x.a, x.b)) for x in contacts}


def test_self_collision_detected_and_srdf_pairs_skipped(panda):
    c = make_checker(panda, Scene())
    pairs = {frozenset((c.bodies[i].owner, c.bodies[j].owner)) for i, j in c.self_pairs}
    assert frozenset(("panda_link0", "panda_link1")) not in pairs  # SRDF: Adjacent
    assert frozenset(("panda_link0", "panda_hand")) in pairs
    # fold the arm back onto its base: self-collision
    q = np.array([-1.97, 1.66, 0.09, -2.72, 0.72, 2.91, 0.65])
    assert not c.is_valid(q)
    assert "panda_link0 vs panda_link5" in c.explain(q)
    assert not make_checker(panda, Scene(), "fcl").is_valid(q)
    assert c.is_valid(panda.home)


def test_allowed_pairs_and_padding(panda):
    box = Obstacle("wall", Shape("box", size=(0.05, 1.0, 1.0)), Pose((0.45, 0.0, 0.5)))
    q = panda.home
    free = make_checker(panda, Scene(obstacles=(box,)))
    assert free.is_valid(q)
    clearance = free.min_distance(q)
    assert clearance > 0
    pad_small = make_checker(panda, Scene(obstacles=(box,), padding=0.5 * clearance))
    pad_big = make_checker(panda, Scene(obstacles=(box,), padding=1.5 * clearance))
    assert pad_small.is_valid(q) and not pad_big.is_valid(q)
    assert not make_checker(panda, Scene(obstacles=(box,), padding=1.5 * clearance), "fcl").is_valid(q)
    # the independent backend measures the same clearance
    assert make_checker(panda, Scene(obstacles=(box,)), "fcl").min_distance(q) == pytest.approx(clearance, abs=1e-4)
    # allow the colliding link with the wall: valid again
    inside = Obstacle("Shelf", Shape("box", size=(0.3, 0.3, 0.3)), Pose((0.307, 0.0, 0.59)))
    c = make_checker(panda, Scene(obstacles=(inside,)))
    links = {x.a if x.b == "Shelf" else x.b for x in c.contacts(q)}
    allowed = frozenset(frozenset((ln, "Shelf")) for ln in links)
    assert make_checker(panda, Scene(obstacles=(inside,), allowed_pairs=allowed)).is_valid(q)


def test_attached_object(panda):
    grasped = AttachedObject("mug", "panda_hand", Shape("cylinder", radius=0.04, length=0.1),
                             Pose((0.0, 0.0, 0.16)), touch_links=("panda_leftfinger", "panda_rightfinger"))
    scene = Scene(attached=(grasped,))
    c, f = make_checker(panda, scene), make_checker(panda, scene, "fcl")
    assert c.is_valid(panda.home) and f.is_valid(panda.home)
    # an obstacle where the mug is (but not the hand) makes the state invalid
    T = panda.fk(panda.home, "panda_hand")
    p = T[:3, :3] @ np.array([0, 0, 0.16]) + T[:3, 3]
    blocker = Obstacle("blocker", Shape("sphere", radius=0.03), Pose(tuple(p)))
    s2 = Scene(obstacles=(blocker,), attached=(grasped,))
    assert not make_checker(panda, s2).is_valid(panda.home)
    assert not make_checker(panda, s2, "fcl").is_valid(panda.home)
    assert "mug" in make_checker(panda, s2).explain(panda.home)
    assert make_checker(panda, Scene(obstacles=(blocker,))).is_valid(panda.home)
    with pytest.raises(SceneError, match="no link 'panda_hnd'.*panda_hand"):
        make_checker(panda, Scene(attached=(AttachedObject("x", "panda_hnd", Shape("sphere", radius=0.1)),)))


def test_mesh_obstacle(tmp_path, panda):
    import trimesh

    path = tmp_path / "block.stl"
    trimesh.creation.box(extents=(0.2, 0.2, 0.2)).export(path)
    mesh = Obstacle("block", Shape("mesh", mesh_path=str(path)), Pose((0.307, 0.0, 0.59)))
    assert not make_checker(panda, Scene(obstacles=(mesh,))).is_valid(panda.home)
    assert not make_checker(panda, Scene(obstacles=(mesh,)), "fcl").is_valid(panda.home)
    far = Obstacle("block", Shape("mesh", mesh_path=str(path)), Pose((0.0, 0.0, 2.0)))
    assert make_checker(panda, Scene(obstacles=(far,))).is_valid(panda.home)


def test_unknown_backend(panda):
    with pytest.raises(BackendNotFound, match="available: coal, coal-plain, fcl"):
        make_checker(panda, Scene(), "bullet")


def test_backends_agree_in_mbm_scenes(mbm_dir):
    """Small version of scripts/bench_backends.py: plain coal, fast coal and python-fcl agree."""
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    base = Robot.load("panda")
    for name in ("bookshelf_small", "box", "table_pick"):
        sc, rq = mbm_pairs(mbm_dir / "panda" / name)[1]
        prob = problem_from_moveit(load_moveit(sc, rq), base)
        Q = prob.robot.random_q(np.random.default_rng(1), 300)
        plain = make_checker(prob.robot, prob.scene, "coal", broadphase=False).is_valid_batch(Q)
        fast = make_checker(prob.robot, prob.scene, "coal").is_valid_batch(Q)
        fcl = make_checker(prob.robot, prob.scene, "fcl").is_valid_batch(Q)
        assert 0.02 < plain.mean() < 0.99
        assert np.array_equal(plain, fast), name
        assert np.array_equal(plain, fcl), name


def test_fast_checker_fk_matches_pinocchio():
    import pinocchio as pin

    from manipplan.collision import _kernels
    from manipplan.collision.broadphase import kinematic_arrays
    from manipplan.registry import available_robots

    for name in available_robots():
        r = Robot.load(name)
        arrays = kinematic_arrays(r)
        rng = np.random.default_rng(2)
        for _ in range(3):
            q = r.random_q(rng)
            oMi = _kernels.fk_all(q, *arrays)
            d = r.model.createData()
            pin.forwardKinematics(r.model, d, r.to_pin(q))
            err = max(np.abs(oMi[j] - d.oMi[j].homogeneous).max() for j in range(r.model.njoints))
            assert err < 1e-9, (name, err)


def test_fast_checker_spheres_cover_meshes(panda):
    """Every mesh vertex (and triangle centroid) lies inside a covering ball of its geometry."""
    from manipplan.collision.broadphase import FastCoalChecker, _coal_mesh

    f = FastCoalChecker(panda, Scene())
    m = f.model
    for g, go in enumerate(panda.collision_model.geometryObjects):
        mesh = _coal_mesh(go.geometry)
        if mesh is None:
            continue
        V, F = mesh
        jMg = go.placement.homogeneous
        pts = np.vstack([V, V[F].mean(axis=1)])
        pj = (jMg[:3, :3] @ pts.T).T + jMg[:3, 3]
        C, R = m.b_local[m.g_b0[g]:m.g_b1[g]], m.b_r[m.g_b0[g]:m.g_b1[g]]
        inside = (np.linalg.norm(pj[:, None, :] - C[None], axis=2) <= R[None] + 1e-12).any(axis=1)
        assert inside.all(), go.name


def test_every_registered_robot_has_a_free_home_and_no_always_colliding_pair():
    """MoveIt's setup assistant disables pairs that always collide; a config that misses one
    makes every problem invalid_start."""
    from collections import Counter

    from manipplan.registry import available_robots

    for name in available_robots():
        r = Robot.load(name)
        c = make_checker(r, Scene())
        assert c.is_valid(r.home), (name, c.explain(r.home))
        counts: Counter = Counter()
        Q = r.random_q(np.random.default_rng(0), 60)
        for q in Q:
            for ct in c.contacts(q):
                counts[(ct.a, ct.b)] += 1
        always = [k for k, v in counts.items() if v == len(Q)]
        assert not always, (name, always)


def test_fcl_sphere_mesh_second_opinion(panda):
    """python-fcl's sphere-vs-mesh hits are confirmed exactly (closest point on the triangles)."""
    f = make_checker(panda, Scene(obstacles=(Obstacle("ball", Shape("sphere", radius=0.05), Pose((0.307, 0, 0.59))),)), "fcl")
    f._place(panda.home)
    k_ball = len(f._objs) - 1
    link7 = next(i for i, b in enumerate(f.bodies) if b.name.startswith("panda_link7"))
    hand = next(i for i, b in enumerate(f.bodies) if b.name.startswith("panda_hand"))
    assert f._confirm(hand, k_ball)  # the ball sits in the hand
    far = make_checker(panda, Scene(obstacles=(Obstacle("ball", Shape("sphere", radius=0.05), Pose((1.5, 0, 0.5))),)), "fcl")
    far._place(panda.home)
    assert not far._confirm(link7, len(far._objs) - 1)
    assert not f.is_valid(panda.home) and far.is_valid(panda.home)


def test_distance_data_made_on_first_query_answers_deterministically(panda):
    # the distance queries' GeometryData are made at their first use: the same answers as
    # ever, with coal's cached GJK guess off (answers must not depend on earlier queries)
    import warnings

    import coal

    chk = make_checker(panda, _table_scene(), "coal")
    assert "_dist_world" not in chk.__dict__ and "_dist_all" not in chk.__dict__  # none made yet
    rng = np.random.default_rng(3)
    Q = rng.uniform(panda.lower, panda.upper, (40, panda.dof))
    first = [chk.min_distance(q) for q in Q[:5]]
    both = [chk.min_distance(q, include_self=True) for q in Q[:5]]
    for q in Q[5:]:  # other states in between
        chk.min_distance(q)
        chk.min_distance(q, include_self=True)
    assert [chk.min_distance(q) for q in Q[:5]] == first
    assert [chk.min_distance(q, include_self=True) for q in Q[:5]] == both
    assert all(b <= w + 1e-12 for b, w in zip(both, first, strict=True))  # more pairs: no farther
    d, a, b = chk.closest(Q[0])
    assert d == first[0] and len({a, b} & {"table", "post", "ball", "bar"}) == 1  # a world pair
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for gd in (chk._dist_world, chk._dist_all):
            for r in gd.distanceRequests:
                assert not r.enable_cached_gjk_guess and r.gjk_initial_guess == coal.GJKInitialGuess.DefaultGuess
    active = list(chk._dist_world.activeCollisionPairs)
    assert active == [w for _, _, w in chk._pair_info] and any(active) and not all(active)
