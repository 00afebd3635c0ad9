# Panda reaches horizontally into the middle compartment of a shelf in front of it.
name: panda_shelf
description: >
  From the ready pose, put the hand (pointing forward, fingers horizontal) into the middle
  compartment of a three-board shelf standing 0.62 m in front of the robot.
robot: panda
start: ready
goal: {panda_joint1: 0.0, panda_joint2: 0.6, panda_joint3: 0.0, panda_joint4: -1.3,
       panda_joint5: 0.0, panda_joint6: 3.4, panda_joint7: 0.785}   # hand tcp ≈ (0.85, 0, 0.57)
obstacles:
  - {name: shelf_back,  type: box, size: [0.02, 0.92, 1.10], pose: {position: [1.01, 0.0, 0.55]}}
  - {name: shelf_left,  type: box, size: [0.40, 0.02, 1.10], pose: {position: [0.82, 0.45, 0.55]}}
  - {name: shelf_right, type: box, size: [0.40, 0.02, 1.10], pose: {position: [0.82, -0.45, 0.55]}}
  - {name: board_low,   type: box, size: [0.40, 0.88, 0.02], pose: {position: [0.82, 0.0, 0.40]}}
  - {name: board_mid,   type: box, size: [0.40, 0.88, 0.02], pose: {position: [0.82, 0.0, 0.74]}}
  - {name: board_top,   type: box, size: [0.40, 0.88, 0.02], pose: {position: [0.82, 0.0, 1.09]}}
  - {name: jar, type: cylinder, radius: 0.04, length: 0.16, pose: {position: [0.86, 0.30, 0.49]}}
planner: {name: RRTConnect, time_limit: 5.0, seed: 0}
