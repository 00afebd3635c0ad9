"""Tests of manipplan.singularity on an analytic planar 3R arm and on the UR5 (Pinocchio)."""

from __future__ import annotations

import importlib.metadata

import numpy as np
import pytest

from manipplan.singularity import (
    ArmStructure,
    SingularityError,
    SingularityOptions,
    SingularityPolicy,
    SingularityStatus,
    classify_null_direction,
    filter_trajectory,
    manipulability_profile,
)
from manipplan.timing import retime

L1, L2, L3 = 0.5, 0.4, 0.2  # [m] link lengths of the planar arm
PLANAR = ArmStructure(shoulder=(0,), elbow=1, wrist=(2,))
PLANAR_ROWS = (0, 1, 5)  # x, y, yaw: the task space of a planar arm
NAMES = ["j1", "j2", "j3"]


def planar_jacobian(q: np.ndarray) -> np.ndarray:
    """World-aligned (6, 3) Jacobian of a planar 3R arm moving in the xy plane."""
    c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
    s1, s12, s123 = np.sin(q[0]), np.sin(q[0] + q[1]), np.sin(q.sum())
    J = np.zeros((6, 3))
    J[0] = [-L1 * s1 - L2 * s12 - L3 * s123, -L2 * s12 - L3 * s123, -L3 * s123]
    J[1] = [L1 * c1 + L2 * c12 + L3 * c123, L2 * c12 + L3 * c123, L3 * c123]
    J[5] = [1.0, 1.0, 1.0]
    return J


def through_stretched():
    """A timed trajectory whose elbow (j2) passes through 0: the arm is fully stretched."""
    path = np.array([[0.3, 0.9, 0.5], [0.5, 0.2, 0.1], [0.6, -0.8, -0.2]])
    return retime(path, np.full(3, 1.5), np.full(3, 6.0), joint_names=NAMES)


def opts(policy=SingularityPolicy.WARN, **kw):
    return SingularityOptions(
        policy=policy, structure=PLANAR, task_rows=PLANAR_ROWS, min_manipulability=0.02, **kw
    )


def test_profile_matches_the_analytic_manipulability():
    traj = through_stretched()
    prof = manipulability_profile(traj, planar_jacobian, rate_hz=200.0, task_rows=PLANAR_ROWS)
    assert len(prof) == len(traj.sample_uniform(200.0)[0])
    # for the (x, y, yaw) task, det J = l1 l2 sin(q2)
    np.testing.assert_allclose(
        prof.manipulability, L1 * L2 * np.abs(np.sin(prof.q[:, 1])), atol=1e-12
    )
    assert np.all(prof.sigma_min <= prof.sigma_max)
    np.testing.assert_allclose(np.linalg.norm(prof.null_direction, axis=1), 1.0)


def test_elbow_singularity_is_found_with_the_right_joint():
    traj = through_stretched()
    res = filter_trajectory(traj, planar_jacobian, options=opts(), rate_hz=1000.0)
    rep = res.report
    assert res.status is SingularityStatus.WARNED and res.ok
    # the minimum is where j2 crosses 0 (1 kHz samples: within one sample's motion)
    assert abs(rep.q_at_min[1]) < 2e-3
    assert rep.min_manipulability < L1 * L2 * 2e-3
    assert rep.min_time == pytest.approx(traj.sample_uniform(1000.0)[0][rep.min_index])
    assert rep.kind == "elbow"
    assert rep.implicated_joints[0] == "j2"
    assert rep.joint_shares["j2"] == max(rep.joint_shares.values())
    assert rep.score < 0.01
    assert "elbow" in res.message and "j2" in res.message


def test_null_direction_at_the_stretched_pose():
    q = np.array([[0.4, 0.0, 0.7]])  # exactly singular
    prof = manipulability_profile(q, planar_jacobian, joint_names=NAMES, task_rows=PLANAR_ROWS)
    expected = np.array([L2, -(L1 + L2), L1])
    expected /= np.linalg.norm(expected)
    v = prof.null_direction[0]
    np.testing.assert_allclose(abs(v @ expected), 1.0, atol=1e-9)
    assert prof.manipulability[0] < 1e-12 and prof.t is None
    assert classify_null_direction(v, PLANAR) == "elbow"


