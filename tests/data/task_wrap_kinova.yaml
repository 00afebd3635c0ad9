# kinova j2s6s200 (continuous joint_1): 3.0 -> -3.0 goes the short way past +pi, then -3.0 -> -2.5
name: wrap
robot: kinova
start: {j2s6s200_joint_1: 3.0, j2s6s200_joint_2: 2.9, j2s6s200_joint_3: 1.3, j2s6s200_joint_4: 0.0, j2s6s200_joint_5: 2.0, j2s6s200_joint_6: 0.0}
planner: {name: RRTConnect, time_limit: 2.0, seed: 0}
stages:
  - {type: move, name: a, goal: [-3.0, 2.9, 1.3, 0.0, 2.0, 0.0]}
  - {type: move, name: b, goal: [-2.5, 2.9, 1.3, 0.0, 2.0, 0.0]}
