# A planar 3R arm (robots/planar_3r.yaml) reaching into a slot between two shelf boards:
# 3 joints, so grid search runs on a 48 x 48 x 48 (26-connected) grid; link3 can also hit link1.
name: planar_3r_shelf
description: >
  Planar 3R arm from a pose on its right into the slot between two boards on its left; the wrist
  must fold to pass the lower board's edge.
robot: planar_3r
start: {joint1: -0.4, joint2: 0.6, joint3: 0.6}
goal: {joint1: 2.7, joint2: 0.3, joint3: -0.5}
obstacles:
  - name: board_low
    type: box
    size: [0.5, 0.05, 0.3]
    pose: {position: [-0.75, -0.05, 0.0]}
  - name: board_high
    type: box
    size: [0.5, 0.05, 0.3]
    pose: {position: [-0.75, 0.45, 0.0]}
  - name: post
    type: box
    size: [0.12, 0.12, 0.3]
    pose: {position: [0.2, 0.62, 0.0]}
planner:
  name: GridAstar
  time_limit: 10.0