def test_policies_decide_the_status():
    traj = through_stretched()
    reject = filter_trajectory(traj, planar_jacobian, options=opts(SingularityPolicy.REJECT))
    assert reject.status is SingularityStatus.REJECTED and not reject.ok and not reject.replan
    replan = filter_trajectory(traj, planar_jacobian, options=opts(SingularityPolicy.REPLAN))
    assert replan.status is SingularityStatus.REJECTED and replan.replan
    assert "replan" in replan.message
    # a sigma_min threshold alone also triggers
    sig = SingularityOptions(
        policy=SingularityPolicy.REJECT,
        structure=PLANAR,
        task_rows=PLANAR_ROWS,
        min_manipulability=0.0,
        min_sigma=0.01,
    )
    assert (
        filter_trajectory(traj, planar_jacobian, options=sig).status is SingularityStatus.REJECTED
    )


def test_a_well_conditioned_trajectory_is_ok():
    path = np.array([[0.3, 1.2, 0.5], [0.8, 1.5, -0.3]])
    traj = retime(path, np.full(3, 1.5), np.full(3, 6.0), joint_names=NAMES)
    res = filter_trajectory(traj, planar_jacobian, options=opts(SingularityPolicy.REJECT))
    assert res.status is SingularityStatus.OK
    assert res.report.kind == "none" and not res.report.below_threshold
    assert res.report.min_manipulability > 0.15
    assert 0.0 < res.report.score <= 1.0


def test_bad_input_raises():
    with pytest.raises(SingularityError):
        SingularityOptions(policy="reject")  # type: ignore[arg-type]
    with pytest.raises(SingularityError):
        SingularityOptions(joint_share=0.0)
    with pytest.raises(SingularityError, match="shape"):
        manipulability_profile(np.zeros((3, 3)), lambda q: np.zeros((6, 2)))
    with pytest.raises(SingularityError, match="NaN"):
        manipulability_profile(np.full((2, 3), np.nan), planar_jacobian)
    with pytest.raises(SingularityError, match="task_rows"):
        manipulability_profile(np.zeros((2, 3)), planar_jacobian, task_rows=(0, 9))


