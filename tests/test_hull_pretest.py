"""The compiled checker's convex-hull pre-test and the pruned walk's pair culling.

A pair with a triangle mesh on either side first tests the meshes' convex hulls (with its margin
widened by 10 µm); only touching hulls go to the meshes' BVH. A pruned segment walk culls the
cells and pairs its first state's clearances prove clear on the whole segment. Neither may change
a verdict: the compiled answers are compared with the pre-test off, with coal's full-model check,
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
    cleared = free = hit = 0
    for set_name in ("box", "bookshelf_small"):
        sc, rq = mbm_pairs(mbm_dir / "ur5" / set_name)[0]
        prob = problem_from_moveit(load_moveit(sc, rq), base, time_limit=1.0)
        Q = np.vstack([_states(prob.robot, rng, 200), _states(prob.robot, rng, 200, around=prob.q_start, scale=0.6)])
        on, f, h = _compare(lib, prob.robot, prob.scene, Q, rng, n_seg=30)
        cleared, free, hit = cleared + on.hull_cleared(), free + f, hit + h
    # the comparison means something: both verdicts occur, and the hulls decided many pairs
    assert free > 50 and hit > 50 and cleared > 200, (free, hit, cleared)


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
