# The Franka Emika Panda hand: the subtree below panda_hand in pybullet_data's
# franka_panda/panda.urdf (the arm above it is left out). Two prismatic fingers along the
# hand's y axis, 0 (closed) to 0.04 m (open) each; the second mimics the first.
name: panda_hand
description: >
  Franka Panda parallel gripper: two 54 mm fingers sliding 0..40 mm each, coupled.
sources:
  - "pybullet_data/franka_panda/panda.urdf, subtree below panda_hand (links, joints, limits, <mimic>, collision meshes)"
  - "finger length 0.054 m: the finger mesh's length (collision/finger.obj)"
  - "mass 0.73 kg (hand 0.68 kg + fingers, Franka datasheet); continuous grasp force 70 N (datasheet), 35 N a finger"
urdf: pkg:pybullet_data/franka_panda/panda.urdf
root_link: panda_hand
# origin on the palm's front face (z = 66 mm), +z the approach, +x the hand's y (the fingers' travel)
frame: {xyz: [0, 0, 0.066], rpy_deg: [0, 0, 90]}
finger_length_m: 0.054
cages: [S2, S1]
mass_kg: 0.73
fingers:
  left: [panda_finger_joint1]
  right: [panda_finger_joint2]
closing: {panda_finger_joint1: -1}
joint_effort: {panda_finger_joint1: 35.0, panda_finger_joint2: 35.0}
colour: [0.9, 0.9, 0.92, 1.0]
finger_colour: [0.25, 0.25, 0.28, 1.0]
preshapes:
  S2: {panda_finger_joint1: open}
  S1: {panda_finger_joint1: open}
