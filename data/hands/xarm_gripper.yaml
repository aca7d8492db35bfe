# The UFactory xArm gripper: the subtree below xarm_gripper_base_link in pybullet_data's
# xarm/xarm6_with_gripper.urdf (meshes in xarm/xarm_gripper). One drive joint moves a
# four-bar linkage per side; the URDF writes the linkage as five joints that <mimic> the
# drive (0 open, 0.85 rad closed).
name: xarm_gripper
description: >
  xArm gripper: two linkage fingers driven by one motor, the finger pads staying parallel.
sources:
  - "pybullet_data/xarm/xarm6_with_gripper.urdf, subtree below xarm_gripper_base_link (joints, limits, <mimic>, meshes)"
  - "finger length 0.1 m: drive pivot to fingertip in the URDF (42 mm knuckle + 61 mm finger)"
  - "mass 0.8 kg (xArm gripper datasheet, about 0.8 kg); motor limit: our choice"
urdf: pkg:pybullet_data/xarm/xarm6_with_gripper.urdf
root_link: xarm_gripper_base_link
# origin on the palm's front face (z = 103 mm), +z the approach, +x the base's y (across which the fingers close)
frame: {xyz: [0, 0, 0.1031], rpy_deg: [0, 0, 90]}
finger_length_m: 0.1
cages: [S2, S1]
mass_kg: 0.8
fingers:
  left: [drive_joint, left_finger_joint, left_inner_knuckle_joint]
  right: [right_outer_knuckle_joint, right_finger_joint, right_inner_knuckle_joint]
closing: {drive_joint: 1}
joint_effort: {drive_joint: 10.0, left_finger_joint: 10.0, left_inner_knuckle_joint: 10.0,
               right_outer_knuckle_joint: 10.0, right_finger_joint: 10.0, right_inner_knuckle_joint: 10.0}
collision: {left_inner_knuckle: hull, right_inner_knuckle: hull}
colour: [0.85, 0.85, 0.87, 1.0]
finger_colour: [0.3, 0.3, 0.33, 1.0]
preshapes:
  S2: {drive_joint: open}
  S1: {drive_joint: open}
