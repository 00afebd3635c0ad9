# UR5 with a suction cup moves a box over a wall on its table.
name: ur5_pick_place
description: >
  From a tool-down home pose: above the box, down onto it with the suction cup, attach, lift
  10 cm, carry it over the wall, lower it onto the table on the other side, detach, retreat
  10 cm up and go home.
robot: ur5
start: {shoulder_pan_joint: 0.0, shoulder_lift_joint: -1.57, elbow_joint: 1.57,
        wrist_1_joint: -1.57, wrist_2_joint: -1.57, wrist_3_joint: 0.0}
tool: tool0
obstacles:
  - {name: table, type: box, size: [0.70, 1.40, 0.04], pose: {position: [0.55, 0.0, -0.02]}}    # top at z = 0
  - {name: box, type: box, size: [0.06, 0.06, 0.08], pose: {position: [0.45, -0.30, 0.04]}}     # on the table
  - {name: wall, type: box, size: [0.40, 0.03, 0.25], pose: {position: [0.50, -0.02, 0.125]}}
attached:
  - {name: suction_cup, type: cylinder, radius: 0.02, length: 0.04, link: tool0,
     pose: {position: [0, 0, 0.02]}, touch_links: [wrist_3_link]}
planner: {name: RRTConnect, time_limit: 2.0, seed: 0}
limits: {velocity_scaling: 0.5, acceleration_scaling: 0.5}
stages:
  - type: move
    name: pregrasp
    pose: {relative_to: box, position: [0, 0, 0.181], rpy: [3.14159265, 0, 0]}   # cup 10 cm above the top face
  - {type: lin, name: approach, by: [0, 0, 0.10]}                                # down the tool z, to 1 mm above
  - {type: attach, name: pick, object: box, link: tool0, touch_links: [wrist_3_link]}
  - {type: lin, name: lift, by: [0, 0, 0.10], axes: world, allow: [[box, table]]}
  - type: move
    name: over_wall
    place: {object: box, position: [0.45, 0.28, 0.141], rpy: [0, 0, 0]}                     # 10 cm above the place pose
  - type: lin
    name: lower
    place: {object: box, position: [0.45, 0.28, 0.04], rpy: [0, 0, 0]}                       # resting on the table
    allow: [[box, table]]
  - {type: detach, name: release, object: box}
  - {type: lin, name: retreat, by: [0, 0, -0.10]}                               # back up the tool z
  - type: move
    name: home
    goal: {shoulder_pan_joint: 0.0, shoulder_lift_joint: -1.57, elbow_joint: 1.57,
           wrist_1_joint: -1.57, wrist_2_joint: -1.57, wrist_3_joint: 0.0}
