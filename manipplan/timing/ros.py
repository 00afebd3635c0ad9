"""A timed trajectory as a ``moveit_msgs/RobotTrajectory`` (plain dict / YAML).

The layout is the ROS 2 message's field for field, so the YAML loads with the usual message
conventions (``ros2 topic pub``/``ros2 action send_goal`` YAML, rosidl ``set_message_fields``)::

    joint_trajectory:
      header: {stamp: {sec: 0, nanosec: 0}, frame_id: panda_link0}
      joint_names: [panda_joint1, ...]
      points:
      - positions: [...]          # [rad] (or [m] for prismatic joints)
        velocities: [...]         # [rad/s]
        accelerations: [...]      # [rad/s^2]
        effort: []
        time_from_start: {sec: 0, nanosec: 10000000}
    multi_dof_joint_trajectory: {header: ..., joint_names: [], points: []}

``time_from_start`` is strictly increasing (nanosecond rounding never merges two samples). How to
send it to a ros2_control ``joint_trajectory_controller``: docs/ros.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from manipplan.errors import TimingError
from manipplan.timing.trajectory import _uniform_times

__all__ = ["to_ros_trajectory", "write_ros_trajectory"]


def _stamp(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def to_ros_trajectory(
    traj: Any, *, rate_hz: float = 100.0, frame_id: str = "", joint_names: Any = None
) -> dict[str, Any]:
    """``traj`` (anything with ``duration``, ``joint_names`` and ``sample(t)``; or a pipeline
    ``Outcome``) sampled at ``rate_hz`` from 0 to ``duration`` inclusive, as a RobotTrajectory dict."""
    if hasattr(traj, "trajectory") and hasattr(traj, "problem"):  # a pipeline Outcome
        if traj.trajectory is None:
            raise TimingError(
                f"no trajectory to export ({traj.status.value}): only a solved plan has one"
            )
        robot = traj.problem.robot
        if not frame_id and getattr(robot, "link_names", None):
            frame_id = robot.link_names[0]  # the planning frame: the URDF's root link
        traj = traj.trajectory
    names = [str(n) for n in (joint_names if joint_names is not None else traj.joint_names)]
    if len(names) != len(traj.joint_names):
        raise TimingError(f"joint_names has {len(names)} names for {len(traj.joint_names)} joints")
    t = _uniform_times(float(traj.duration), rate_hz)
    ns = np.round(t * 1e9).astype(np.int64)
    keep = np.concatenate([[True], np.diff(ns) > 0])  # strictly increasing after rounding
    t = t[keep]
    q, qd, qdd = traj.sample(t)
    points = [
        {
            "positions": [float(x) for x in q[i]],
            "velocities": [float(x) for x in qd[i]],
            "accelerations": [float(x) for x in qdd[i]],
            "effort": [],
            "time_from_start": _stamp(float(t[i])),
        }
        for i in range(len(t))
    ]
    def header() -> dict[str, Any]:
        return {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id}

    return {
        "joint_trajectory": {"header": header(), "joint_names": names, "points": points},
        "multi_dof_joint_trajectory": {"header": header(), "joint_names": [], "points": []},
    }


def write_ros_trajectory(
    traj: Any, path: str | Path, *, rate_hz: float = 100.0, frame_id: str = ""
) -> Path:
    """Write :func:`to_ros_trajectory` as YAML (whole or not at all)."""
    import yaml

    from manipplan.fileio import atomic_write

    doc = to_ros_trajectory(traj, rate_hz=rate_hz, frame_id=frame_id)
    return atomic_write(path, yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=1000))
