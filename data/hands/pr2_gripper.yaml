# The PR2 gripper as pybullet_data ships it (pr2_gripper.urdf): a pole and two fingers on
# revolute joints about the pole's z axis, each with a fixed fingertip. Joint value 0 is
# closed (the tips meet), 0.548 rad wide open, so both close towards negative values.
name: pr2_gripper
description: >
  PR2 parallel-finger gripper: two fingers of about 120 mm on revolute joints at the end of
  a 200 mm pole, opening 0..31 deg each.
sources:
  - "pybullet_data/pr2_gripper.urdf (links, joints, limits, collision meshes and boxes)"
  - "finger length 0.12 m: from the finger joints to the far end of the fingertip boxes in the URDF"
  - "mass 0.9 kg: the URDF's own link masses summed; motor limits: our choice (the URDF says 1000 N m)"
urdf: pkg:pybullet_data/pr2_gripper.urdf
root_link: gripper_pole
# origin where the fingers are hinged, +z along the pole (the approach), +x the pole's y (across which they close)
frame: {xyz: [0.2, 0, 0], rpy_deg: [90, 0, 90]}
finger_length_m: 0.12
cages: [S2, S1]
mass_kg: 0.9
fingers:
  left: [left_gripper_joint, left_tip_joint]
  right: [right_gripper_joint, right_tip_joint]
closing: {left_gripper_joint: -1, right_gripper_joint: -1}
joint_effort: {left_gripper_joint: 2.0, right_gripper_joint: 2.0}
colour: [0.6, 0.6, 0.62, 1.0]
finger_colour: [0.3, 0.35, 0.5, 1.0]
preshapes:
  S2: {left_gripper_joint: open, right_gripper_joint: open}
  S1: {left_gripper_joint: open, right_gripper_joint: open}
