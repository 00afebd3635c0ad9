"""The compiled checker's convex-hull pre-test (with its separating planes), convex pieces,
collision witnesses and the pruned walk's pair culling.

A pair with a triangle mesh on either side first tests the meshes' convex hulls (with its margin
widened by 10 µm; in walks and batches first by the plane of the pair's previous GJK answer),
then, where those touch, a robot mesh against a primitive obstacle tries witness vertices inside
the obstacle, then the meshes' convex pieces decide (a piece whose sphere clears the other mesh's
piece spheres without GJK); only what is left goes to the meshes' BVH. A pruned segment walk
culls the cells and pairs its first state's clearances prove clear on the whole segment. None may change a verdict: the compiled answers are compared with the pre-test off, with coal's full-model check,
and with the full (unpruned) walk, on the UR5 + Robotiq gripper of MotionBenchMaker (40k-triangle
meshes) and on a concave mesh obstacle whose hull swallows the Panda's hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.collision.broadphase import _segment_order
from manipplan.collision.native.models import NativeModel


def _states(robot, rng, n: int, around: np.ndarray | None = None, scale: float = 0.15) -> np.ndarray:
    if around is None:
        Q = np.array([robot.random_q(rng) for _ in range(n // 2)])
    else:
        Q = np.clip(around + rng.normal(scale=scale, size=(n // 2, robot.dof)), robot.lower, robot.upper)
    W = np.clip(Q + rng.normal(scale=0.1, size=Q.shape), robot.lower, robot.upper)
    return np.ascontiguousarray(np.vstack([Q, W]))


def _compare(lib, robot, scene, Q: np.ndarray, rng, n_seg: int) -> tuple[NativeModel, int, int]:
    """Pre-test on and off agree with each other and with coal on Q and on n_seg segments between
    its rows; returns (the model with the pre-test, free states, colliding states)."""
    chk = make_checker(robot, scene, "coal")
    on = chk.native
    assert on is not None, chk.native_reason
    assert on.hull_pairs > 0  # the robot has meshes: their pairs have the pre-test
    off = NativeModel(lib, chk, hull_pretest=False)
    assert off.hull_pairs == 0
    plain = make_checker(robot, scene, "coal", broadphase=False)
    want = np.array([plain.is_valid(q) for q in Q])
    got_on = np.array([on.check(q) for q in Q])
    got_off = np.array([off.check(q) for q in Q])
    bad = np.flatnonzero(got_on != want)
    assert len(bad) == 0, f"{len(bad)} disagreements with coal, e.g. q={Q[bad[0]].tolist()} coal={want[bad[0]]}"
    np.testing.assert_array_equal(got_off, want)
    for k in range(n_seg):
        a, b = Q[k], Q[(k + 7) % len(Q)]
        b = a + (0.1, 0.4, 1.0)[k % 3] * (b - a)
        d = np.ascontiguousarray(robot.distance(a, b), dtype=float)
        n = max(1, math.ceil(float(np.linalg.norm(d)) / 0.02))
        order = _segment_order(n)
        full = off.segment(a, d, float(n), order) >= len(order)  # every state, no pre-test, no culling
        assert on.segment_free(a, d, n)[0] == full, f"segment {k}: a={a.tolist()} b={b.tolist()}"
        assert off.segment_free(a, d, n)[0] == full
    return on, int(want.sum()), int((~want).sum())


def test_hull_pretest_on_the_ur5_robotiq(lib, mbm_dir):
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    urdf = mbm_dir / "ur5" / "robot" / "ur5.urdf"
    if not urdf.exists():
        pytest.skip("the MBM UR5 robot is not here")
    base = Robot.load(str(urdf))
    rng = np.random.default_rng(5)
    cleared = free = hit = pieces = witnessed = 0
    for set_name in ("box", "bookshelf_small"):
        sc, rq = mbm_pairs(mbm_dir / "ur5" / set_name)[0]
        prob = problem_from_moveit(load_moveit(sc, rq), base, time_limit=1.0)
        Q = np.vstack([_states(prob.robot, rng, 200), _states(prob.robot, rng, 200, around=prob.q_start, scale=0.6)])
        on, f, h = _compare(lib, prob.robot, prob.scene, Q, rng, n_seg=30)
        assert on.piece_meshes >= 10 and on.witness_pairs > 50, (on.piece_meshes, on.witness_pairs)
        cleared, free, hit = cleared + on.hull_cleared(), free + f, hit + h
        pieces, witnessed = pieces + on.piece_cleared(), witnessed + on.witnessed()
    # the comparison means something: both verdicts occur, the hulls decided many pairs, the
    # meshes' convex pieces many where the hulls touched, and witness vertices some collisions
    assert free > 50 and hit > 50 and cleared > 200, (free, hit, cleared)
    assert pieces > 20 and witnessed > 20, (pieces, witnessed)
    assert on.plane_cleared() > 100, on.plane_cleared()  # and separating planes many hull tests


def test_pieces_and_witnesses_keep_coal_verdicts_at_contact(lib, mbm_ur5_problem):
    """States within ~1 mm either side of the first contact along segments from a free state to
    a colliding one (bisected under coal's full-model check), in the scenes as given and with the
    planner's padding: there the hulls touch and the meshes' convex pieces decide (a piece whose
    bounding sphere clears every piece sphere of the other mesh is skipped without GJK) or a
    witness vertex does (tried before the pieces; inside the obstacle, or within the padding less
    10 um of it); each compiled verdict must be coal's (the skip taking the other piece's sphere
    for its centre is caught here and by the test above; the witness's place in the order cannot
    change a verdict: a vertex inside and pieces apart are never both proven)."""
    rng = np.random.default_rng(11)
    boundary = []
    plains = {}  # id(scene) -> coal's full-model checker of that scene
    for set_name, padded in (("box", False), ("table_pick", False), ("box", True), ("table_pick", True)):
        prob = mbm_ur5_problem(set_name, 0)
        robot = prob.robot
        scene = prob.planner_checker.scene if padded else prob.scene  # the planner's: 5 mm padding
        assert (scene.padding > 0) == padded
        plain = plains[id(scene)] = make_checker(robot, scene, "coal", broadphase=False)
        Q = np.array([robot.random_q(rng) for _ in range(60)])
        ok = np.array([plain.is_valid(q) for q in Q])
        free, hit = Q[ok], Q[~ok]
        for k in range(min(12, len(free), len(hit))):
            a, b = free[k], hit[k]
            lo, hi = 0.0, 1.0  # a + lo (b - a) free, a + hi (b - a) in collision
            for _ in range(14):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if plain.is_valid(a + mid * (b - a)) else (lo, mid)
            d = np.linalg.norm(b - a)
            for t in (lo, hi, lo - 2e-3 / d, hi + 2e-3 / d, 0.5 * (lo + hi)):
                boundary.append((robot, scene, a + min(max(t, 0.0), 1.0) * (b - a)))
    free_n = hit_n = pieces = witnessed = 0
    by_scene: dict[int, tuple] = {}
    for robot, scene, q in boundary:
        if id(scene) not in by_scene:
            chk = make_checker(robot, scene, "coal")
            assert chk.native is not None, chk.native_reason
            by_scene[id(scene)] = (chk.native, plains[id(scene)])
        nat, plain = by_scene[id(scene)]
        want = plain.is_valid(q)
        assert nat.check(q) == want, f"q={q.tolist()}: coal says {'free' if want else 'in collision'}"
        free_n, hit_n = free_n + want, hit_n + (not want)
    for nat, _ in by_scene.values():
        pieces, witnessed = pieces + nat.piece_cleared(), witnessed + nat.witnessed()
    assert free_n > 30 and hit_n > 30, (free_n, hit_n)
    assert pieces > 10 and witnessed > 5, (pieces, witnessed)  # both decided pairs at contact


def _channel(center: np.ndarray):  # noqa: ANN202 - Obstacle
    """A U-shaped channel open upwards (two walls and a floor in one mesh) centred at ``center``:
    concave, its hull holds the open inside."""
    import trimesh

    from manipplan.scene.model import Obstacle, Pose, Shape

    parts = [trimesh.creation.box(extents=e, transform=trimesh.transformations.translation_matrix(t))
             for e, t in (((0.4, 0.05, 0.4), (0.0, -0.2, 0.0)), ((0.4, 0.05, 0.4), (0.0, 0.2, 0.0)),
                          ((0.4, 0.45, 0.05), (0.0, 0.0, -0.2)))]
    m = trimesh.util.concatenate(parts)
    shape = Shape("mesh", mesh_vertices=tuple(map(tuple, m.vertices.tolist())),
                  mesh_triangles=tuple(map(tuple, m.faces.tolist())))
    return Obstacle("channel", shape, Pose(tuple(center)))


def test_hull_pretest_falls_through_to_the_mesh_inside_a_concave_obstacle(lib, panda):
    """Around the home pose the hand sits inside the channel: the channel's hull overlaps it while
    the mesh does not, so only the meshes can say free; the verdicts must still be coal's."""
    import coal
    import pinocchio as pin

    from manipplan.scene.model import Scene

    tip = panda.fk(panda.home)[:3, 3]
    scene = Scene(obstacles=(_channel(tip + np.array([0.0, 0.0, -0.05])),))
    rng = np.random.default_rng(9)
    Q = _states(panda, rng, 400, around=panda.home, scale=0.25)
    on, free, hit = _compare(lib, panda, scene, Q, rng, n_seg=30)
    assert free > 20 and hit > 20, (free, hit)
    # states where the channel's hull touches a robot body that its mesh does not: the pre-test
    # could not decide those pairs, the meshes did
    plain = make_checker(panda, scene, "coal", broadphase=False)
    gm, gd = plain.geom_model, plain.geom_data
    k = next(i for i, go in enumerate(gm.geometryObjects) if go.name.startswith("channel"))
    mesh = gm.geometryObjects[k].geometry
    mesh.buildConvexHull(False, "Qt")
    hull = mesh.convex
    robot_geoms = [i for i, go in enumerate(gm.geometryObjects) if go.parentJoint != 0]
    through = 0
    for q in Q:
        pin.updateGeometryPlacements(panda.model, panda.data, gm, gd, panda.to_pin(q))
        Mk = gd.oMg[k]
        Tk = coal.Transform3s(Mk.rotation, Mk.translation)
        for i in robot_geoms:
            Mi = gd.oMg[i]
            Ti = coal.Transform3s(Mi.rotation, Mi.translation)
            g = gm.geometryObjects[i].geometry
            h = coal.collide(g, Ti, hull, Tk, coal.CollisionRequest(), coal.CollisionResult())
            m = coal.collide(g, Ti, mesh, Tk, coal.CollisionRequest(), coal.CollisionResult())
            through += bool(h and not m)
    assert through > 50, through


