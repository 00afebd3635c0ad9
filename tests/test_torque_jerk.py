"""Torque by default, jerk-limited trajectories and the ROS trajectory output.

Torques are recomputed here *outside manipplan*: the URDF is parsed with ElementTree for the
effort limits and a fresh Pinocchio model built from the same file computes RNEA on the 1 kHz
samples of the returned trajectory.
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipplan.api import plan

REPO = Path(__file__).resolve().parents[1]
PANDA_DATASHEET_JERK = np.array([7500, 3750, 5000, 6250, 7500, 10000, 10000], dtype=float)
SCENES = sorted(
    p for p in (REPO / "scenes").glob("*.yaml") if p.name.startswith(("panda_", "ur5_"))
)


class IndependentDynamics:
    """RNEA from a fresh Pinocchio model of the robot's URDF; effort limits read from the XML."""

    def __init__(self, robot) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(robot.urdf_path))
        self.data = self.model.createData()
        root = ET.parse(robot.urdf_path).getroot()
        effort = {
            j.get("name"): float(j.find("limit").get("effort"))
            for j in root.iter("joint")
            if j.find("limit") is not None and j.get("type") != "fixed"
        }
        self.names = list(robot.joint_names)
        self.effort = np.array([effort[n] for n in self.names])
        self.q0 = pin.neutral(self.model)
        for name, value in robot.fixed_values.items():  # joints held still (e.g. Panda fingers)
            jid = self.model.getJointId(name)
            self.q0[self.model.joints[jid].idx_q] = value
        self.iq = [self.model.joints[self.model.getJointId(n)].idx_q for n in self.names]
        self.iv = [self.model.joints[self.model.getJointId(n)].idx_v for n in self.names]

    def worst_pct(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[float, str]:
        worst, joint = 0.0, ""
        for a, b, c in zip(q, qd, qdd, strict=True):
            qq = self.q0.copy()
            v = np.zeros(self.model.nv)
            acc = np.zeros(self.model.nv)
            qq[self.iq], v[self.iv], acc[self.iv] = a, b, c
            tau = np.asarray(self.pin.rnea(self.model, self.data, qq, v, acc))[self.iv]
            r = np.abs(tau) / self.effort
            if r.max() > worst:
                worst, joint = float(r.max()), self.names[int(np.argmax(r))]
        return 100.0 * worst, joint


def _check_torque(out) -> None:
    assert out.ok, (out.status, out.message)
    dyn = IndependentDynamics(out.problem.robot)
    _, q, qd, qdd = out.trajectory.sample_uniform(1000.0)
    pct, joint = dyn.worst_pct(q, qd, qdd)
    assert pct <= 100.0 + 1e-6, f"{joint} at {pct:.2f} % of its URDF effort limit"
    rep_t = out.timing
    assert rep_t.torque in ("checked", "retimed")  # torque is checked by default
    # manipplan's own figure is the same quantity
    assert abs(out.peak_torque_pct - pct) < 0.5


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.stem)
def test_bundled_scenes_torque_within_urdf_effort(scene: Path) -> None:
    _check_torque(plan(scene))


def test_torque_bound_retimed_under_torque_and_report_says_so() -> None:
    """A Panda whose first joint may exert 30 N m (87 in its URDF): swinging the stretched arm
    about it at the velocity and acceleration limits takes ~51 N m, so the trajectory is re-timed
    under the torque limits, holds them at 1 kHz (RNEA of a fresh Pinocchio model) and the report
    says so."""
    from manipplan.robot import Robot
    from manipplan.scene.model import Scene

    robot = Robot.load("panda")
    robot.effort_limits = robot.effort_limits.copy()
    robot.effort_limits[0] = 30.0
    start = {"panda_joint1": -0.3, "panda_joint2": 0.9, "panda_joint3": 0.0, "panda_joint4": -0.9,
             "panda_joint5": 0.0, "panda_joint6": 2.5, "panda_joint7": 0.0}
    out = plan(robot=robot, start=start, goal={**start, "panda_joint1": 0.3}, world=Scene(), seed=1)
    assert out.ok, (out.status, out.message)
    dyn = IndependentDynamics(robot)
    dyn.effort = robot.effort_limits.copy()
    _, q, qd, qdd = out.trajectory.sample_uniform(1000.0)
    pct, joint = dyn.worst_pct(q, qd, qdd)
    assert pct <= 100.0 + 1e-6, f"{joint} at {pct:.2f} % of its effort limit"
    assert abs(out.peak_torque_pct - pct) < 0.5
    assert out.timing.torque == "retimed"
    assert out.timing.torque_before_pct > 100.0
    from manipplan.report import build_report
    from manipplan.report.terminal import _timing_row

    rep = build_report(out)
    T = rep["time_parameterization"]
    assert T["torque"] == "retimed" and T["torque_before_retime_pct"] > 100.0
    row = _timing_row(T, lambda x, u="", nd=3: "—" if x is None else f"{x:.{nd}f}{u}")
    assert "re-timed under torque limits" in row and "of the URDF effort limit" in row


