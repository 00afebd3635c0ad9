# No path exists: two posts close to the shoulder stop link1 on both sides, so the torus
# C-space falls into two pieces and the goal is in the other one. Grid search expands every
# reachable cell and reports "approximate" with "no path in the C-space grid at this
# resolution" (not a timeout); exit code 1.
name: planar_2r_blocked
description: >
  Planar 2R arm fenced in between two posts next to its shoulder; the goal is on the far side.
robot: planar_2r
start: {joint1: 0.0, joint2: 0.5}
goal: {joint1: 2.6, joint2: -0.5}
obstacles:
  - name: post_left
    type: box
    size: [0.1, 0.1, 0.3]
    pose: {position: [0.16, 0.25, 0.0]}
  - name: post_right
    type: box
    size: [0.1, 0.1, 0.3]
    pose: {position: [0.05, -0.3, 0.0]}
planner:
  name: GridAstar
  time_limit: 5.0
