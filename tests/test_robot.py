from __future__ import annotations

import numpy as np
import pytest

from manipplan.errors import RobotError
from manipplan.registry import available_robots
from manipplan.robot import Robot

REGISTERED = available_robots()


def test_registry_has_the_required_robots():
    for name in ["panda", "ur3", "ur5", "ur10", "kinova", "xarm7", "z1", "talos_arm"]:
        assert name in REGISTERED


def test_panda_fk_and_manipulability_known_pose(panda):
    q = np.array([0, -0.785, 0, -2.356, 0, 1.571, 0.785])
    T = panda.fk(q, "panda_hand")
    assert T.shape == (4, 4)
    np.testing.assert_allclose(T[:3, 3], [0.307, 0.0, 0.590], atol=1e-3)
    assert panda.manipulability(q, "panda_hand") == pytest.approx(0.080, abs=1e-3)
    # SE3 form agrees with the matrix form
    np.testing.assert_allclose(panda.fk_se3(q).homogeneous, T)


@pytest.mark.parametrize("name", REGISTERED)
def test_every_robot_loads_offline_with_geometry(name):
    r = Robot.load(name)
    assert r.dof >= 2
    assert len(r.collision_model.geometryObjects) > 0
    for go in r.collision_model.geometryObjects:
        if go.meshPath and go.meshPath.endswith((".stl", ".STL", ".dae", ".obj")):
            from pathlib import Path

            assert Path(go.meshPath).is_file(), go.meshPath
    assert np.all(r.velocity_limits > 0) and np.all(r.acceleration_limits > 0)
    assert np.all(r.effort_limits > 0)
    assert r.within_limits(r.home), r.limit_violations(r.home)


@pytest.mark.parametrize("name", REGISTERED)
def test_jacobian_matches_finite_differences(name):
    r = Robot.load(name)
    rng = np.random.default_rng(7)
    import pinocchio as pin

    for _ in range(3):
        q = r.random_q(rng)
        J = r.jacobian(q)
        h = 1e-6
        Jfd = np.zeros_like(J)
        for i in range(r.dof):
            dq = np.zeros(r.dof)
            dq[i] = h
            T1 = r.fk_se3(q + dq)
            Tm = r.fk_se3(q - dq)
            Jfd[:3, i] = (T1.translation - Tm.translation) / (2 * h)
            Jfd[3:, i] = pin.log3(T1.rotation @ Tm.rotation.T) / (2 * h)
        assert np.abs(J - Jfd).max() < 1e-6, (name, np.abs(J - Jfd).max())


def test_manipulability_measures(panda):
    q = panda.home
    J = panda.jacobian(q)
    s = np.linalg.svd(J, compute_uv=False)
    assert panda.manipulability(q) == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)
    assert panda.min_singular_value(q) == pytest.approx(s[-1])
    assert panda.condition_number(q) == pytest.approx(s[0] / s[-1])


