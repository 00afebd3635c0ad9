name: ur5
description: Universal Robots UR5 (CB3), 6-DOF (example-robot-data ur5_robot.urdf)
urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
srdf: package://example-robot-data/robots/ur_description/srdf/ur5.srdf
chain: {base: base_link, tip: tool0}
tip: tool0
# UR publishes no per-joint acceleration limits; a conservative value for all joints [rad/s^2]
default_acceleration_limit: 8.0
named_states:
  ready: {shoulder_pan_joint: 0.0, shoulder_lift_joint: -1.5708, elbow_joint: 1.5708,
          wrist_1_joint: -1.5708, wrist_2_joint: -1.5708, wrist_3_joint: 0.0}
  zero: {shoulder_pan_joint: 0.0, shoulder_lift_joint: 0.0, elbow_joint: 0.0,
         wrist_1_joint: 0.0, wrist_2_joint: 0.0, wrist_3_joint: 0.0}
home: ready