def test_pieces_of_a_concave_mesh_obstacle_keep_coal_verdicts(lib, panda):
    """A finely meshed channel (>= PIECE_MIN_TRIS triangles) around the hand: its hull swallows the
    hand, its pieces (walls, floor) do not, so the pieces decide pairs the hull could not; no
    witness for it (the kernel holds a mesh obstacle as a box around it); verdicts are coal's."""
    import trimesh

    from manipplan.collision.meshes import PIECE_MIN_TRIS
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    coarse = _channel(np.zeros(3)).shape
    m = trimesh.Trimesh(np.array(coarse.mesh_vertices), np.array(coarse.mesh_triangles))
    while len(m.faces) < PIECE_MIN_TRIS:
        m = m.subdivide()
    tip = panda.fk(panda.home)[:3, 3]
    shape = Shape("mesh", mesh_vertices=tuple(map(tuple, m.vertices.tolist())),
                  mesh_triangles=tuple(map(tuple, m.faces.tolist())))
    scene = Scene(obstacles=(Obstacle("channel", shape, Pose(tuple(tip + np.array([0.0, 0.0, -0.05])))),))
    rng = np.random.default_rng(11)
    Q = _states(panda, rng, 400, around=panda.home, scale=0.25)
    on, free, hit = _compare(lib, panda, scene, Q, rng, n_seg=30)
    assert free > 20 and hit > 20, (free, hit)
    assert on.witness_pairs == 0
    assert on.piece_meshes >= 1 and on.piece_cleared() > 20, (on.piece_meshes, on.piece_cleared())


