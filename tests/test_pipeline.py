"""The whole pipeline: trajectories are valid everywhere, and the singularity policies act."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.pipeline import PipelineOptions, run
from manipplan.planning import PlannerSettings, Status, build_problem
from manipplan.robot import Robot
from manipplan.scene.model import Obstacle, Pose, Scene, Shape
from manipplan.timing import check_limits, collision_samples

UR5_A = np.array([0.0, -1.2, 1.4, -1.7, -0.4, 0.0])
UR5_B = np.array([0.0, -1.2, 1.4, -1.7, 0.4, 0.0])  # wrist_2 crosses 0: the wrist singularity


@pytest.mark.parametrize("robot_name", ["panda", "ur5", "kinova", "xarm7"])
def test_trajectories_respect_limits_and_stay_collision_free(robot_name):
    robot = Robot.load(robot_name)
    rng = np.random.default_rng(3)
    T = robot.fk(robot.home)
    ball = Obstacle("ball", Shape("sphere", radius=0.06), Pose(tuple(T[:3, 3] + [0.0, 0.0, 0.25])))
    scene = Scene(obstacles=(ball,))
    checker = make_checker(robot, scene)
    goal = None
    for _ in range(200):
        q = robot.random_q(rng)
        if checker.is_valid(q) and np.linalg.norm(robot.distance(robot.home, q)) > 1.0:
            goal = q
            break
    assert goal is not None
    out = run(build_problem(robot, scene, robot.home, goal, PlannerSettings(seed=1, time_limit=2.0)),
              PipelineOptions(velocity_scaling=0.7, acceleration_scaling=0.5, torque_limits=True))
    assert out.status is Status.SOLVED, out.message
    traj = out.trajectory
    vmax, amax = robot.velocity_limits * 0.7, robot.acceleration_limits * 0.5
    t, q, qd, qdd = traj.sample_uniform(1000.0)
    assert np.all(np.abs(qd) <= vmax * (1 + 1e-3))
    assert np.all(np.abs(qdd) <= amax * (1 + 1e-2))
    assert np.abs(qd[0]).max() < 1e-9 and np.abs(qd[-1]).max() < 1e-9
    lim = check_limits(traj, vmax, amax, rate_hz=1000.0, torque_fn=robot.inverse_dynamics,
                       effort_max=robot.effort_limits)
    assert lim.ok, lim.summary()
    _, qs = collision_samples(traj, max_step=0.01)
    assert make_checker(robot, scene, "fcl").is_valid_batch(qs).all()
    assert out.trapezoidal_duration >= traj.duration * 0.995
    assert 0 < out.peak_torque_pct <= 101.0


def test_singularity_flagged_with_joint_and_rejected():
    ur5 = Robot.load("ur5")
    prob = build_problem(ur5, Scene(), UR5_A, UR5_B, PlannerSettings(seed=0))
    warn = run(prob, PipelineOptions(singularity_policy="warn", min_manipulability=0.01))
    assert warn.status is Status.SOLVED
    rep = warn.singularity.report
    assert rep.below_threshold and rep.kind == "wrist"
    assert rep.min_manipulability < 0.01
    assert set(rep.implicated_joints) >= {"wrist_1_joint", "wrist_3_joint"}
    assert any("singular" in w for w in warn.warnings)
    rej = run(build_problem(ur5, Scene(), UR5_A, UR5_B, PlannerSettings(seed=0)),
              PipelineOptions(singularity_policy="reject", min_manipulability=0.01))
    assert rej.status is Status.REJECTED_SINGULARITY and "wrist" in rej.message
    assert not rej.ok


def test_replan_policy_is_honest_when_the_singularity_cannot_be_avoided():
    """For a 6-DOF arm the wrist singularity (wrist_2 = 0) separates these two states."""
    ur5 = Robot.load("ur5")
    out = run(build_problem(ur5, Scene(), UR5_A, UR5_B, PlannerSettings(seed=0, time_limit=0.5)),
              PipelineOptions(singularity_policy="replan", min_manipulability=0.01))
    assert out.status is Status.REJECTED_SINGULARITY
    assert "re-planning away from the singularity failed" in out.message


def test_replan_policy_avoids_an_avoidable_singularity():
    """Same goal, but the start is already on the far side: nothing to cross, nothing rejected."""
    ur5 = Robot.load("ur5")
    a = UR5_B.copy()
    b = UR5_B.copy()
    b[0] += 0.8
    out = run(build_problem(ur5, Scene(), a, b, PlannerSettings(seed=0)),
              PipelineOptions(singularity_policy="replan", min_manipulability=0.01))
    assert out.status is Status.SOLVED
    assert not out.singularity.report.below_threshold


def test_checks_that_ran_are_reported_and_clearance_is_computed_once():
    """Default: the path and the timed spline certified (no python-fcl); with independent_check the
    python-fcl re-checks run too and say so. The clearance minimum is coal's, with its pair."""
    from manipplan.report import build_report

    robot = Robot.load("panda")
    T = robot.fk(robot.home)
    ball = Obstacle("ball", Shape("sphere", radius=0.06), Pose(tuple(T[:3, 3] + [0.0, 0.0, 0.35])))
    scene = Scene(obstacles=(ball,))
    goal = robot.home.copy()
    goal[0] += 1.2
    prob = build_problem(robot, scene, robot.home, goal, PlannerSettings(seed=2))
    out = run(prob)
    assert out.status is Status.SOLVED, out.message
    assert any("timed trajectory: certified" in c for c in out.checks)
    assert any(c.startswith("path: certified") for c in out.checks)
    assert not any("fcl" in c for c in out.checks) and out.independent_samples == 0
    q_min = out.trajectory.sample(out.min_clearance_time)[0]
    d, a, b = prob.checker.closest(q_min)
    assert abs(d - out.min_clearance) < 1e-6 and set(out.min_clearance_pair) == {a, b}
    assert np.nanmin(out.clearance) == out.min_clearance and len(out.clearance_pairs) == len(out.clearance)
    rep = build_report(out)
    assert rep["collision_checking"]["validation"]["checks"] == out.checks
    assert rep["clearance"]["between"] == list(out.min_clearance_pair)

    prob2 = build_problem(robot, scene, robot.home, goal, PlannerSettings(seed=2, validation_backend="fcl"))
    out2 = run(prob2, PipelineOptions(independent_check=True))
    assert out2.status is Status.SOLVED, out2.message
    assert out2.independent_samples > 0
    assert any("independent fcl" in c and c.startswith("path") for c in out2.checks)
    # the path was certified, then re-checked by fcl: both say so (not "coal at 0.01 rad")
    assert any(c.startswith("path: certified free") for c in out2.checks), out2.checks
    assert not any(c.startswith(f"path: {prob2.checker.backend} at") for c in out2.checks), out2.checks
    assert build_report(out2)["collision_checking"]["validation"]["states"] > 0
    assert any("independent fcl" in c and c.startswith("timed trajectory") for c in out2.checks)
