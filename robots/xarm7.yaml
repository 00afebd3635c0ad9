name: xarm7
description: UFactory xArm7, 7-DOF (example-robot-data)
urdf: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
srdf: package://example-robot-data/robots/xarm_description/srdf/xarm7.srdf
group: xarm7
tip: link_eef
# UFactory xArm7 max joint acceleration (user manual: 1145 deg/s^2 ~ 20 rad/s^2); conservative 10
default_acceleration_limit: 10.0
named_states:
  ready: {joint1: 0.0, joint2: -0.3, joint3: 0.0, joint4: 1.0, joint5: 0.0, joint6: 1.3, joint7: 0.0}
home: ready