def test_pieces_hold_every_triangle():
    """Soundness of the pieces: each triangle's three vertices are among one piece's points, and
    every point of a piece lies in that piece's hull (qhull's, as coal holds it)."""
    from scipy.spatial import ConvexHull

    from manipplan.collision.meshes import ConvexPieces, piece_points

    rng = np.random.default_rng(3)
    V = rng.normal(size=(400, 3)) * np.array([0.3, 0.05, 0.02])  # an elongated point soup
    F = np.array([rng.choice(len(V), 3, replace=False) for _ in range(600)])
    pts = piece_points(V, F)
    assert len(pts) == 8
    sets = [{tuple(p) for p in P} for P in pts]
    for t in F:
        tri = {tuple(V[i]) for i in t}
        assert any(tri <= s for s in sets)
    pieces = ConvexPieces(pts)
    for P, H, c, r in zip(pts, pieces.hull_points(), pieces.centres, pieces.radii, strict=True):
        eq = ConvexHull(H).equations
        assert (P @ eq[:, :3].T + eq[:, 3]).max() < 1e-9
        assert np.linalg.norm(P - c, axis=1).max() <= r


def test_library_hulls_rebuilt_from_their_triangles(lib):
    """The library's hulls (``mpn_hulls_new``): qhull's hull holds every point; rebuilt from the
    points and triangles it gave (what the cache stores), the same hull without qhull; points qhull
    cannot hull and triangles out of range are refused (ValueError), not built."""
    from scipy.spatial import ConvexHull

    from manipplan.collision.meshes import LibraryHulls

    rng = np.random.default_rng(5)
    clouds = [rng.normal(size=(n, 3)) * s for n, s in ((40, 0.1), (300, np.array([0.3, 0.05, 0.02])), (4, 1.0))]
    made = LibraryHulls(clouds)
    assert len(made.addrs) == 3 and len(set(made.addrs)) == 3 and all(made.addrs)
    for P, V, F in zip(clouds, made.points, made.triangles, strict=True):
        eq = ConvexHull(V).equations
        assert (P @ eq[:, :3].T + eq[:, 3]).max() < 1e-9  # every point in the hull
        assert len(V) <= len(P) and F.min() >= 0 and F.max() < len(V) and len(F) == 2 * len(V) - 4
        assert {tuple(v) for v in V} <= {tuple(p) for p in P}
    again = LibraryHulls(made.points, made.triangles)
    for a, b in zip(made.points + made.triangles, again.points + again.triangles, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError):
        LibraryHulls([np.c_[rng.normal(size=(20, 2)), np.zeros(20)]])  # flat
    with pytest.raises(ValueError):
        LibraryHulls([made.points[0]], [made.triangles[0] + len(made.points[0])])  # indices out of range


