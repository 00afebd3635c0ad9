"""The joints of a robot model, read for :class:`manipplan.robot.Robot`: the URDF's mimic
couplings, one group joint's kind and limits (URDF, then the robot config), and the joint names a
config's limit tables may use."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import RobotError
from .registry import RobotSpec
from .robot_files import DEFAULT_ACCELERATION_LIMIT
from .robot_types import JointInfo, _choices


def mimic_joints(model: Any, mimic: Mapping[str, tuple[str, float, float]],
                 urdf_path: Path) -> dict[str, tuple[str, float, float]]:
    """The URDF's mimic joints the model keeps: follower -> (leader, multiplier, offset).

    A leader must be a movable joint that mimics nothing; both must be 1-coordinate joints."""
    out: dict[str, tuple[str, float, float]] = {}
    for f_, (leader, mult, off) in mimic.items():
        if not model.existJointName(f_):
            continue
        if not model.existJointName(leader):
            raise RobotError(f"URDF {urdf_path}: joint {f_!r} mimics {leader!r}, which is not a movable joint")
        if leader in mimic:
            raise RobotError(f"URDF {urdf_path}: joint {f_!r} mimics {leader!r}, itself a mimic joint; "
                             "mimic the leading joint directly")
        for n_ in (f_, leader):
            if model.joints[model.getJointId(n_)].nq != 1:
                raise RobotError(f"URDF {urdf_path}: mimic joint {f_!r}: only revolute/prismatic joints "
                                 f"with bounds can mimic or be mimicked ({n_!r} is not)")
        out[f_] = (leader, mult, off)
    return out


def joint_info(model: Any, spec: RobotSpec, jn: str) -> tuple[JointInfo, bool]:
    """Group joint ``jn``: its kind, position limits (unbounded ones are continuous), velocity
    limit (config, else URDF), acceleration limit (config, else the default) and effort limit;
    with whether its acceleration limit is the built-in default."""
    jm = model.joints[model.getJointId(jn)]
    iq, iv = jm.idx_q, jm.idx_v
    short = jm.shortname()
    if jm.nq == 2 and jm.nv == 1:
        kind, lo, hi = "continuous", -math.pi, math.pi
    elif jm.nq == 1 and jm.nv == 1:
        kind = "prismatic" if "Prismatic" in short or short.startswith("JointModelP") else "revolute"
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > 1e6:
            kind, lo, hi = "continuous", -math.pi, math.pi
    else:
        raise RobotError(
            f"robot {spec.name!r}: joint {jn!r} ({short}) has {jm.nq} position / {jm.nv} velocity "
            "coordinates; only 1-DOF revolute, continuous and prismatic joints can be planned"
        )
    vel = spec.velocity_limits.get(jn, float(model.velocityLimit[iv]))
    if not math.isfinite(vel) or vel <= 0:
        raise RobotError(
            f"robot {spec.name!r}: joint {jn!r} has no usable velocity limit in the URDF ({vel}); "
            "set velocity_limits in the robot config"
        )
    acc = spec.acceleration_limits.get(jn, spec.default_acceleration_limit or DEFAULT_ACCELERATION_LIMIT)
    defaulted = jn not in spec.acceleration_limits and spec.default_acceleration_limit is None
    eff = float(model.effortLimit[iv])
    return JointInfo(jn, kind, lo, hi, float(vel), float(acc), eff, iq, iv), defaulted


def check_limit_names(spec: RobotSpec, key: str, names: Mapping[str, float], movable: list[str]) -> None:
    """A robot config's limit table (``acceleration_limits``, ``jerk_limits``) names only
    movable joints."""
    unknown = set(names) - set(movable)
    if unknown:
        j = sorted(unknown)[0]
        raise RobotError(f"robot {spec.name!r}: {key} names {j!r}, not a movable joint." + _choices(j, movable))
