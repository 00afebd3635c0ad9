# UR5 moves its tool over a table from one side of a tall box to the other.
name: ur5_table
description: >
  UR5 from a tool-down home pose to a low pose on the right half of the table, behind a tall
  box standing on the table.
robot: ur5
start: {shoulder_pan_joint: 0.0, shoulder_lift_joint: -1.57, elbow_joint: 1.57,
        wrist_1_joint: -1.57, wrist_2_joint: -1.57, wrist_3_joint: 0.0}   # tool0 ≈ (0.49, 0.11, 0.43)
goal: [-1.0, -1.2, 1.9, -2.27, -1.57, -1.0]   # group order; tool0 ≈ (0.39, -0.40, 0.15)
obstacles:
  - {name: table,  type: box, size: [0.70, 1.40, 0.04], pose: {position: [0.60, 0.0, -0.02]}}
  - {name: tall_box, type: box, size: [0.16, 0.15, 0.40], pose: {position: [0.50, -0.17, 0.20]}}
  - {name: bin, type: cylinder, radius: 0.08, length: 0.20, pose: {position: [0.70, 0.35, 0.10]}}
planner: {name: RRTConnect, time_limit: 5.0, seed: 0}
limits: {velocity_scaling: 0.5, acceleration_scaling: 0.5}