def test_pieces_from_the_cache_rebuild_the_same_checker(lib, tmp_path, monkeypatch):
    """A robot's pieces stored on disk with their triangles are rebuilt from them (no qhull); an
    entry of the old kind (hull points only) is hulled again and stored with triangles; either way
    the compiled checker's verdicts are coal's."""
    from manipplan.collision import meshes
    from manipplan.robot import Robot

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    built: list[bool] = []
    init = meshes.ConvexPieces.__init__

    def record(self, hull_points, triangles=None):  # noqa: ANN001, ANN202
        built.append(triangles is not None)
        init(self, hull_points, triangles)

    monkeypatch.setattr(meshes.ConvexPieces, "__init__", record)
    robot = Robot.load("panda")
    rng = np.random.default_rng(11)
    Q = _states(robot, rng, 300)
    plain = make_checker(robot, None, "coal", broadphase=False)
    want = np.array([plain.is_valid(q) for q in Q])
    for step in ("fresh", "from triangles", "old entries"):
        meshes._PIECES.clear()
        built.clear()
        if step == "old entries":
            from manipplan import _cache

            for f in (tmp_path / "pieces").glob("*.npz"):
                with np.load(f) as z:
                    P, n = z["P"], z["n"]
                _cache.save_arrays("pieces", f.stem, P=P, n=n)
        chk = make_checker(robot, None, "coal")
        assert chk.native is not None and chk.native.piece_meshes > 0
        assert built and all(built) == (step == "from triangles") and any(built) == (step == "from triangles")
        np.testing.assert_array_equal(chk.native.check_batch(Q), want)
    stored = list((tmp_path / "pieces").glob("*.npz"))
    assert stored and all("T" in np.load(f).files for f in stored)  # the old entries were stored again


