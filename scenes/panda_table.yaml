# The bundled demo: the Panda reaches from its ready pose over a table, past a divider,
# to the far side of the table.
name: panda_table
description: >
  Panda from the ready pose to a low grasp pose on the left half of a table, on the other
  side of a divider standing on the table; a crate stands on the right half.
robot: panda
start: ready
goal:
  panda_joint1: 0.827
  panda_joint2: 0.462
  panda_joint3: 0.013
  panda_joint4: -1.663
  panda_joint5: -0.007
  panda_joint6: 2.125
  panda_joint7: 0.827
obstacles:
  - name: table_top
    type: box
    size: [0.7, 1.4, 0.04]          # full extents [m]
    pose: {position: [0.65, 0.0, 0.13]}   # top surface at z = 0.15
  - name: divider
    type: box
    size: [0.5, 0.04, 0.30]
    pose: {position: [0.6, 0.2, 0.30]}    # stands on the table, top at z = 0.45
  - name: crate
    type: box
    size: [0.2, 0.2, 0.15]
    pose: {position: [0.6, -0.35, 0.225], rpy: [0.0, 0.0, 0.3]}
planner:
  name: RRTConnect
  time_limit: 2.0
  seed: 1
limits:
  velocity_scaling: 0.8
  acceleration_scaling: 0.5
