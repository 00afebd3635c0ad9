# Panda reaches into a cage-like box on a table through its front opening.
name: panda_cage
description: >
  A box cage (back, side walls, roof, two front posts and a front lintel) on a table; the hand,
  pointing forward, reaches into the cage through the opening between the posts.
robot: panda
start: ready
goal: {panda_joint1: 0.0, panda_joint2: 0.7, panda_joint3: 0.0, panda_joint4: -1.5,
       panda_joint5: 0.0, panda_joint6: 3.7, panda_joint7: 0.785}   # hand tcp ≈ (0.84, 0, 0.44)
obstacles:
  - {name: table,      type: box, size: [0.70, 1.20, 0.04], pose: {position: [0.85, 0.0, 0.23]}}
  - {name: cage_back,  type: box, size: [0.02, 0.52, 0.40], pose: {position: [1.01, 0.0, 0.45]}}
  - {name: cage_left,  type: box, size: [0.42, 0.02, 0.40], pose: {position: [0.80, 0.26, 0.45]}}
  - {name: cage_right, type: box, size: [0.42, 0.02, 0.40], pose: {position: [0.80, -0.26, 0.45]}}
  - {name: cage_roof,  type: box, size: [0.44, 0.54, 0.02], pose: {position: [0.80, 0.0, 0.66]}}
  - {name: post_left,  type: box, size: [0.03, 0.05, 0.40], pose: {position: [0.595, 0.225, 0.45]}}
  - {name: post_right, type: box, size: [0.03, 0.05, 0.40], pose: {position: [0.595, -0.225, 0.45]}}
  - {name: lintel,     type: box, size: [0.03, 0.50, 0.04], pose: {position: [0.595, 0.0, 0.63]}}
planner: {name: RRTConnect, time_limit: 5.0, seed: 0}