def test_a_flat_mesh_obstacle_is_checked_without_hulls(lib, panda):
    """A mesh obstacle whose vertices are all in one plane (a plate of 450 triangles) has no convex
    hull: qhull, reached through coal, crashed the process on it (found in session 13). No hull and
    no pieces are asked of it now; the compiled checker's verdicts are coal's, near the plate too."""
    from manipplan.collision.meshes import LibraryHulls, spans_space
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    n = 16
    xs = np.linspace(-0.2, 0.2, n)
    V = np.array([(x, y, 0.0) for y in xs for x in xs])
    F = [t for j in range(n - 1) for i in range(n - 1) for a in (j * n + i,) for t in ((a, a + 1, a + n + 1), (a, a + n + 1, a + n))]
    bumpy = V + np.c_[np.zeros((len(V), 2)), np.random.default_rng(1).uniform(0.0, 1e-3, len(V))]
    assert not spans_space(V) and not spans_space(V @ np.diag([1.0, 0.0, 1.0])) and spans_space(bumpy)
    assert not spans_space(V + np.c_[np.zeros((len(V), 2)), 0.3 * V[:, 0] - 0.1 * V[:, 1]])  # tilted, still flat
    with pytest.raises(ValueError):
        LibraryHulls([V])
    plate = Shape("mesh", mesh_vertices=tuple(map(tuple, V.tolist())), mesh_triangles=tuple(map(tuple, F)))
    hand = panda.fk(panda.home, "panda_hand")[:3, 3]
    scene = Scene(obstacles=(Obstacle("plate", plate, Pose(tuple(hand + np.array([0.0, 0.0, -0.12])))),))
    chk = make_checker(panda, scene, "coal")
    assert chk.native is not None, chk.native_reason
    plain = make_checker(panda, scene, "coal", broadphase=False)
    rng = np.random.default_rng(2)
    Q = _states(panda, rng, 400, around=panda.home, scale=0.3)
    want = np.array([plain.is_valid(q) for q in Q])
    assert 0 < want.sum() < len(Q)  # some states reach through the plate
    np.testing.assert_array_equal(chk.native.check_batch(Q), want)


