"""Held (non-group) joint values changed with Robot.set_fixed_joints after a checker was built:
the sphere-broadphase checker (compiled and numba paths) and the certified validator follow them,
with coal's full-model answer (pin.computeCollisions) as the reference."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipplan.collision import make_checker, native
from manipplan.robot import Robot
from manipplan.scene.model import Obstacle, Pose, Scene, Shape


def _reference(chk, q: np.ndarray) -> bool:  # noqa: ANN001
    """True iff free: pin.computeCollisions on the checker's own geometry model."""
    data = chk.robot.model.createData()
    gd = pin.GeometryData(chk.geom_model)
    for k, r in enumerate(chk.geom_data.collisionRequests):
        gd.collisionRequests[k].security_margin = r.security_margin
    return not pin.computeCollisions(chk.robot.model, data, chk.geom_model, gd, chk.robot.to_pin(q), True)


@pytest.fixture
def setup():
    robot = Robot.load("panda")  # its own instance: set_fixed_joints changes it
    q = robot.home.copy()
    T = robot.fk(q, "panda_hand_tcp")
    # a 1 cm cube between the fingers: free with the fingers open, hit when they close
    scene = Scene(obstacles=(Obstacle("pin", Shape("box", size=(0.01, 0.01, 0.01)), Pose.from_matrix(T)),))
    robot.set_fixed_joints({"panda_finger_joint1": 0.04})
    return robot, scene, q


def _states(robot, q, rng, n=60):  # noqa: ANN001
    Q = np.clip(q + rng.normal(scale=0.02, size=(n, robot.dof)), robot.lower, robot.upper)
    return np.vstack([q[None], Q])


@pytest.mark.parametrize("path", ["compiled", "numba"])
def test_checker_follows_held_joints_set_after_construction(setup, path, monkeypatch):
    robot, scene, q = setup
    if path == "numba":
        monkeypatch.setattr(native, "_STATE", {})
        monkeypatch.setenv("MANIPPLAN_NATIVE", "off")
    chk = make_checker(robot, scene, "coal")
    if path == "compiled" and chk.native is None:
        pytest.skip(f"compiled checker unavailable: {chk.native_reason}")
    assert (chk.native is None) == (path == "numba")
    plain = make_checker(robot, scene, "coal-plain")
    assert chk.is_valid(q) and plain.is_valid(q) and _reference(chk, q)
    rng = np.random.default_rng(3)
    Q = _states(robot, q, rng)
    for fingers in (0.0, 0.02, 0.04, 0.0):
        robot.set_fixed_joints({"panda_finger_joint1": fingers})
        want = np.array([_reference(chk, x) for x in Q])
        np.testing.assert_array_equal([plain.is_valid(x) for x in Q], want)
        np.testing.assert_array_equal([chk.is_valid(x) for x in Q], want)
        np.testing.assert_array_equal(chk.is_valid_batch(Q), want)
        a, b = q - 0.05, q + 0.05
        assert chk.segment_valid(a, b, 0.01) == plain.segment_valid(a, b, 0.01)
    assert not want[0]  # fingers closed on the cube: the home state collides
    assert (chk.native is None) == (path == "numba")  # the rebuilt checker keeps its path


def test_certified_validator_follows_held_joints(setup):
    from manipplan.collision.certified import CertifiedValidator

    robot, scene, q = setup
    v = CertifiedValidator(make_checker(robot, scene, "coal"))
    a, b = q.copy(), q.copy()
    b[0] += 0.05
    assert v.validate_path(robot, np.array([a, b])).ok
    robot.set_fixed_joints({"panda_finger_joint1": 0.0})
    assert not v.validate_path(robot, np.array([a, b])).ok
    assert np.min(v.exact_distances(q)) <= 0.0
