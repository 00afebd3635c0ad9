"""The compiled forward kinematics' tables of a robot (parents, constant placements, joint types
and axes, the planned-joint index of each joint), shared by the numba kernels
(:mod:`manipplan.collision._kernels`) and the compiled checker (:mod:`manipplan.collision.native`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import BackendNotFound

if TYPE_CHECKING:
    from ..robot import Robot


def kinematic_arrays(robot: Robot) -> tuple[np.ndarray, ...]:
    """Kernel FK tables: parents, constant placements, joint type/axis, group index per joint."""
    if getattr(robot, "mimic_of_group", None):
        raise BackendNotFound(f"mimic joints {', '.join(robot.mimic_of_group)} follow planned joints; the "
                              "compiled FK holds non-group joints fixed")
    return model_kinematic_arrays(robot.model, robot.joint_names, robot.to_pin(robot.home))


def model_kinematic_arrays(model: Any, joint_names: Sequence[str], q_ref: np.ndarray) -> tuple[np.ndarray, ...]:  # noqa: ANN401
    """:func:`kinematic_arrays` of a Pinocchio ``model`` whose planned joints are ``joint_names``
    (the group order), the other joints held fixed at their values in ``q_ref`` (the model's
    configuration vector), e.g. a model with the held joints locked (``pin.buildReducedModel``)."""
    import pinocchio as pin

    data = model.createData()
    pin.forwardKinematics(model, data, q_ref)
    nj = model.njoints
    parents = np.array(model.parents, dtype=np.int64)
    jplace = np.zeros((nj, 4, 4))
    jplace[0] = np.eye(4)
    jtype = np.zeros(nj, dtype=np.int64)
    jaxis = np.zeros((nj, 3))
    jq = np.zeros(nj, dtype=np.int64)
    group = {model.getJointId(n): i for i, n in enumerate(joint_names)}
    for j in range(1, nj):
        if j in group:
            S = np.asarray(data.joints[j].S).reshape(6, -1)[:, 0]
            lin, ang = S[:3], S[3:]
            if np.linalg.norm(ang) > 0.5:
                jtype[j], jaxis[j] = 1, ang / np.linalg.norm(ang)
                if np.linalg.norm(lin) > 1e-9:
                    raise BackendNotFound(f"joint {model.names[j]}: helical joints are not supported by the fast checker")
            else:
                jtype[j], jaxis[j] = 2, lin / np.linalg.norm(lin)
            jplace[j] = model.jointPlacements[j].homogeneous
            jq[j] = group[j]
        else:  # held fixed: the whole parent->joint transform is constant
            jplace[j] = data.liMi[j].homogeneous
    return parents, jplace, jtype, jaxis, jq