def test_a_big_mesh_hull_is_made_once_and_read_back(lib, panda, tmp_path, monkeypatch):
    """A mesh of at least HULL_CACHE_MIN_VERTICES vertices gets its hull from the library (qhull's,
    held by the mesh as coal's buildConvexHull would hold it), stored on disk and rebuilt from the
    entry in a new process without qhull: the same points; every vertex lies in the hull; another
    mesh object with those vertices gets the hull too; the compiled checker's verdicts with the
    mesh as an obstacle are coal's."""
    import trimesh
    from scipy.spatial import ConvexHull

    from manipplan.collision import meshes
    from manipplan.collision.coal_backend import coal_geometry
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    m = trimesh.creation.icosphere(subdivisions=5, radius=0.08)  # 10,242 vertices
    m.vertices[:, 0] *= 2.0
    assert len(m.vertices) >= meshes.HULL_CACHE_MIN_VERTICES
    shape = Shape("mesh", mesh_vertices=tuple(map(tuple, m.vertices.tolist())),
                  mesh_triangles=tuple(map(tuple, m.faces.tolist())))
    got = []
    for _ in range(2):  # made, then (a new process: nothing in memory) read from the cache
        meshes._HULLS.clear()
        g = coal_geometry(shape)
        assert g.convex is None
        hull = meshes.convex_hull(g)
        assert g.convex is not None and hull is not None
        got.append(np.asarray(g.convex.points(), dtype=float).reshape(-1, 3))
    assert len(list((tmp_path / "hulls").glob("*.npz"))) == 1
    np.testing.assert_array_equal(got[0], got[1])
    V = np.asarray(m.vertices, dtype=float)
    eq = ConvexHull(got[0]).equations
    assert (V @ eq[:, :3].T + eq[:, 3]).max() < 1e-9
    assert {tuple(p) for p in got[0]} <= {tuple(v) for v in V}
    other = coal_geometry(shape)  # the same vertices, another mesh object
    meshes.convex_hull(other)
    np.testing.assert_array_equal(np.asarray(other.convex.points(), dtype=float).reshape(-1, 3), got[0])
    hand = panda.fk(panda.home, "panda_hand")[:3, 3]
    scene = Scene(obstacles=(Obstacle("egg", shape, Pose(tuple(hand + np.array([0.0, 0.1, -0.1])))),))
    chk = make_checker(panda, scene, "coal")
    assert chk.native is not None and chk.native.hull_pairs > 0
    plain = make_checker(panda, scene, "coal", broadphase=False)
    Q = _states(panda, np.random.default_rng(4), 300, around=panda.home, scale=0.3)
    want = np.array([plain.is_valid(q) for q in Q])
    assert 0 < want.sum() < len(Q)
    np.testing.assert_array_equal(chk.native.check_batch(Q), want)


def test_pieces_of_a_scene_mesh_from_its_arrays_or_its_triangles():
    """A scene mesh's pieces from the (V, F) it was built from are the pieces of its own triangles;
    arrays that are not its vertices are not used."""
    import trimesh

    from manipplan.collision import meshes
    from manipplan.collision.coal_backend import coal_geometry
    from manipplan.scene.model import Shape

    m = trimesh.creation.icosphere(subdivisions=3)
    m.vertices[:, 0] *= 3.0
    shape = Shape("mesh", mesh_vertices=tuple(map(tuple, m.vertices.tolist())),
                  mesh_triangles=tuple(map(tuple, m.faces.tolist())))

    class Go:  # what convex_pieces reads of a pin.GeometryObject
        meshPath = ""
        meshScale = np.ones(3)

        def __init__(self) -> None:
            self.geometry = coal_geometry(shape)

    V, F = meshes.mesh_arrays(shape)
    got = []
    for arrays in (None, (V, F), (V + 1.0, F)):
        meshes._PIECES.clear()
        p = meshes.convex_pieces(Go(), arrays)
        assert p is not None and len(p.addrs) == 2 ** meshes.PIECE_DEPTH
        got.append(p.hull_points())
    for other in got[1:]:
        for a, b in zip(got[0], other, strict=True):
            np.testing.assert_array_equal(np.unique(a, axis=0), np.unique(b, axis=0))


