name: z1
description: Unitree Z1, 6-DOF arm; gripper joint held closed (example-robot-data)
urdf: package://example-robot-data/robots/z1_description/urdf/z1.urdf
srdf: package://example-robot-data/robots/z1_description/srdf/z1.srdf
joints: [joint1, joint2, joint3, joint4, joint5, joint6]
tip: gripperStator
fixed_joints: {jointGripper: 0.0}
default_acceleration_limit: 10.0
named_states:
  ready: {joint1: 0.0, joint2: 1.0, joint3: -1.0, joint4: 0.0, joint5: 0.0, joint6: 0.0}
home: ready
