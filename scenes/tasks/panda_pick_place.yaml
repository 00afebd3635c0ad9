# Panda picks a box from a table and puts it on the low board of a shelf on its left.
name: panda_pick_place
description: >
  From the ready pose: above the box (top-down grasp relative to the box), approach 10 cm along
  the tool z, close the fingers, attach, lift 12 cm, carry the box past a post to the front of a
  shelf, slide it in, lower it onto the board, open, detach, retreat and go back to ready.
robot: panda
start: ready
tool: panda_hand_tcp            # pose goals and lines move the TCP between the fingers
obstacles:
  - {name: table, type: box, size: [0.50, 0.80, 0.04], pose: {position: [0.55, -0.10, 0.18]}}   # top at z = 0.20
  - {name: box, type: box, size: [0.05, 0.05, 0.10], pose: {position: [0.50, -0.25, 0.25]}}     # stands on the table
  - {name: post, type: cylinder, radius: 0.04, length: 0.70, pose: {position: [0.42, 0.22, 0.35]}}
  - {name: shelf_low, type: box, size: [0.50, 0.30, 0.02], pose: {position: [0.0, 0.62, 0.30]}}  # top at z = 0.31
  - {name: shelf_high, type: box, size: [0.50, 0.30, 0.02], pose: {position: [0.0, 0.62, 0.82]}}
  - {name: shelf_back, type: box, size: [0.50, 0.02, 0.84], pose: {position: [0.0, 0.78, 0.42]}}
  - {name: shelf_left, type: box, size: [0.02, 0.30, 0.84], pose: {position: [-0.26, 0.62, 0.42]}}
  - {name: shelf_right, type: box, size: [0.02, 0.30, 0.84], pose: {position: [0.26, 0.62, 0.42]}}
planner: {name: RRTConnect, time_limit: 2.0, seed: 0}
limits: {velocity_scaling: 0.5, acceleration_scaling: 0.5}
stages:
  - type: move
    name: pregrasp
    pose: {relative_to: box, position: [0, 0, 0.13], rpy: [3.14159265, 0, 1.57079633]}   # TCP 10 cm above the grasp, z down, fingers along x
  - {type: lin, name: approach, by: [0, 0, 0.10], limits: {velocity_scaling: 0.2}}   # along the tool z (down), slowly
  - type: gripper
    name: close
    joints: {panda_finger_joint1: 0.025}                                       # the box is 5 cm wide
    allow: [[box, panda_leftfinger], [box, panda_rightfinger]]
  - {type: attach, name: grasp, object: box, link: panda_hand,
     touch_links: [panda_leftfinger, panda_rightfinger, panda_hand]}
  - {type: lin, name: lift, by: [0, 0, 0.12], axes: world, allow: [[box, table]]}
  - type: move
    name: preplace
    place: {position: [0.0, 0.40, 0.365], rpy: [0, 0, 0]}                    # in front of the shelf, 5 mm above the board
  - {type: lin, name: insert, by: [0, 0.22, 0], axes: world}
  - type: lin
    name: lower
    place: {position: [0.0, 0.62, 0.36], rpy: [0, 0, 0]}                       # resting on the low board
    allow: [[box, shelf_low]]
  - {type: gripper, name: open, joints: {panda_finger_joint1: 0.04}}
  - {type: detach, name: release, object: box}
  - {type: lin, name: retreat, by: [0, -0.22, 0], axes: world}
  - {type: move, name: home, goal: ready}
