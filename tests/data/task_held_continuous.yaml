# kinova with its continuous wrist joint_6 held (not planned): a gripper stage turns it to 2.5 rad (beyond the
# [-1.01, 1.01] pinocchio gives as the "limits" of its cos/sin coordinates); joint limit 0.838 rad/s, so >= 2.98 s
name: held_continuous
robot: {name: kinova, joints: [j2s6s200_joint_1, j2s6s200_joint_2, j2s6s200_joint_3, j2s6s200_joint_4, j2s6s200_joint_5], fixed_joints: {j2s6s200_joint_6: 0.0}}
start: {j2s6s200_joint_1: 0.0, j2s6s200_joint_2: 2.9, j2s6s200_joint_3: 1.3, j2s6s200_joint_4: 0.0, j2s6s200_joint_5: 2.0}
stages:
  - {type: gripper, name: turn, joints: {j2s6s200_joint_6: 2.5}, duration: 3.0}