def test_mbm_problems_torque_within_urdf_effort(mbm_dir: Path) -> None:
    from manipplan.mbm import mbm_pairs

    checked = 0
    for problem_set in ("table_pick", "box", "bookshelf_small", "table_under_pick"):
        for sc, rq in mbm_pairs(mbm_dir / "panda" / problem_set)[:2]:
            # RRTConnect at 1 s, not the request's planner_id / allowed_planning_time (torque is the point)
            out = plan(moveit_scene=sc, moveit_request=rq, robot="panda", seed=0, planner="RRTConnect",
                       time_limit=1.0)
            if out.status.value in ("invalid_start", "invalid_goal"):
                continue  # a few problems are invalid under example-robot-data's Panda
            _check_torque(out)
            checked += 1
    assert checked >= 6


def test_robot_without_effort_limits_reports_torque_not_checked(tmp_path: Path) -> None:
    import re

    urdf = (REPO / "robots" / "urdf" / "planar_2r.urdf").read_text()
    (tmp_path / "urdf").mkdir()
    (tmp_path / "urdf" / "planar_2r.urdf").write_text(re.sub(r'effort="[^"]*"', 'effort="0"', urdf))
    cfg = yaml.safe_load((REPO / "robots" / "planar_2r.yaml").read_text())
    (tmp_path / "noeffort.yaml").write_text(yaml.safe_dump({**cfg, "name": "noeffort"}))
    from manipplan.robot import Robot

    robot = Robot.load(str(tmp_path / "noeffort.yaml"))
    assert np.all(robot.effort_limits == 0)
    out = plan(robot=robot, start=[-0.3, 0.4], goal=[0.5, 1.0])
    assert out.ok, out.message
    assert out.timing.torque == "not_checked" and out.limit_report.torque_utilisation is None
    from manipplan.report import build_report
    from manipplan.report.terminal import _timing_row

    T = build_report(out)["time_parameterization"]
    assert T["torque"] == "not_checked" and T["peak_torque_pct"] is None
    row = _timing_row(T, lambda x, u="", nd=3: "—" if x is None else f"{x:.{nd}f}{u}")
    assert "torque not checked (the robot declares no effort limits)" in row
    forced = plan(robot=robot, start=[-0.3, 0.4], goal=[0.5, 1.0], torque_limits=True)
    assert not forced.ok and forced.trajectory is None
    assert forced.status.value == "timing_failed" and "no usable effort limits" in forced.message


def _jerk_checks(doc: dict) -> tuple[float, float]:
    """Asserts on a --json document of a jerk-limited run; returns (duration, unlimited)."""
    T = doc["trajectory"]
    t, qd, qdd = np.array(T["t"]), np.array(T["qd"]), np.array(T["qdd"])
    lim = doc["limits"]
    jmax, amax, vmax = np.array(lim["jerk"]), np.array(lim["acceleration"]), np.array(lim["velocity"])
    assert T["rate_hz"] == 1000.0 and np.allclose(np.diff(t)[:-1], 1e-3)
    jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None]  # finite differences of the 1 kHz samples
    assert np.all(np.abs(jerk) <= jmax * (1 + 1e-6)), np.max(np.abs(jerk) / jmax, axis=0)
    assert np.all(np.abs(qd) <= vmax * (1 + 1e-3))
    assert np.all(np.abs(qdd) <= amax * (1 + 1e-2))
    assert np.all(np.abs(qdd[0]) <= 0.01 * amax) and np.all(np.abs(qdd[-1]) <= 0.01 * amax)
    assert np.all(qd[0] == 0.0) and np.all(qd[-1] == 0.0)
    rep = doc["report"]["time_parameterization"]
    assert rep["jerk_limited"] and rep["peak_jerk_pct"] <= 100.0
    assert rep["duration_s"] >= rep["unlimited_jerk_duration_s"]
    return rep["duration_s"], rep["unlimited_jerk_duration_s"]


