# Panda threads its hand and wrist through a window in a wall: a narrow passage in C-space.
name: panda_narrow_passage
description: >
  A wall 0.55 m in front of the robot with a 0.30 m x 0.30 m window centred at (y=0, z=0.45);
  the goal puts the hand through the window, pointing forward.
robot: panda
start: ready
goal: {panda_joint1: 0.0, panda_joint2: 0.7, panda_joint3: 0.0, panda_joint4: -1.5,
       panda_joint5: 0.0, panda_joint6: 3.7, panda_joint7: 0.785}   # hand tcp ≈ (0.84, 0, 0.44)
obstacles:
  # the wall is 4 boxes around the window (x in [0.53, 0.57])
  - {name: wall_left,   type: box, size: [0.04, 0.55, 1.20], pose: {position: [0.55, 0.425, 0.60]}}
  - {name: wall_right,  type: box, size: [0.04, 0.55, 1.20], pose: {position: [0.55, -0.425, 0.60]}}
  - {name: wall_below,  type: box, size: [0.04, 0.30, 0.30], pose: {position: [0.55, 0.0, 0.15]}}
  - {name: wall_above,  type: box, size: [0.04, 0.30, 0.60], pose: {position: [0.55, 0.0, 0.90]}}
planner: {name: RRTConnect, time_limit: 10.0, seed: 0}
