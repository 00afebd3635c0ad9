name: panda
description: Franka Emika Panda, 7-DOF, fingers held open (example-robot-data)
urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
group: arm
tip: panda_hand
fixed_joints: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.04}
# Franka datasheet (Panda "Robot and interface specifications"), qdd_max per joint [rad/s^2]
acceleration_limits:
  {panda_joint1: 15.0, panda_joint2: 7.5, panda_joint3: 10.0, panda_joint4: 12.5,
   panda_joint5: 15.0, panda_joint6: 20.0, panda_joint7: 20.0}
# Franka datasheet, jerk limits per joint [rad/s^3] (used by --jerk)
jerk_limits:
  {panda_joint1: 7500.0, panda_joint2: 3750.0, panda_joint3: 5000.0, panda_joint4: 6250.0,
   panda_joint5: 7500.0, panda_joint6: 10000.0, panda_joint7: 10000.0}
named_states:
  ready: {panda_joint1: 0.0, panda_joint2: -0.785, panda_joint3: 0.0, panda_joint4: -2.356,
          panda_joint5: 0.0, panda_joint6: 1.571, panda_joint7: 0.785}
home: ready