def test_cli_jerk_panda_table(tmp_path: Path) -> None:
    js, ros = tmp_path / "out.json", tmp_path / "traj.yaml"
    r = subprocess.run(
        [sys.executable, "-m", "manipplan.cli", "plan", str(REPO / "scenes" / "panda_table.yaml"), "--jerk",
         "--rate", "1000", "--json", str(js), "--ros-trajectory", str(ros), "--quiet"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(js.read_text())
    assert np.allclose(doc["limits"]["jerk"], PANDA_DATASHEET_JERK)  # Franka's datasheet
    _jerk_checks(doc)
    # the ROS trajectory file loads back and matches the JSON trajectory at its samples
    msg = yaml.safe_load(ros.read_text())
    jt = msg["joint_trajectory"]
    assert jt["joint_names"] == doc["joint_names"]
    stamps = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in jt["points"]])
    assert np.all(np.diff(stamps) > 0) and stamps[0] == 0.0
    assert all(0 <= p["time_from_start"]["nanosec"] < 1_000_000_000 for p in jt["points"])
    T = doc["trajectory"]
    assert len(stamps) == len(T["t"])
    assert np.allclose(stamps, T["t"], atol=1e-9)
    for key, name in (("q", "positions"), ("qd", "velocities"), ("qdd", "accelerations")):
        assert np.allclose([p[name] for p in jt["points"]], T[key], atol=1e-12)


def test_scene_limits_jerk_scaling(tmp_path: Path) -> None:
    src = yaml.safe_load((REPO / "scenes" / "panda_table.yaml").read_text())
    src.setdefault("limits", {})["jerk"] = 0.5
    p = tmp_path / "scene.yaml"
    p.write_text(yaml.safe_dump(src))
    out = plan(p)
    assert out.ok and out.options.jerk_scaling == 0.5
    # the jerk-limited trajectory is re-validated like any other: its spline is certified
    assert "timed trajectory: certified free (continuous motion, coal + sphere bounds)" in out.checks
    assert out.trajectory._spline is out.trajectory.base._spline
    from manipplan.report import build_report, to_json_document

    doc = to_json_document(out, build_report(out), rate_hz=1000.0)
    assert np.allclose(doc["limits"]["jerk"], 0.5 * PANDA_DATASHEET_JERK)
    _jerk_checks(doc)


def test_scene_limits_jerk_bad_value(tmp_path: Path) -> None:
    from manipplan.errors import ManipplanError

    src = yaml.safe_load((REPO / "scenes" / "panda_table.yaml").read_text())
    src.setdefault("limits", {})["jerk"] = 2.0
    p = tmp_path / "scene.yaml"
    p.write_text(yaml.safe_dump(src))
    with pytest.raises(ManipplanError, match="jerk"):
        plan(p)


def test_python_api_ros_trajectory_dict() -> None:
    from manipplan.timing.ros import to_ros_trajectory

    out = plan(REPO / "scenes" / "panda_table.yaml")
    msg = to_ros_trajectory(out, rate_hz=50.0)
    pts = msg["joint_trajectory"]["points"]
    assert msg["joint_trajectory"]["header"]["frame_id"] == out.problem.robot.link_names[0]
    t_end = pts[-1]["time_from_start"]["sec"] + 1e-9 * pts[-1]["time_from_start"]["nanosec"]
    assert abs(t_end - out.trajectory.duration) < 1e-9
    q_end = out.trajectory.sample(out.trajectory.duration)[0]
    assert np.allclose(pts[-1]["positions"], q_end)
    assert all(len(p["positions"]) == out.problem.robot.dof for p in pts)


@pytest.mark.parametrize("seed", range(6))
def test_jerk_limit_random_paths(seed: int) -> None:
    """jerk_limit on seeded random 7-DOF paths: same geometric path, limits at 1 kHz, rest ends."""
    from manipplan.timing import retime
    from manipplan.timing.jerk import jerk_limit

    rng = np.random.default_rng(seed)
    path = rng.uniform(-2.0, 2.0, (int(rng.integers(3, 9)), 7))
    vmax, amax = rng.uniform(1.5, 2.5, 7), rng.uniform(5.0, 15.0, 7)
    jmax = rng.uniform(500.0, 5000.0, 7)
    base = retime(path, vmax, amax, joint_names=[f"j{i}" for i in range(7)])
    jt = jerk_limit(base, jmax)
    t = np.append(np.arange(0.0, jt.duration, 1e-3), jt.duration)
    q, qd, qdd, jerk = jt.sample_with_jerk(t)
    fd = np.diff(qdd, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(fd) <= jmax * (1 + 1e-6)) and np.all(np.abs(jerk) <= jmax * (1 + 1e-6))
    assert np.all(np.abs(qd) <= vmax * (1 + 1e-6)) and np.all(np.abs(qdd) <= amax * (1 + 1e-6))
    assert np.all(qd[[0, -1]] == 0) and np.all(qdd[[0, -1]] == 0)
    assert np.allclose(q[0], path[0]) and np.allclose(q[-1], path[-1])
    # same geometric path: every sample lies on the base trajectory's spline
    s = jt.path_state(t)[0]
    assert np.allclose(base.path_geometry(s)[0], q)
    assert jt.duration >= base.duration


