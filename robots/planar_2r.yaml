name: planar_2r
description: planar 2R arm in the xy plane (box links 0.5 + 0.4 m); joint1 continuous, for C-space grids and pictures
urdf: urdf/planar_2r.urdf
joints: [joint1, joint2]
tip: tool
# a toy arm: no datasheet; moderate limits [rad/s^2]
default_acceleration_limit: 4.0
named_states:
  ready: {joint1: 0.0, joint2: 0.5}
  folded: {joint1: 0.0, joint2: 2.5}
home: ready
