name: planar_3r
description: planar 3R arm in the xy plane (box links 0.5 + 0.4 + 0.3 m, link3 can hit link1); joint1 continuous
urdf: urdf/planar_3r.urdf
joints: [joint1, joint2, joint3]
tip: tool
# a toy arm: no datasheet; moderate limits [rad/s^2]
default_acceleration_limit: 4.0
named_states:
  ready: {joint1: 0.0, joint2: 0.5, joint3: 0.5}
home: ready