def test_robot_config_jerk_limits_unknown_joint(tmp_path: Path) -> None:
    from manipplan.errors import RobotError
    from manipplan.robot import Robot

    cfg = yaml.safe_load((REPO / "robots" / "planar_2r.yaml").read_text())
    cfg["urdf"] = str(REPO / "robots" / "urdf" / "planar_2r.urdf")
    cfg["jerk_limits"] = {"joint1": 100.0, "elbow": 50.0}
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(RobotError, match="jerk_limits names 'elbow'"):
        Robot.load(str(tmp_path / "r.yaml"))
    cfg["jerk_limits"] = {"joint1": 100.0}
    (tmp_path / "r2.yaml").write_text(yaml.safe_dump(cfg))
    r = Robot.load(str(tmp_path / "r2.yaml"))
    from manipplan.robot import DEFAULT_JERK_LIMIT

    assert r.jerk_limits.tolist() == [100.0, DEFAULT_JERK_LIMIT]


@pytest.mark.parametrize("name", ["panda", "planar_2r"])  # planar_2r: a continuous joint
def test_batched_rnea_matches_per_sample(name: str) -> None:
    from manipplan.robot import Robot

    r = Robot.load(name)
    rng = np.random.default_rng(3)
    Q, QD, QDD = (rng.uniform(-lim, lim, (40, r.dof)) for lim in (2.0, 1.5, 5.0))
    one = np.array([r.inverse_dynamics(*x) for x in zip(Q, QD, QDD, strict=True)])
    np.testing.assert_allclose(r.inverse_dynamics_batch(Q, QD, QDD), one, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["panda", "ur5"])  # panda: the reduced model (fingers held); ur5: the full one
def test_batched_rnea_on_several_threads_matches_per_sample(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A batch split over threads (forced: 10 samples a thread) gives every sample's own torques."""
    from manipplan import robot_kinematics
    from manipplan.robot import Robot

    monkeypatch.setattr(robot_kinematics, "_RNEA_PER_THREAD", 10)
    monkeypatch.setattr(robot_kinematics.os, "sched_getaffinity", lambda _pid: {0, 1, 2})
    assert robot_kinematics._rnea_threads(45) == 3 and robot_kinematics._rnea_threads(9) == 1
    r = Robot.load(name)
    rng = np.random.default_rng(4)
    Q, QD, QDD = (rng.uniform(-lim, lim, (45, r.dof)) for lim in (2.0, 1.5, 5.0))
    one = np.array([r.inverse_dynamics(*x) for x in zip(Q, QD, QDD, strict=True)])
    np.testing.assert_allclose(r.inverse_dynamics_batch(Q, QD, QDD), one, rtol=0, atol=1e-9)


def test_cli_jerk_bad_scaling_is_bad_input(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "manipplan.cli", "plan", str(REPO / "scenes" / "panda_table.yaml"),
                        "--jerk", "1.5"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "--jerk takes a scaling in (0, 1]" in r.stderr and "Traceback" not in r.stderr


def test_batched_rnea_follows_held_joints_and_payloads() -> None:
    """The batch locks the held joints (a reduced model, cached): it must follow a change of the
    held values and of the inertias (a payload), and agree with pin.rnea on the full model."""
    import pinocchio as pin

    from manipplan.robot import Robot

    r = Robot.load("panda").with_fixed_joints({})  # a private model: the payload below stays here
    rng = np.random.default_rng(5)
    Q, QD, QDD = (rng.uniform(-lim, lim, (30, r.dof)) for lim in (2.0, 1.5, 5.0))

    def full_rnea() -> np.ndarray:  # pin.rnea on the full model, held joints at rest
        out = []
        for q, qd, qdd in zip(Q, QD, QDD, strict=True):
            v, a = r._v_map @ qd, r._v_map @ qdd
            out.append(r._v_map.T @ np.asarray(pin.rnea(r.model, r.model.createData(), r.to_pin(q), v, a)))
        return np.array(out)

    np.testing.assert_allclose(r.inverse_dynamics_batch(Q, QD, QDD), full_rnea(), rtol=0, atol=1e-9)
    held = r.fixed_joint_names[0]
    r.set_fixed_joints({held: 0.035})  # the fingers open: their bodies move
    np.testing.assert_allclose(r.inverse_dynamics_batch(Q, QD, QDD), full_rnea(), rtol=0, atol=1e-9)
    before = r.inverse_dynamics_batch(Q, QD, QDD)
    jid = r.model.getJointId(r.joint_names[-1])
    r.model.appendBodyToJoint(jid, pin.Inertia(3.0, np.array([0.0, 0.0, 0.1]), np.eye(3) * 1e-2), pin.SE3.Identity())
    after = r.inverse_dynamics_batch(Q, QD, QDD)
    np.testing.assert_allclose(after, full_rnea(), rtol=0, atol=1e-9)
    assert np.abs(after - before).max() > 1.0  # 3 kg at the flange: the cache did not go stale
