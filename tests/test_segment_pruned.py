"""The compiled pruned segment walk (``mpn_segment_pruned``, used by the sphere broadphase's
``segment_valid``): states proved free by a checked neighbour's clearance and motion bound are
skipped, so its verdict must be the full walk's (``mpn_segment``, every state at the resolution)
on every segment: free, colliding, grazing, with padding, attached objects and a prismatic joint;
and it must actually skip states far from everything."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.collision.broadphase import _segment_order

REPO = Path(__file__).resolve().parents[1]


def _compare(robot, scene, rng, n_seg: int, resolution: float = 0.01) -> tuple[int, int, int, int]:
    """(free, colliding, states checked by the pruned walk, states of the full walks)."""
    chk = make_checker(robot, scene, "coal")
    nat = chk.native
    assert nat is not None, chk.native_reason
    free = hit = pruned_states = full_states = 0
    for k in range(n_seg):
        a = robot.random_q(rng)
        scale = (0.05, 0.3, 1.0)[k % 3]  # short steps (a planner's), medium, long ones
        b = np.clip(a + rng.normal(scale=scale, size=robot.dof), robot.lower, robot.upper)
        d = np.ascontiguousarray(robot.distance(a, b), dtype=float)
        n = max(1, math.ceil(float(np.linalg.norm(d)) / resolution))
        order = _segment_order(n)
        j = nat.segment(a, d, float(n), order)
        ok, checked = nat.segment_free(a, d, n)
        assert ok == (j >= len(order)), (f"segment {k}: pruned walk says {'free' if ok else 'collision'}, "
                                         f"full walk {'free' if j >= len(order) else 'collision'}; "
                                         f"a={a.tolist()} b={b.tolist()}")
        if ok:  # the skipped states really are free (each checked on its own)
            Q = a + d * (np.arange(n + 1)[:, None] / n)
            assert nat.check_batch(Q).all()
            free += 1
            full_states += n + 1
            pruned_states += checked
        else:
            hit += 1
    return free, hit, pruned_states, full_states


@pytest.mark.parametrize("name", ["panda_bookshelf", "panda_narrow_passage", "panda_table", "ur5_table",
                                  "xarm7_shelf", "planar_3r_shelf"])
def test_pruned_walk_agrees_with_the_full_walk_on_bundled_scenes(lib, name):
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(REPO / "scenes" / f"{name}.yaml"))
    free, hit, pruned, full = _compare(prob.robot, prob.scene, np.random.default_rng(5), n_seg=150)
    assert free > 10 and hit > 10, (free, hit)
    assert pruned < full, (pruned, full)


def test_pruned_walk_with_padding_attached_objects_and_meshes(lib, panda):
    from manipplan.scene.model import AttachedObject, Obstacle, Pose, Scene, Shape

    T = panda.fk(panda.home)
    obs = tuple(Obstacle(f"b{i}", Shape("box", size=(0.3, 0.3, 0.3)), Pose(tuple(T[:3, 3] + off)))
                for i, off in enumerate(([0.3, 0.0, 0.0], [0.0, -0.35, 0.1], [0.0, 0.3, -0.35])))
    obs = (*obs, Obstacle("post", Shape("cylinder", radius=0.05, length=1.0), Pose((0.45, 0.3, 0.5))),
           Obstacle("ball", Shape("sphere", radius=0.08), Pose((-0.3, -0.3, 0.6))))
    att = (AttachedObject("tool", "panda_hand", Shape("cylinder", radius=0.03, length=0.2), Pose((0.0, 0.0, 0.15))),)
    for pad in (0.0, 0.03):
        free, hit, _, _ = _compare(panda, Scene(obstacles=obs, attached=att, padding=pad),
                                   np.random.default_rng(13), n_seg=120)
        assert free > 5 and hit > 5, (pad, free, hit)


def test_pruned_walk_on_a_robot_with_a_prismatic_joint(lib, tmp_path):
    """An arm on a prismatic torso (the torso's travel moves every link by |dq| exactly)."""
    from test_any_robot import torso_arm

    from manipplan.robot import Robot
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    r = Robot.load(torso_arm(tmp_path))
    assert "prismatic" in {j.kind for j in r.joints}
    scene = Scene(obstacles=(Obstacle("shelf", Shape("box", size=(0.2, 0.6, 0.03)), Pose((0.45, 0.0, 0.45))),
                             Obstacle("wall", Shape("box", size=(0.03, 0.8, 1.0)), Pose((-0.4, 0.0, 0.5)))))
    free, hit, _, _ = _compare(r, scene, np.random.default_rng(17), n_seg=200)
    assert free > 10 and hit > 10, (free, hit)


@pytest.mark.parametrize("which", ["panda", "ur5", "mbm_ur5", "torso_arm"])
def test_pruned_walk_self_collisions_only(lib, which, request, tmp_path):
    """No obstacles: every collision is the robot's own, and the walk's motion bounds for self
    pairs take the smaller of the two bodies' reaches from each joint's axis (the base and the
    upper arm about the shoulder's joints). The verdicts are the full walk's, the skipped states
    free; the MBM UR5 (a gripper and a force-torque sensor on its flange) and an arm on a
    prismatic torso included."""
    from test_any_robot import torso_arm

    from manipplan.robot import Robot
    from manipplan.scene.model import Scene

    if which == "mbm_ur5":
        urdf = request.getfixturevalue("mbm_dir") / "ur5" / "robot" / "ur5.urdf"
        if not urdf.exists():
            pytest.skip("the MBM UR5 robot is not here")
        robot = Robot.load(str(urdf))
    elif which == "torso_arm":
        robot = Robot.load(torso_arm(tmp_path))
    else:
        robot = Robot.load(which)
    free, hit, pruned, full = _compare(robot, Scene(), np.random.default_rng(23), n_seg=240)
    assert free > 10 and hit > 10, (free, hit)
    assert pruned < full, (pruned, full)


def test_pruned_walk_skips_states_in_free_space_and_finds_a_thin_obstacle(lib, panda):
    """Far from everything, a long segment is decided from a few states; a thin plate that only the
    middle states of a segment touch is still found."""
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    far = Scene(obstacles=(Obstacle("far", Shape("box", size=(0.1, 0.1, 0.1)), Pose((3.0, 3.0, 3.0))),))
    nat = make_checker(panda, far, "coal").native
    a = panda.home.copy()
    b = a.copy()
    b[0] += 1.0
    n = 100
    ok, checked = nat.segment_free(a, b - a, n)
    assert ok and checked < 20, checked
    # a plate the hand sweeps through only near the middle of joint 1's rotation
    p = panda.fk(a + 0.5 * (b - a))[:3, 3]
    plate = Scene(obstacles=(Obstacle("plate", Shape("box", size=(0.004, 0.06, 0.06)), Pose(tuple(p))),))
    nat = make_checker(panda, plate, "coal").native
    assert nat.check_batch(np.array([a, b])).all()
    order = _segment_order(n)
    assert nat.segment(a, b - a, float(n), order) < len(order)
    assert nat.segment_free(a, b - a, n)[0] is False


def test_start_valid_skips_only_the_start(lib, panda):
    """``start_valid`` (OMPL's motion validators assume a motion's start valid): the walk does not
    check t = 0, and checks every other state as before."""
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    tip = panda.fk(panda.home)[:3, 3]
    block = Obstacle("block", Shape("box", size=(0.1, 0.1, 0.1)), Pose(tuple(tip)))
    chk = make_checker(panda, Scene(obstacles=(block,)), "coal")
    nat = chk.native
    assert nat is not None, chk.native_reason
    away = panda.home.copy()
    away[0] = 1.5
    assert not chk.is_valid(panda.home) and chk.is_valid(away)  # the hand in the block; swung away
    # leaving the block passes through states in it: in collision either way
    assert not chk.segment_valid(panda.home, away, 0.03)
    assert not chk.segment_valid(panda.home, away, 0.03, start_valid=True)
    # from the last state in the block (at this resolution) on: only the start collides
    n = 400
    d = np.ascontiguousarray(panda.distance(panda.home, away), dtype=float)
    Q = panda.home + d * (np.arange(n + 1)[:, None] / n)
    free = nat.check_batch(Q)
    k = int(np.argmax(free))
    assert k > 0 and free[k:].all()
    a, m = Q[k - 1], n - k + 1  # the states a + (away - a) t / m are Q[k - 1:]
    assert not nat.segment_free(a, away - a, m)[0]
    assert nat.segment_free(a, away - a, m, start_valid=True)[0]


@pytest.mark.parametrize("name", ["panda", "kinova"])
def test_segment_between_is_the_walk_of_the_robots_own_direction(lib, name):
    """``segment_between`` (direction and step count computed in the library) walks the segment
    ``segment_free`` walks with ``Robot.distance`` (the short way round kinova's continuous joints)
    and ``max(1, ceil(|d| / resolution))`` steps: the same verdict and step count."""
    from manipplan.robot import Robot
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    robot = Robot.load(name)
    tip = robot.fk(robot.home)[:3, 3]
    scene = Scene(obstacles=(Obstacle("block", Shape("box", size=(0.2, 0.2, 0.2)), Pose(tuple(tip))),))
    nat = make_checker(robot, scene, "coal").native
    assert nat is not None
    rng = np.random.default_rng(4)
    verdicts = set()
    for k in range(200):
        a = robot.random_q(rng)
        b = a + rng.normal(scale=(0.05, 0.5, 3.0)[k % 3], size=robot.dof)  # continuous: past +-pi too
        d = np.ascontiguousarray(robot.distance(a, b), dtype=float)
        n = max(1, math.ceil(float(np.linalg.norm(d)) / 0.03))
        got = nat.segment_between(a, b, 0.03)
        assert nat.steps == n
        assert got[0] == nat.segment_free(a, d, n)[0]
        verdicts.add(got[0])
    assert verdicts == {True, False}
    if name == "kinova":
        assert robot.continuous.any()
