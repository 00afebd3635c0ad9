"""Self pairs proven never in collision (``collision/pair_proofs.py``): a pair one revolute joint
apart is proven only when its hulls stay apart over the whole joint range, and the checker that
leaves the proven pairs out answers as coal's full-model check."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipplan.collision import make_checker
from manipplan.collision.pair_proofs import _one_joint_between, proven_apart


def _sweeper(tmp_path, reach: float):  # noqa: ANN202 - Path
    """A post on the base and, one yaw joint up, a boom (on a fixed child link) reaching ``reach``
    along x at the post's height: it hits the post at some yaw when ``reach`` passes 0.3 m."""
    from test_any_robot import _joint, _link, _write

    parts = [
        _link("base_link", size=(0.2, 0.2, 0.1), z=0.05),
        _link("post", size=(0.05, 0.05, 0.3), z=0.15),
        _joint("post_joint", "fixed", "base_link", "post", xyz="0.3 0.3 0.1"),
        _link("hub", size=(0.05, 0.05, 0.05), z=0.0),
        _joint("yaw", "revolute", "base_link", "hub", xyz="0 0 0.3", axis="0 0 1", lo=-3.0, hi=3.0),
        f'<link name="boom"><collision><origin xyz="{reach / 2} 0 0"/><geometry><box size="{reach} 0.04 0.04"/>'
        '</geometry></collision></link>',
        _joint("boom_joint", "fixed", "hub", "boom", xyz="0 0 0"),
        _link("l2", size=(0.03, 0.03, 0.1), z=0.05),
        _joint("pitch", "revolute", "hub", "l2", xyz="0 0 0.05", axis="0 1 0", lo=-1.0, hi=1.0),
    ]
    srdf = '<group name="arm"><joint name="yaw"/><joint name="pitch"/></group>'
    return _write(tmp_path, f"sweeper{int(1000 * reach)}", parts, srdf)


@pytest.mark.parametrize(("reach", "provable"), [(0.25, True), (0.6, False)])
def test_a_pair_is_proven_only_when_it_never_collides(tmp_path, reach, provable):
    from manipplan.robot import Robot

    robot = Robot.load(_sweeper(tmp_path, reach))
    plain = make_checker(robot, None, "coal", broadphase=False)
    names = [b.name for b in plain.bodies]
    i, j = next((i, j) for i, j in plain.self_pairs if {names[i], names[j]} == {"post_0", "boom_0"})
    assert _one_joint_between(plain, i, j) is not None
    # coal at 3000 yaw values: does the boom ever touch the post?
    gm, gd = plain.geom_model, plain.geom_data
    pid = gm.findCollisionPair(pin.CollisionPair(min(i, j), max(i, j)))
    q = robot.home.copy()
    k = list(robot.joint_names).index("yaw")
    hits = 0
    for x in np.linspace(robot.lower[k], robot.upper[k], 3000):
        q[k] = x
        pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, robot.to_pin(q))
        hits += pin.computeCollision(gm, gd, pid)
    assert (hits == 0) == provable
    assert proven_apart(plain, i, j) == provable
    # the broadphase leaves a proven pair out, and answers as coal does either way
    fast = make_checker(robot, None, "coal")
    from manipplan.collision.sphere_model import build_sphere_model

    fgm = fast.geom_model
    fi, fj = (fgm.getGeometryId(n) for n in ("post_0", "boom_0"))
    kept = build_sphere_model(fast)[1].self_pin
    assert (fgm.findCollisionPair(pin.CollisionPair(min(fi, fj), max(fi, fj))) in kept) != provable
    rng = np.random.default_rng(2)
    Q = np.array([robot.random_q(rng) for _ in range(300)])
    np.testing.assert_array_equal(fast.is_valid_batch(Q), [plain.is_valid(x) for x in Q])
