# xArm7 reaches horizontally into a shelf compartment.
name: xarm7_shelf
description: >
  xArm7 from a tool-down pose in front of it into the middle compartment of a shelf standing
  0.58 m in front of the robot, flange pointing forward.
robot: xarm7
start: {joint1: 0.0, joint2: -0.3, joint3: 0.0, joint4: 0.9, joint5: 0.0, joint6: 1.2, joint7: 0.0}
goal: {joint1: 0.0, joint2: 0.706, joint3: 0.0, joint4: 1.731, joint5: 0.0, joint6: -0.547, joint7: 0.0}
obstacles:
  - {name: shelf_back,  type: box, size: [0.02, 0.82, 0.90], pose: {position: [0.91, 0.0, 0.45]}}
  - {name: shelf_left,  type: box, size: [0.34, 0.02, 0.90], pose: {position: [0.75, 0.40, 0.45]}}
  - {name: shelf_right, type: box, size: [0.34, 0.02, 0.90], pose: {position: [0.75, -0.40, 0.45]}}
  - {name: board_low,   type: box, size: [0.34, 0.78, 0.02], pose: {position: [0.75, 0.0, 0.23]}}
  - {name: board_mid,   type: box, size: [0.34, 0.78, 0.02], pose: {position: [0.75, 0.0, 0.57]}}
  - {name: board_top,   type: box, size: [0.34, 0.78, 0.02], pose: {position: [0.75, 0.0, 0.89]}}
planner: {name: RRTConnect, time_limit: 5.0, seed: 0}