def test_groups_limits_states_and_pairs(panda):
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    # example-robot-data's finger joint 2 mimics joint 1 (URDF <mimic>): it follows, it is not held
    assert panda.fixed_joint_names == ["panda_finger_joint1"]
    assert panda.mimic == {"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)}
    assert panda.fixed_values["panda_finger_joint1"] == pytest.approx(0.04)
    m = panda.model
    qp = panda.to_pin(panda.home)
    assert qp[m.joints[m.getJointId("panda_finger_joint2")].idx_q] == pytest.approx(0.04)
    assert panda.lower[3] == pytest.approx(-3.0718) and panda.upper[5] == pytest.approx(3.7525)
    assert panda.velocity_limits[0] == pytest.approx(2.175) and panda.effort_limits[6] == pytest.approx(12.0)
    assert panda.acceleration_limits[1] == pytest.approx(7.5)  # from the robot config
    assert "default" in panda.named_states and "ready" in panda.named_states  # SRDF + config
    assert frozenset(("panda_link0", "panda_link1")) in panda.disabled_pairs
    assert not panda.continuous.any()


def test_continuous_joints_flagged_and_wrapped():
    k = Robot.load("kinova")
    assert k.continuous.tolist() == [True, False, False, True, False, True]
    q = k.home.copy()
    q[0] = 0.3
    q2 = q.copy()
    q2[0] = 0.3 + 2 * np.pi
    np.testing.assert_allclose(k.fk(q), k.fk(q2), atol=1e-9)
    assert k.wrap(q2)[0] == pytest.approx(0.3)
    assert k.distance(np.r_[3.0, q[1:]], np.r_[-3.0, q[1:]])[0] == pytest.approx(2 * np.pi - 6.0)


def test_group_from_chain_and_explicit_joints():
    ur = Robot.load("ur5")
    assert ur.joint_names[0] == "shoulder_pan_joint" and ur.dof == 6
    r = Robot.load("panda", group=None, joints=["panda_joint1", "panda_joint2"], tip="panda_link3")
    assert r.dof == 2 and "panda_joint3" in r.fixed_joint_names


def test_any_urdf_path_loads_without_registry():
    from manipplan.robot import example_robot_data_share

    urdf = example_robot_data_share() / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
    r = Robot.load(str(urdf))
    assert r.dof == 6


def test_bad_inputs_give_clear_errors(tmp_path, panda):
    with pytest.raises(RobotError, match="unknown robot 'pandaa'.*Did you mean 'panda'"):
        Robot.load("pandaa")
    with pytest.raises(RobotError, match="file not found"):
        Robot.load(str(tmp_path / "missing.urdf"))
    with pytest.raises(RobotError, match="no frame 'panda_hnd'.*panda_hand"):
        panda.fk(panda.home, "panda_hnd")
    with pytest.raises(RobotError, match="unknown joint 'panda_joint9'"):
        panda.q_from_dict({"panda_joint9": 0.0})
    with pytest.raises(RobotError, match="expected 7 joint values"):
        panda.fk(np.zeros(6))
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nurdf: foo.urdf\ngroupp: arm\n")
    with pytest.raises(RobotError, match=r"groupp: unknown key \(did you mean 'group'\?\)"):
        Robot.load(str(bad))
    bad.write_text("- just\n- a list\n")
    with pytest.raises(RobotError, match="expected a mapping"):
        Robot.load(str(bad))
    bad.write_text("name: x\nurdf: foo.urdf\n")
    with pytest.raises(RobotError, match="URDF of robot 'x'.*file not found"):
        Robot.load(str(bad))
    with pytest.raises(RobotError, match="not a movable joint"):
        Robot.load("panda", joints=["panda_joint1", "nope"])


def test_srdf_naming_unknown_link(tmp_path):
    from manipplan.robot import example_robot_data_share

    srdf = tmp_path / "x.srdf"
    srdf.write_text('<robot name="p"><group name="arm"><joint name="panda_joint1"/></group>'
                    '<disable_collisions link1="panda_link0" link2="ghost_link"/></robot>')
    urdf = example_robot_data_share() / "example-robot-data/robots/panda_description/urdf/panda.urdf"
    with pytest.raises(RobotError, match="ghost_link"):
        Robot.load(str(urdf), srdf=str(srdf), group="arm")


def test_inverse_dynamics_gravity(panda):
    tau = panda.inverse_dynamics(panda.home, np.zeros(7), np.zeros(7))
    assert tau.shape == (7,)
    assert abs(tau[1]) > 1.0  # shoulder holds the arm against gravity


def test_srdf_groups_and_choosing_another_group():
    r = Robot.load("panda")
    assert r.groups == ["arm", "arm_and_hand", "hand"]
    both = Robot.load("panda", group="arm_and_hand")
    assert both.dof == 8 and "panda_finger_joint1" in both.joint_names
    assert both.within_limits(both.home)


def test_registry_prefers_the_packaged_robot_folder(tmp_path, monkeypatch):
    """A wheel carries the robots as manipplan/_robots (setup.py copies robots/ there); a source
    checkout has none and reads the repository's robots/."""
    from pathlib import Path

    import manipplan.registry as reg

    repo_robots = Path(reg.__file__).resolve().parent.parent / "robots"
    assert reg.BUNDLED_ROBOTS == repo_robots and (repo_robots / "panda.yaml").is_file()
    fake = tmp_path / "manipplan"
    (fake / "_robots").mkdir(parents=True)
    monkeypatch.setattr(reg, "__file__", str(fake / "registry.py"))
    assert reg._bundled_robots() == (fake / "_robots").resolve()
