# Carry a cup upright: the hand's z axis stays pointing down (the cup, held in the gripper,
# stays vertical) within 0.05 rad while moving around a post. Planned on the constraint
# manifold (OMPL ProjectedStateSpace).
name: panda_upright_cup
description: Move a held cup sideways around a post, keeping it upright.
robot: panda
start: ready
goal: {panda_joint1: 0.097, panda_joint2: -0.334, panda_joint3: 0.703, panda_joint4: -2.318,
       panda_joint5: 0.241, panda_joint6: 2.047, panda_joint7: 1.445}
attached:
  - {name: cup, link: panda_hand, type: cylinder, radius: 0.035, length: 0.09,
     pose: {position: [0.0, 0.0, 0.16]}, touch_links: [panda_leftfinger, panda_rightfinger]}
obstacles:
  - {name: table, type: box, size: [0.6, 1.2, 0.04], pose: {position: [0.6, 0.0, 0.1]}}
  - {name: post, type: box, size: [0.1, 0.05, 0.3], pose: {position: [0.35, 0.17, 0.45]}}
constraints:
  - {type: orientation, frame: panda_hand, axis: [0, 0, 1], direction: [0, 0, -1], tolerance: 0.05}
planner: {name: RRTConnect, time_limit: 5.0, seed: 0}
