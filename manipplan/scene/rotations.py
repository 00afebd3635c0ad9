"""Rotations for scene poses, computed by Pinocchio (imported on first use, not at import).

Quaternions are stored ``(x, y, z, w)`` as in ROS/MoveIt messages; Pinocchio's
``Quaternion(w, x, y, z)`` constructor takes them scalar first.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .model import Pose


def _pin():  # noqa: ANN202
    import pinocchio as pin

    return pin


def quat_xyzw_to_matrix(q: Sequence[float]) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = (float(c) for c in q)
    return np.array(_pin().Quaternion(w, x, y, z).normalized().toRotationMatrix())


def matrix_to_quat_xyzw(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a 3x3 rotation matrix."""
    quat = _pin().Quaternion(np.asarray(R, dtype=float))
    return (float(quat.x), float(quat.y), float(quat.z), float(quat.w))


def rpy_to_quat_xyzw(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Fixed-axis XYZ roll-pitch-yaw [rad] → unit quaternion ``(x, y, z, w)``:
    ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (the URDF ``rpy`` convention, Pinocchio's ``rpyToMatrix``)."""
    return matrix_to_quat_xyzw(_pin().rpy.rpyToMatrix(float(roll), float(pitch), float(yaw)))


def quat_multiply_xyzw(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product ``a * b`` of quaternions stored ``(x, y, z, w)`` (rotate by b, then a)."""
    pin = _pin()
    qa = pin.Quaternion(float(a[3]), float(a[0]), float(a[1]), float(a[2]))
    qb = pin.Quaternion(float(b[3]), float(b[0]), float(b[1]), float(b[2]))
    c = qa * qb
    return (float(c.x), float(c.y), float(c.z), float(c.w))


def compose_poses(a: Pose, b: Pose) -> Pose:
    """``a ∘ b``: the pose ``b`` (given in frame ``a``) expressed in ``a``'s parent frame."""
    from .model import Pose

    p = np.asarray(a.position) + a.rotation @ np.asarray(b.position)
    return Pose((float(p[0]), float(p[1]), float(p[2])), quat_multiply_xyzw(a.quat_xyzw, b.quat_xyzw))
