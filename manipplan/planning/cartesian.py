"""Straight-line Cartesian motion (LIN): the tool moves on a line (position) with a slerp
(orientation) from its start pose to the goal pose.

Each step solves IK seeded with the previous solution (no restarts, so the branch is kept) and
is accepted only if the joints move continuously: no joint moves more than
``max_joint_step`` [rad] and the joint-space step is at most ``jump_factor`` times the mean
step so far (MoveIt's jump threshold). Failed steps are halved up to ``max_halvings`` times.
The joint path is then collision-checked densely like any planner's path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..robot import Robot


@dataclass(frozen=True, kw_only=True)
class LinOptions:
    max_translation_step: float = 0.005  # [m]
    max_rotation_step: float = 0.02  # [rad]
    max_joint_step: float = 0.1  # [rad] per step, any joint
    jump_factor: float = 5.0
    max_halvings: int = 6
    position_tolerance: float = 1e-4  # [m]
    orientation_tolerance: float = 1e-3  # [rad]


@dataclass
class LinResult:
    ok: bool
    path: np.ndarray | None
    reason: str = ""
    fraction: float = 0.0  # how much of the line was achieved


def _interp(T0: np.ndarray, T1: np.ndarray, s: float) -> np.ndarray:
    import pinocchio as pin

    M0, M1 = pin.SE3(T0[:3, :3], T0[:3, 3]), pin.SE3(T1[:3, :3], T1[:3, 3])
    q0, q1 = pin.Quaternion(M0.rotation), pin.Quaternion(M1.rotation)
    R = q0.slerp(s, q1).toRotationMatrix()
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = (1 - s) * T0[:3, 3] + s * T1[:3, 3]
    return T


def plan_lin(robot: Robot, q_start: np.ndarray, T_goal: np.ndarray, *, frame: str | None = None,
             options: LinOptions | None = None) -> LinResult:
    """Joint path following the straight line from FK(q_start) to ``T_goal``."""
    import pinocchio as pin

    from ..ik import IKOptions, solve_ik

    o = options or LinOptions()
    T0 = robot.fk(q_start, frame)
    dp = float(np.linalg.norm(T_goal[:3, 3] - T0[:3, 3]))
    dr = float(np.linalg.norm(pin.log3(T0[:3, :3].T @ T_goal[:3, :3])))
    n = max(1, math.ceil(max(dp / o.max_translation_step, dr / o.max_rotation_step)))
    ik_opts = IKOptions(position_tolerance=o.position_tolerance, orientation_tolerance=o.orientation_tolerance,
                        max_attempts=1, max_iterations=60, max_step=o.max_joint_step)
    path = [np.asarray(q_start, dtype=float)]
    s, ds = 0.0, 1.0 / n
    steps: list[float] = []
    halvings = 0
    while s < 1.0 - 1e-12:
        s_next = min(1.0, s + ds)
        T = _interp(T0, T_goal, s_next)
        res = solve_ik(robot, T, frame=frame, q_seed=path[-1], rng=0, options=ik_opts)
        reason = ""
        if not res.success or res.q is None:
            reason = f"IK fails at {100 * s_next:.1f}% of the line ({res.describe()})"
        else:
            step = np.abs(robot.distance(path[-1], res.q))
            big = float(step.max())
            mean = float(np.mean(steps)) if steps else None
            if big > o.max_joint_step:
                j = robot.joint_names[int(np.argmax(step))]
                reason = f"joint {j} jumps {big:.3f} rad at {100 * s_next:.1f}% of the line (max {o.max_joint_step} per step)"
            elif mean is not None and float(np.linalg.norm(step)) > o.jump_factor * max(mean, 1e-6) * (ds * n):
                reason = f"joint-space jump at {100 * s_next:.1f}% of the line (branch switch or singularity)"
        if reason:
            if halvings < o.max_halvings:
                ds *= 0.5
                halvings += 1
                continue
            return LinResult(False, None, reason, s)
        q = res.q
        steps.append(float(np.linalg.norm(robot.distance(path[-1], q))) / max(ds * n, 1e-12))
        path.append(q)
        s = s_next
        if halvings:
            halvings = max(0, halvings - 1)
            ds = min(1.0 / n, ds * 2)
    return LinResult(True, np.array(path), "", 1.0)