def test_a_vertex_no_triangle_uses_is_no_witness(lib, panda):
    """A mesh's hull can hold a vertex no triangle uses: inside an obstacle, it must not make the
    compiled checker call the pair in collision where coal (the triangles) says free."""
    import trimesh

    from manipplan.scene.model import AttachedObject, Obstacle, Pose, Scene, Shape

    m = trimesh.creation.icosphere(subdivisions=1, radius=0.03)  # near the hand's tip
    stray = np.array([[0.0, 0.0, 0.045]])  # 1 cm inside the block (below), used by no triangle
    shape = Shape("mesh", mesh_vertices=tuple(map(tuple, np.vstack([m.vertices, stray]).tolist())),
                  mesh_triangles=tuple(map(tuple, m.faces.tolist())))
    att = AttachedObject("blob", "panda_hand", shape, Pose((0.0, 0.0, 0.1)), ("panda_leftfinger", "panda_rightfinger"))
    hand = panda.fk(panda.home, "panda_hand")
    # the block's near face 5 mm beyond the blob (its triangles reach 0.03 m from its centre; the
    # icosphere's faces come a little closer in), its orientation the hand's
    at = hand[:3, :3] @ np.array([0.0, 0.0, 0.1 + 0.035 + 0.04]) + hand[:3, 3]
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(hand[:3, :3]).as_quat()
    box = Obstacle("block", Shape("box", size=(0.08, 0.08, 0.08)), Pose(tuple(at), tuple(xyzw)))
    scene = Scene(obstacles=(box,), attached=(att,))
    chk = make_checker(panda, scene, "coal")
    plain = make_checker(panda, scene, "coal", broadphase=False)
    nat = chk.native
    assert nat is not None, chk.native_reason
    assert nat.witness_pairs >= 1  # the blob against the block has the witness test
    from manipplan.collision.meshes import convex_hull

    go = next(g for g in chk.geom_model.geometryObjects if g.name.startswith("blob"))
    hull = np.asarray(convex_hull(go.geometry).points())
    assert np.isclose(hull, stray).all(axis=1).any()  # its hull holds the stray vertex
    assert plain.is_valid(panda.home)  # the triangles are clear of the block
    assert nat.check(panda.home)
    assert nat.witnessed() == 0


def test_culling_ends_with_the_walk(lib, panda):
    """A walk far from an obstacle culls its pairs; the next single-state check must test them
    again (a state in the obstacle is in collision)."""
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    tip = panda.fk(panda.home)[:3, 3]
    box = Obstacle("block", Shape("box", size=(0.1, 0.1, 0.1)), Pose(tuple(tip)))
    chk = make_checker(panda, Scene(obstacles=(box,)), "coal")
    nat = chk.native
    assert nat is not None, chk.native_reason
    assert not nat.check(panda.home)  # the hand is in the block
    far = panda.home.copy()
    far[0] = 1.5  # swung round: 0.18 m from the block
    assert nat.check(far)
    d = np.zeros(panda.dof)
    d[1] = -0.05  # a short walk that stays far from the block
    free, checked = nat.segment_free(far, d, 10)
    assert free and checked >= 1
    assert not nat.check(panda.home)
    assert not nat.segment_free(far, panda.home - far, 200)[0]


