# A 2-joint slice of the Panda for grid search and C-space pictures: only panda_joint1 and
# panda_joint2 move (planner param `joints`); the others stay at the ready pose.
# `manipplan cspace scenes/panda_cspace_pillar.yaml --joints panda_joint1,panda_joint2 --png c.png`
name: panda_cspace_pillar
description: >
  Panda swings its shoulder (joints 1 and 2 only) from the ready pose to its left, around a
  pillar and a box on the floor; the other joints keep the ready values.
robot: panda
start: ready
goal:
  panda_joint1: 2.4
  panda_joint2: 0.1
  panda_joint3: 0.0
  panda_joint4: -2.356
  panda_joint5: 0.0
  panda_joint6: 1.571
  panda_joint7: 0.785
obstacles:
  - name: pillar
    type: cylinder
    radius: 0.1
    length: 1.2
    pose: {position: [0.35, 0.38, 0.6]}
  - name: floor_box
    type: box
    size: [0.3, 0.3, 0.3]
    pose: {position: [-0.05, 0.62, 0.15]}
planner:
  name: GridAstar
  time_limit: 5.0
  params: {joints: "panda_joint1,panda_joint2"}