@pytest.fixture(scope="module")
def ur5():
    pin = pytest.importorskip("pinocchio")
    files = importlib.metadata.files("example-robot-data") or []
    urdf = next(f for f in files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
    model = pin.buildModelFromUrdf(str(urdf.locate()))
    data = model.createData()
    tool = model.getFrameId("tool0")

    def jacobian(q):
        return pin.computeFrameJacobian(model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)

    return jacobian, [model.names[i] for i in range(1, model.njoints)]


def test_ur5_wrist_singularity(ur5):
    jacobian, joint_names = ur5
    # wrist_2 (q5) sweeps through 0: the wrist_1 and wrist_3 axes become parallel
    q = np.tile([0.3, -1.2, 1.4, -0.8, 0.0, 0.6], (41, 1))
    q[:, 4] = np.linspace(-0.4, 0.4, 41)
    res = filter_trajectory(
        q,
        jacobian,
        joint_names=joint_names,
        options=SingularityOptions(policy=SingularityPolicy.REJECT, min_sigma=0.02),
    )
    rep = res.report
    assert res.status is SingularityStatus.REJECTED
    assert rep.min_index == 20 and rep.min_time is None
    assert rep.kind == "wrist"
    assert set(rep.implicated_joints) >= {"wrist_1_joint", "wrist_3_joint"}
    assert rep.joint_shares["shoulder_pan_joint"] < 0.05


def test_ur5_elbow_singularity(ur5):
    jacobian, joint_names = ur5
    q = np.tile([0.3, -1.2, 0.0, -0.8, 1.0, 0.6], (21, 1))
    q[:, 2] = np.linspace(-0.3, 0.3, 21)
    rep = filter_trajectory(
        q, jacobian, joint_names=joint_names, options=SingularityOptions(min_sigma=0.02)
    ).report
    assert rep.kind == "elbow" and rep.implicated_joints[0] == "elbow_joint"
    assert rep.min_index == 10


def test_batched_jacobians_are_the_robots(panda):
    """robot_jacobians (the pipeline's batch) gives robot.jacobian's Jacobians, and the profile
    computed from them is the per-sample one."""
    from manipplan.singularity import manipulability_profile, robot_jacobians

    q = np.random.default_rng(3).uniform(panda.lower, panda.upper, (25, panda.dof))
    Js = robot_jacobians(panda)(q)
    assert Js.shape == (25, 6, panda.dof)
    for k in range(len(q)):
        np.testing.assert_allclose(Js[k], panda.jacobian(q[k]), atol=1e-12)
    a = manipulability_profile(q, panda.jacobian, joint_names=panda.joint_names)
    b = manipulability_profile(q, panda.jacobian, joint_names=panda.joint_names, jacobians_fn=robot_jacobians(panda))
    # the batch may come from the compiled FK (Jacobians equal to ~1e-16): round-off grows with
    # the conditioning of each sample's J J^T
    np.testing.assert_allclose(a.manipulability, b.manipulability, rtol=1e-9)
    np.testing.assert_allclose(a.null_direction, b.null_direction, atol=1e-8)


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova", "torso", "gripper"])
def test_compiled_jacobians_are_pins(name, tmp_path, lib):
    """The compiled library's batched Jacobians (robot_jacobians with the library, one call for
    all samples) are pin's computeFrameJacobian (LOCAL_WORLD_ALIGNED, group columns) to round-off:
    revolute, continuous (kinova; torso's last joint) and prismatic (torso_lift) joints, the tip
    and a frame placed off its joint (the panda's hand TCP), states past the limits; a group with
    a mimic joint (gripper) is not taken by the compiled FK and keeps pin's."""
    import sys
    from pathlib import Path

    from manipplan.collision import native
    from manipplan.robot import Robot
    from manipplan.singularity import robot_jacobians

    sys.path.insert(0, str(Path(__file__).parent))
    from test_any_robot import gripper_arm, torso_arm

    robot = {"torso": lambda: Robot.load(torso_arm(tmp_path)), "gripper": lambda: Robot.load(gripper_arm(tmp_path))}.get(
        name, lambda: Robot.load(name))()
    km = native.kinematics_for(robot)
    assert (km is None) == (name == "gripper")
    frames = [None] + (["panda_hand_tcp"] if name == "panda" else [])
    rng = np.random.default_rng(5)
    Q = np.array([robot.random_q(rng) for _ in range(40)])
    Q[::4] += rng.normal(scale=0.7, size=Q[::4].shape)
    for frame in frames:
        if frame is not None:
            fr = robot.model.frames[robot.frame_id(frame)]
            assert np.linalg.norm(fr.placement.translation) > 0.05  # off its joint
        Js = robot_jacobians(robot, frame)(Q)
        want = np.array([robot.jacobian(q, frame) for q in Q])
        assert Js.shape == want.shape == (len(Q), 6, robot.dof)
        np.testing.assert_allclose(Js, want, atol=1e-12)
        assert np.abs(want).max() > 0.1
    if km is not None:
        with pytest.raises(ValueError, match="shape"):
            km.jacobians(Q[:, :-1], 1, np.zeros(3))
        assert km.jacobians(Q[:0], 1, np.zeros(3)).shape == (0, 6, robot.dof)


def test_robots_of_one_urdf_share_the_compiled_kinematics(lib):
    """The robots of one URDF (e.g. one per MBM problem, each with its own copy of the model) share
    the compiled kinematics-only model while their group and held joints agree; other held values
    (the fingers) get their own, whose Jacobians are pin's for that robot."""
    from manipplan.collision import native
    from manipplan.robot import Robot
    from manipplan.singularity import robot_jacobians

    a, b = Robot.load("panda"), Robot.load("panda")
    assert a.model is not b.model and a.model_source is b.model_source
    assert native.kinematics_for(a) is native.kinematics_for(b) is not None
    c = a.with_fixed_joints({"panda_finger_joint1": 0.01})
    kc = native.kinematics_for(c)
    assert kc is not None and kc is not native.kinematics_for(a)
    Q = np.array([c.random_q(np.random.default_rng(k)) for k in range(5)])
    np.testing.assert_allclose(robot_jacobians(c, "panda_leftfinger")(Q),
                               np.array([c.jacobian(q, "panda_leftfinger") for q in Q]), atol=1e-12)


def test_null_directions_on_demand_are_the_eager_ones(ur5):
    """The profile's singular values come from the eigenvalues alone and its null directions on
    first use: both are what the eigen-decomposition of every sample gives (the SVD at weak
    samples: a wrist singularity on the way), and null_direction_at(i) is row i of them."""
    from manipplan.singularity import (
        ManipulabilityProfile,
        _singular_values_and_null,
        manipulability_profile,
    )

    jacobian, names = ur5
    q0 = np.array([0.3, -1.2, 1.0, -1.4, 1.2, 0.4])
    q = np.repeat(q0[None], 61, axis=0)
    q[:, 4] = np.linspace(-0.3, 0.3, 61)  # through q5 = 0: the wrist singularity (weak samples)
    q[:, 1] += np.linspace(0.0, 0.5, 61)
    prof = manipulability_profile(q, jacobian, joint_names=names)
    Js = np.array([jacobian(x) for x in q])
    s, v = _singular_values_and_null(Js)
    assert (s[:, -1] < 1e-6 * s[:, 0]).any()  # the weak (SVD) path is exercised
    np.testing.assert_allclose(prof.sigma_max, s[:, 0], rtol=1e-12)
    np.testing.assert_allclose(prof.sigma_min, s[:, -1], rtol=1e-9, atol=1e-14)
    sign = np.sign(v[np.arange(len(v)), np.argmax(np.abs(v), axis=1)])
    want = v * sign[:, None]
    # the profile keeps no (M, m, n) Jacobians (six times the samples' size): it evaluates them again
    assert not any(isinstance(v, np.ndarray) and v.ndim == 3 for v in vars(prof).values())
    first = prof.null_direction_at(40)  # before the whole array is computed
    np.testing.assert_array_equal(first, prof.null_direction[40])
    np.testing.assert_allclose(prof.null_direction, want, atol=1e-12)
    np.testing.assert_array_equal(prof.null_direction_at(-1), prof.null_direction[-1])
    with pytest.raises(IndexError):
        prof.null_direction_at(len(q))
    given = ManipulabilityProfile(prof.joint_names, None, q, prof.manipulability, prof.sigma_min, prof.sigma_max,
                                  want)
    np.testing.assert_array_equal(given.null_direction_at(3), want[3])
    with pytest.raises(ValueError, match="null_direction or"):
        ManipulabilityProfile(prof.joint_names, None, q, prof.manipulability, prof.sigma_min, prof.sigma_max)


def test_a_bad_jacobians_fn_is_a_clear_error(panda):
    """jacobians_fn returning the wrong shape, or raising, is a SingularityError naming it."""
    from manipplan.singularity import SingularityError, manipulability_profile, robot_jacobians

    q = np.random.default_rng(2).uniform(panda.lower, panda.upper, (5, panda.dof))
    good = robot_jacobians(panda)
    for bad in (lambda Q: good(Q)[:-1], lambda Q: good(Q)[:, :, :-1], lambda Q: good(Q)[0]):
        with pytest.raises(SingularityError, match=r"jacobians_fn must return 5 \(m, 7\) Jacobians"):
            manipulability_profile(q, panda.jacobian, joint_names=panda.joint_names, jacobians_fn=bad)

    def boom(Q):
        raise RuntimeError("no kinematics")

    with pytest.raises(SingularityError, match="jacobians_fn.*failed: no kinematics"):
        manipulability_profile(q, panda.jacobian, joint_names=panda.joint_names, jacobians_fn=boom)


def test_compiled_jjt_eigenvalues_match_numpy_on_any_thread_count(lib, monkeypatch):
    """The manipulability profile's eigenvalues of J J^T from the library (Eigen's symmetric
    solver): numpy's eigvalsh to round-off, for spatial (6-row, the fixed-size solver) and other
    Jacobians, rank-deficient ones included; split between threads, the very same values."""
    from manipplan.collision import native
    from manipplan.singularity import _singular_values

    rng = np.random.default_rng(11)
    for m, n in ((6, 7), (6, 6), (3, 7), (2, 2)):
        J = rng.standard_normal((257, m, n)) * rng.uniform(0.01, 3.0, size=(257, 1, 1))
        J[::5, -1] = J[::5, 0]  # rank-deficient: a repeated row
        want = np.linalg.eigvalsh(J @ J.transpose(0, 2, 1))
        got = native.jjt_eigenvalues(J, 1)
        assert got is not None and got.shape == want.shape
        scale = np.abs(want).max(axis=1, keepdims=True)
        assert np.all(np.abs(got - want) <= 1e-13 * scale)
        assert np.all(np.diff(got, axis=1) >= 0)  # ascending, as eigvalsh
        for threads in (2, 3, 300):
            np.testing.assert_array_equal(native.jjt_eigenvalues(J, threads), got)
        # the profile's singular values: the weak samples still go through the SVD
        s = _singular_values(J)
        np.testing.assert_allclose(s, np.linalg.svd(J, compute_uv=False), atol=1e-12 * scale.max())
    # MANIPPLAN_NATIVE_EIG=0: numpy's values
    from manipplan import singularity

    monkeypatch.setattr(native, "jjt_eigenvalues", lambda *a, **k: pytest.fail("the library was asked"))
    monkeypatch.setenv("MANIPPLAN_NATIVE_EIG", "0")
    np.testing.assert_array_equal(singularity._jjt_eigenvalues(J), np.linalg.eigvalsh(J @ J.transpose(0, 2, 1)))
    monkeypatch.undo()
    assert native.jjt_eigenvalues(np.zeros((0, 6, 7))).shape == (0, 6)
    assert native.jjt_eigenvalues(np.zeros((3, 65, 2))) is None  # beyond the library's rows: numpy's
