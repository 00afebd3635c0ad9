name: kinova
description: Kinova JACO2 gen2 j2s6s200, 6-DOF; joints 1, 4 and 6 are continuous (example-robot-data)
urdf: package://example-robot-data/robots/kinova_description/robots/kinova.urdf
srdf: package://example-robot-data/robots/kinova_description/srdf/kinova.srdf
group: end_effector
tip: j2s6s200_end_effector
# Kinova gen2 has no published joint acceleration limits; conservative [rad/s^2]
default_acceleration_limit: 2.0
home: ready
named_states:
  # the SRDF's arm_up puts joint 3 at -1.57, outside this URDF's [0.33, 5.95]
  ready: {j2s6s200_joint_1: 0.0, j2s6s200_joint_2: 2.9, j2s6s200_joint_3: 1.3,
          j2s6s200_joint_4: 0.0, j2s6s200_joint_5: 2.0, j2s6s200_joint_6: 0.0}
