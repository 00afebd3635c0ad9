"""RNEA outside manipplan: a fresh Pinocchio model of the robot's URDF, effort limits read from
the URDF XML. Shared by scripts/check_torque.py and scripts/bench_jerk_mbm.py (the test suite has
its own copy in tests/test_torque_jerk.py)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np


class IndependentDynamics:
    def __init__(self, robot) -> None:  # noqa: ANN001
        import pinocchio as pin

        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(robot.urdf_path))
        self.data = self.model.createData()
        root = ET.parse(robot.urdf_path).getroot()
        effort = {j.get("name"): float(j.find("limit").get("effort"))
                  for j in root.iter("joint") if j.find("limit") is not None and j.get("type") != "fixed"}
        self.names = list(robot.joint_names)
        self.effort = np.array([effort[n] for n in self.names])
        self.q0 = pin.neutral(self.model)
        for name, value in robot.fixed_values.items():
            self.q0[self.model.joints[self.model.getJointId(name)].idx_q] = value
        self.iq = [self.model.joints[self.model.getJointId(n)].idx_q for n in self.names]
        self.iv = [self.model.joints[self.model.getJointId(n)].idx_v for n in self.names]

    def worst_pct(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[float, str]:
        """Worst |tau| / effort over the samples [%] and the joint."""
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
