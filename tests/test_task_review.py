"""Task layer fixes from review: a continuous timeline across stage boundaries on continuous
joints, LIN line tolerance enforced, gripper durations against the held joints' velocity limits,
held continuous joints' limits, the payload reported honestly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from manipplan.task import plan_task

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def wrap_res():
    return plan_task(DATA / "task_wrap_kinova.yaml")


def test_continuous_joint_timeline_has_no_2pi_jump(wrap_res):
    """kinova joint_1 (continuous) 3.0 -> -3.0 (the short way, past +pi) -> -2.5: the stages'
    own trajectories are unwrapped and the next stage starts wrapped; the combined timeline
    (JSON, HTML, sample) must stay continuous at 1 kHz."""
    res = wrap_res
    assert res.ok, res.message
    a, b = res.stages[0], res.stages[1]
    assert a.trajectory.sample(a.duration)[0][0] > math.pi  # went past +pi: the case under test
    ts = np.linspace(0.0, res.duration, int(math.ceil(res.duration * 1000)) + 1)
    ts = np.unique(np.concatenate([ts, [b.t_start]]))
    Q, _, idx = res.sample(ts)
    assert set(idx) == {0, 1}
    step = np.abs(np.diff(Q, axis=0)).max()
    vmax = float(np.max(a.world.robot.velocity_limits))
    assert step <= vmax * 1.01e-3 + 1e-9, step  # no 2*pi jump: at most one 1 ms step at full speed
    # the timeline still means the same configurations (FK equal to the stages' own)
    r = a.world.robot
    for t in (0.5 * a.duration, b.t_start + 0.5 * b.duration):
        s = res.stage_at(t)
        q_own = s.trajectory.sample(t - s.t_start)[0]
        q_line = res.sample(np.array([t]))[0][0]
        assert np.allclose(r.fk(q_own, r.tip_frame), r.fk(q_line, r.tip_frame), atol=1e-9)
    # and the JSON timeline too
    from manipplan.task.report import task_document

    q = np.array(task_document(res, rate_hz=200)["timeline"]["q"])
    assert np.abs(np.diff(q, axis=0)).max() < 0.1


def _second_ik_with(tmp_path, **lin):
    import yaml

    d = yaml.safe_load((DATA / "task_second_ik.yaml").read_text())
    d["stages"][1].update(lin)
    f = tmp_path / "lin_tol.yaml"
    f.write_text(yaml.safe_dump(d, sort_keys=False))
    return f


def test_lin_line_tolerance_is_enforced(tmp_path):
    """A lin stage whose timed tool position leaves the line by more than its line_tolerance
    (default 1 mm) fails with INVALID_PATH naming the measured deviation; within it, the stage
    solves and says the figure in its checks."""
    from manipplan.planning.problem import Status
    from manipplan.task.plan import _line_deviation

    ok = plan_task(DATA / "task_second_ik.yaml")
    assert ok.ok, ok.message
    lin = ok.stages[1]
    dev = _line_deviation(lin.world.robot, lin.trajectory, lin.line, lin.line_frame)
    assert 0 < dev < 1e-3 and lin.line_deviation == dev
    assert any("line_tolerance 1.000 mm" in c for c in lin.checks)
    tight = plan_task(_second_ik_with(tmp_path, line_tolerance=dev / 10))  # the same plan (same seeds)
    assert tight.status is Status.INVALID_PATH and tight.failed_stage == 1
    assert "leaves the line by" in tight.message and "line_tolerance" in tight.message
    assert f"{1000 * dev:.3f} mm" in tight.message


def test_lin_line_tolerance_must_be_positive(tmp_path):
    from manipplan.errors import SceneError
    from manipplan.task import load_task

    with pytest.raises(SceneError, match=r"stages\[1\]\.line_tolerance"):
        load_task(_second_ik_with(tmp_path, line_tolerance=0))
    assert load_task(_second_ik_with(tmp_path, line_tolerance=0.002)).stages[1].line_tolerance == 0.002


def _panda_with(tmp_path, stage: int, **keys):
    import yaml

    d = yaml.safe_load((DATA.parent.parent / "scenes" / "tasks" / "panda_pick_place.yaml").read_text())
    d["stages"][stage].update(keys)
    f = tmp_path / "panda.yaml"
    f.write_text(yaml.safe_dump(d, sort_keys=False))
    return f


def test_gripper_duration_positive_and_within_velocity_limits(tmp_path):
    """Panda 'close' (stages[2]): the finger goes 0.04 -> 0.025 m, URDF velocity limit 0.2 m/s, so
    it needs >= 0.075 s. Zero is a schema error, 0.05 s a velocity-limit error, both at
    stages[2].duration, before anything is planned; 0.08 s is accepted."""
    from manipplan.errors import SceneError
    from manipplan.resolve import problem_from_spec, robot_for_spec
    from manipplan.task import load_task
    from manipplan.task.spec import check_against_robot

    with pytest.raises(SceneError, match=r"stages\[2\]\.duration: expected a number > 0"):
        load_task(_panda_with(tmp_path, 2, duration=0))
    with pytest.raises(SceneError, match=r"stages\[2\]\.duration: too short: panda_finger_joint1 moves 0\.015 in "
                                         r"0\.05 s .*velocity limit 0\.2/s.*at least 0\.075 s"):
        plan_task(_panda_with(tmp_path, 2, duration=0.05))
    spec = load_task(_panda_with(tmp_path, 2, duration=0.08))
    robot = problem_from_spec(spec.scene, robot=robot_for_spec(spec.scene)).robot
    check_against_robot(spec, robot)  # no error
    # the 'open' stage (stages[8]) is checked from the value 'close' left: 0.025 -> 0.04 m
    with pytest.raises(SceneError, match=r"stages\[8\]\.duration: too short: panda_finger_joint1 moves 0\.015"):
        check_against_robot(load_task(_panda_with(tmp_path, 8, duration=0.05)), robot)


def test_held_continuous_joint_has_no_position_limit(tmp_path):
    """A held continuous joint (kinova j2s6s200_joint_6: two coordinates, cos/sin, in pinocchio)
    takes any angle in a gripper stage; the sweep is checked and the held value is 2.5 rad."""
    from manipplan.errors import SceneError
    from manipplan.task.spec import held_joint_limits

    res = plan_task(DATA / "task_held_continuous.yaml")
    assert res.ok, res.message
    s = res.stages[0]
    assert s.held_end["j2s6s200_joint_6"] == 2.5 and s.held_start["j2s6s200_joint_6"] == 0.0
    assert held_joint_limits(s.world.robot, "j2s6s200_joint_6") == (-math.inf, math.inf)
    r = s.world_after.robot
    assert np.allclose(r.fk(s.q_end, "j2s6s200_end_effector"), s.world.robot.with_fixed_joints(
        {"j2s6s200_joint_6": 2.5}).fk(s.q_end, "j2s6s200_end_effector"))
    # the velocity limit still applies to it: 2.5 rad at 0.838 rad/s needs 2.98 s
    import yaml

    d = yaml.safe_load((DATA / "task_held_continuous.yaml").read_text())
    d["stages"][0]["duration"] = 1.0
    f = tmp_path / "fast.yaml"
    f.write_text(yaml.safe_dump(d))
    with pytest.raises(SceneError, match=r"stages\[0\]\.duration: too short.*at least 2\.98 s"):
        plan_task(f)


def test_payload_not_modelled_is_said(tmp_path):
    """Without mass on the attach stage the carrying stages' torque figures are arm-only, and the
    report says so (checks, JSON, terminal)."""
    from manipplan.report.terminal import _stage_details
    from manipplan.task.report import task_report

    res = plan_task(DATA.parent.parent / "scenes" / "tasks" / "panda_pick_place.yaml", seed=0)
    assert res.ok, res.message
    rep = task_report(res)
    carrying = [s for s in res.stages if s.trajectory is not None and s.world.attached]
    assert [s.name for s in carrying] == ["lift", "preplace", "insert", "lower"]
    for s in carrying:
        assert any(c.startswith("torque:") and "arm only (payload not modelled: box has no mass)" in c
                   for c in s.checks), s.checks
        d = rep["stages"][s.index]
        assert d["torque_model"].startswith("arm only") and d["peak_torque_pct"] > 0
        assert "arm only (payload not modelled" in _stage_details(d)
    assert "torque_model" not in rep["stages"][0]  # nothing carried


def _numeric_point_jacobian(f, q, h=1e-6):
    return np.array([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(len(q))]).T


def test_payload_mass_is_in_the_torque_check(tmp_path):
    """mass: 8 kg on the Panda's grasp: the carrying stages' dynamics carry it (held at rest, the
    torque difference is J_p^T m g at the box's centre, by a numeric Jacobian of the box's
    position), the lift is re-timed under the effort limits and stays within them at 1 kHz; after
    detach the robot is the bare one again."""
    res = plan_task(_panda_with(tmp_path, 3, mass=8.0), seed=0)
    assert res.ok, res.message
    bare = res.stages[0].world.robot
    lift = next(s for s in res.stages if s.name == "lift")
    r = lift.world.robot
    q = lift.q_start
    z = np.zeros(r.dof)
    J = _numeric_point_jacobian(lambda x: lift.world.object_pose("box", x)[:3, 3], q)
    extra = J.T @ np.array([0.0, 0.0, 8.0 * 9.81])
    assert np.allclose(r.inverse_dynamics(q, z, z) - bare.inverse_dynamics(q, z, z), extra, atol=1e-4)
    # the torque check binds: the lift is re-timed under the effort limits, and holds them
    assert lift.outcome.timing.torque == "retimed"
    tr = lift.trajectory
    ts = np.linspace(0.0, tr.duration, int(np.ceil(tr.duration * 1000)) + 1)
    Q, QD, QDD = tr.sample(ts)
    tau = r.inverse_dynamics_batch(Q, QD, QDD)
    assert np.all(np.abs(tau) <= r.effort_limits * (1 + 2e-3))
    assert np.abs(bare.inverse_dynamics_batch(Q, QD, QDD)).max(axis=0).max() < np.abs(tau).max()
    assert any("payload modelled: box 8 kg" in c for c in lift.checks)
    # gripper 'open' keeps the payload; after detach, the bare dynamics again
    opened = next(s for s in res.stages if s.name == "open")
    assert np.allclose(opened.world_after.robot.inverse_dynamics(q, z, z), r.inverse_dynamics(q, z, z))
    retreat = next(s for s in res.stages if s.name == "retreat")
    assert np.allclose(retreat.world.robot.inverse_dynamics(q, z, z), bare.inverse_dynamics(q, z, z))


def test_payload_schema(tmp_path):
    from manipplan.errors import SceneError
    from manipplan.task import load_task

    with pytest.raises(SceneError, match=r"stages\[3\].*center_of_mass needs mass"):
        load_task(_panda_with(tmp_path, 3, center_of_mass=[0, 0, 0.01]))
    with pytest.raises(SceneError, match=r"stages\[3\]\.inertia.*not a physical inertia"):
        load_task(_panda_with(tmp_path, 3, mass=1.0, inertia=[1, 0.1, 0.1, 0, 0, 0]))
    with pytest.raises(SceneError, match=r"stages\[3\]\.mass: expected a number > 0"):
        load_task(_panda_with(tmp_path, 3, mass=0))
    st = load_task(_panda_with(tmp_path, 3, mass=1.5, center_of_mass=[0, 0, 0.01],
                               inertia=[0.002, 0.002, 0.001, 0, 0, 0])).stages[3]
    assert st.payload.mass == 1.5 and st.payload.center_of_mass == (0, 0, 0.01)
