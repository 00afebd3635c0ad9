from __future__ import annotations

import numpy as np
import pytest

from manipplan.errors import RobotError
from manipplan.ik import IKOptions, solve_ik, solve_ik_many
from manipplan.registry import available_robots
from manipplan.robot import Robot


def _pose_err(robot, q, T):
    import pinocchio as pin

    Tq = robot.fk(q)
    return np.linalg.norm(Tq[:3, 3] - T[:3, 3]), np.linalg.norm(pin.log3(Tq[:3, :3].T @ T[:3, :3]))


@pytest.mark.parametrize("name", available_robots())
def test_ik_solves_random_reachable_poses(name):
    """Small version of scripts/bench_ik.py (1,000 per robot there)."""
    robot = Robot.load(name)
    rng = np.random.default_rng(11)
    n, ok = 40, 0
    for _ in range(n):
        T = robot.fk(robot.random_q(rng))
        res = solve_ik(robot, T, rng=rng, q_seed=robot.home)
        if res.success:
            pe, re = _pose_err(robot, res.q, T)
            assert pe <= 1e-4 + 1e-9 and re <= 1e-3 + 1e-9
            assert robot.within_limits(res.q)
            ok += 1
    assert ok >= n - 1


def test_ik_many_distinct_and_accept_filter(panda):
    rng = np.random.default_rng(0)
    T = panda.fk(panda.home)
    res = solve_ik_many(panda, T, count=5, rng=rng, min_distance=0.2)
    assert len(res.solutions) >= 3
    for i, a in enumerate(res.solutions):
        for b in res.solutions[i + 1:]:
            assert np.linalg.norm(a - b) >= 0.2
    only_pos_j1 = solve_ik_many(panda, T, count=3, rng=1, accept=lambda q: q[0] > 0.1)
    assert all(q[0] > 0.1 for q in only_pos_j1.solutions)


def test_ik_deterministic_with_seed(panda):
    T = panda.fk(np.array([0.3, -0.2, 0.1, -2.0, 0.2, 1.9, 0.4]))
    a = solve_ik(panda, T, rng=42)
    b = solve_ik(panda, T, rng=42)
    assert a.success and b.success and a.q is not None  # else None == None would pass
    np.testing.assert_allclose(panda.fk(a.q)[:3, 3], T[:3, 3], atol=1e-3)
    np.testing.assert_array_equal(a.q, b.q)


def test_unreachable_pose_reports_error(panda):
    T = np.eye(4)
    T[:3, 3] = [3.0, 0.0, 0.5]  # 3 m away: out of reach
    res = solve_ik(panda, T, rng=0, options=IKOptions(max_attempts=5))
    assert not res.success and res.q is None
    assert res.position_error > 1.0
    assert "failed" in res.describe()


def test_bad_target(panda):
    with pytest.raises(RobotError, match="4x4"):
        solve_ik(panda, np.zeros((3, 3)))
    with pytest.raises(RobotError, match="IKOptions.position_tolerance"):
        IKOptions(position_tolerance=-1)
