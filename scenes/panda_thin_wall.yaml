# Tunnelling demo: a 1.5 mm sheet that fixed-resolution checking steps over.
#
# The arm is stretched out (fingertips ~0.94 m from the base axis) and only panda_joint1 moves,
# from -0.3 to +0.3 rad: the fingertips sweep ~9.4 mm per 0.01 rad. The sheet stands upright
# beside that sweep, perpendicular to it, its inner edge 1.5 mm inside the circle the fingertips
# trace. Between two consecutive 0.01-rad samples (around joint1 = 0.00475) a fingertip corner
# cuts 1.5 mm deep through the sheet, yet every sample clears it by more than 1 mm, so
# paths.validate_path at 0.01 rad (and the planner's 0.03 rad) accepts the straight segment
# start -> goal; the certified check (manipplan.collision.certified) refuses it.
name: panda_thin_wall
description: >
  Panda swings its stretched-out arm about joint 1 past a thin upright sheet (1.5 mm thick) that
  its fingertips clip between two sampled configurations.
robot: panda
start:
  panda_joint1: -0.3
  panda_joint2: 0.9
  panda_joint3: 0.0
  panda_joint4: -0.9
  panda_joint5: 0.0
  panda_joint6: 2.5
  panda_joint7: 0.0
goal:
  panda_joint1: 0.3
  panda_joint2: 0.9
  panda_joint3: 0.0
  panda_joint4: -0.9
  panda_joint5: 0.0
  panda_joint6: 2.5
  panda_joint7: 0.0
obstacles:
  - name: thin_wall
    type: box
    size: [0.15, 0.0015, 0.2]   # 15 cm radially, 1.5 mm thick (tangential), 20 cm tall
    pose: {position: [1.00867, -0.03062, 0.37553], rpy: [0.0, 0.0, -0.030347]}
planner:
  name: RRTConnect
  time_limit: 2.0
  seed: 1
