# Only the second IK solution of the pregrasp pose lets the approach line through: with the
# elbow up (the solution nearer the start), link2 sweeps into the post while the tool goes out.
name: task_second_ik
robot: planar_3r
start: {joint1: 0.95, joint2: -1.6, joint3: 0.6}
obstacles:
  - {name: post, type: sphere, radius: 0.015, pose: {position: [0.4535, 0.175, 0.0]}}
planner: {name: RRTConnect, time_limit: 2.0, seed: 0}
stages:
  - {type: move, name: pregrasp, pose: {position: [0.7, 0.0, 0.0], rpy: [0, 0, 0]}}
  - {type: lin, name: approach, by: [0.15, 0, 0]}
