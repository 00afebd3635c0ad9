name: talos_arm
description: PAL TALOS left arm (talos_left_arm.urdf; arm_left_2..7, 6-DOF; gripper held open)
urdf: package://example-robot-data/robots/talos_data/robots/talos_left_arm.urdf
joints: [arm_left_2_joint, arm_left_3_joint, arm_left_4_joint, arm_left_5_joint, arm_left_6_joint, arm_left_7_joint]
tip: wrist_left_ft_tool_link
fixed_joints: {gripper_left_joint: 0.0}
default_acceleration_limit: 6.0
named_states:
  ready: {arm_left_2_joint: 0.5, arm_left_3_joint: 0.0, arm_left_4_joint: -1.0, arm_left_5_joint: 0.0,
          arm_left_6_joint: 0.0, arm_left_7_joint: 0.0}
home: ready
# the URDF's collision meshes of these two links overlap in every configuration (300 of 300
# random samples, home by 0.2 mm): disabled as MoveIt's setup assistant would ("Always")
disabled_collisions: [[arm_left_5_link, arm_left_7_link]]