def _plane_scene(robot):  # noqa: ANN001, ANN202 - Scene
    """One obstacle of each primitive kind (and a mesh) around the robot's home reach."""
    import trimesh

    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    p = robot.fk(robot.home)[:3, 3]
    m = trimesh.creation.icosphere(subdivisions=1, radius=0.08)
    mesh = Shape("mesh", mesh_vertices=tuple(map(tuple, m.vertices.tolist())),
                 mesh_triangles=tuple(map(tuple, m.faces.tolist())))
    return Scene(obstacles=(
        Obstacle("block", Shape("box", size=(0.2, 0.2, 0.2)), Pose(tuple(p + [0.25, 0.1, 0.0]))),
        Obstacle("ball", Shape("sphere", radius=0.12), Pose(tuple(p + [-0.1, 0.3, 0.05]))),
        Obstacle("pill", Shape("capsule", radius=0.05, length=0.4), Pose(tuple(p + [0.0, -0.3, 0.1]))),
        Obstacle("post", Shape("cylinder", radius=0.04, length=1.0), Pose((-0.35, 0.3, 0.5))),
        Obstacle("rock", mesh, Pose(tuple(p + [0.1, 0.0, 0.3])))))


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_separating_planes_keep_coal_verdicts_in_any_order(lib, name):
    """Random states checked in two orders, as batches (each plane then comes from an unrelated state), against
    a box, a sphere, a capsule, a cylinder and a mesh: coal's verdicts both times (a sphere's or
    a capsule's radius is not in coal's support function; the planes must count it)."""
    from manipplan.robot import Robot

    robot = Robot.load(name)
    scene = _plane_scene(robot)
    nat = make_checker(robot, scene, "coal").native
    assert nat is not None
    plain = make_checker(robot, scene, "coal", broadphase=False)
    rng = np.random.default_rng(11)
    Q = np.vstack([np.array([robot.random_q(rng) for _ in range(800)]),
                   np.clip(robot.home + rng.normal(scale=0.5, size=(800, robot.dof)), robot.lower, robot.upper)])
    want = np.array([plain.is_valid(q) for q in Q])
    assert 0.1 < want.mean() < 0.9, want.mean()
    p0 = nat.plane_cleared()
    for order in (np.arange(len(Q)), np.r_[1:len(Q):2, 0:len(Q):2]):
        got = np.empty(len(Q), dtype=bool)
        got[order] = nat.check_batch(Q[order])  # a batch's states use the planes (a single state's do not)
        bad = np.flatnonzero(got != want)
        assert len(bad) == 0, f"{len(bad)} verdicts differ from coal, e.g. q={Q[bad[0]].tolist()} coal={want[bad[0]]}"
    assert nat.plane_cleared() - p0 > 50, nat.plane_cleared() - p0


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_separating_planes_keep_coal_verdicts_up_to_contact(lib, name):
    """The hull test first tries the plane of the pair's previous GJK answer (one support query):
    fine sweeps of one joint (2 mrad steps, checked in order as a batch, so the planes carry from
    state to state) into self contact and into obstacles of every primitive kind and a mesh, each state's
    verdict coal's own, and the planes deciding many of the hull tests."""
    from manipplan.robot import Robot

    robot = Robot.load(name)
    scene = _plane_scene(robot)
    chk = make_checker(robot, scene, "coal")
    nat = chk.native
    assert nat is not None, chk.native_reason
    plain = make_checker(robot, scene, "coal", broadphase=False)
    rng = np.random.default_rng(3)
    changes = states = 0
    p0 = nat.plane_cleared()
    for _ in range(12):
        q = robot.random_q(rng)
        j = int(rng.integers(robot.dof))
        lo, hi = max(robot.lower[j], -3.0), min(robot.upper[j], 3.0)
        Q = np.repeat(q[None], int((hi - lo) / 0.002) + 1, axis=0)
        Q[:, j] = np.linspace(lo, hi, len(Q))
        got = nat.check_batch(Q)  # in order: each state's planes come from the one before
        want = np.array([plain.is_valid(x) for x in Q])
        assert [nat.check(x) for x in Q[::25]] == want[::25].tolist()  # on its own: no planes
        bad = np.flatnonzero(got != want)
        assert len(bad) == 0, f"joint {j} sweep: {len(bad)} verdicts differ from coal, e.g. q={Q[bad[0]].tolist()}"
        changes += int(np.count_nonzero(got[1:] != got[:-1]))
        states += len(Q)
    assert changes >= 6, changes  # the sweeps cross into and out of contact
    assert nat.plane_cleared() - p0 > 1000, (nat.plane_cleared() - p0, states)
