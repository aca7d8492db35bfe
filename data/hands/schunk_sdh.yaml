# The Schunk Dextrous Hand SDH (Zarubin et al., IROS 2013, Sec. IV-D, Fig. 6a-b):
# 3 fingers, 7 DOF: a proximal and a distal joint per finger, and one joint that
# rotates two of the fingers about their base axes in opposite directions (one
# command, two coupled URDF joints: 8 revolute joints, 7 DOF). Both cage types.
#
# Lengths are fractions of F_l = 0.155 m, the SDH's own finger length
# (86.5 mm proximal + 68.5 mm distal), so at F_l = 0.155 m the hand has its real size.
# Angles in degrees. Hand frame: origin at the centre of the palm's front face, +z
# pointing at the object. Fingers stand along +z (rpy pitch -90 turns a finger's
# +x from the palm plane to the palm normal); a finger's +z, the side it closes
# towards, faces the palm axis.
name: schunk_sdh
description: >
  SDH: finger bases 120 deg apart on a circle of radius 38.1 mm on a round palm of
  diameter 100 mm; a 16.5 mm knuckle, an 86.5 mm proximal and a 68.5 mm distal link
  per finger. The knuckle rotation (0..90 deg) turns fingers 1 and 2 from parallel,
  opposing the thumb (0 deg, cylindrical grasp), to 120 deg spread (60 deg, centric).
sources:
  - "SCHUNK SDH datasheet / manual: 3 fingers, 7 DOF, finger link lengths 86.5 mm and 68.5 mm, palm about 100 mm across, axis ranges: finger rotation 0..90 deg, proximal and distal -90..90 deg"
  - "ipa320/schunk_modular_robotics, schunk_description/urdf/sdh/sdh.urdf.xacro: finger bases at (19.05, +-33, 74.5) mm and the thumb at (-38.11, 0, 74.5) mm (radius 38.1 mm), knuckle 16.5 mm, proximal 86.5 mm; finger_21 mimics the knuckle joint about the opposite axis"
  - "link cross-sections (knuckle 28 x 28 mm, proximal 25 x 20 mm, distal 22 x 18 mm) and the palm thickness used in simulation: our estimates, the datasheet gives no collision geometry"
cages: [S2, S1]
mass_kg: 1.95             # SDH datasheet: 1.95 kg
joint_torque_nm: {knuckle: 2.1, proximal: 2.1, distal: 1.4}
# Approach: the paper's (synthesize.hand.approach, the palm to its clearance, blocking fingers opened).
# Until Dec 2026 this file stopped the SDH as soon as any link reached the clearance: with the datasheet
# torques above holding the joints, the palm approach wrapped the dumbbells' end ball at scale 4 and the
# motors gave way under the 2.4 kg object. Passes out of 120 per cage (benchmarks/diagnose_hands.py):
#   datasheet torques (finger_motors: spec): S1 20 any link, 20 palm; S2 26 any link, 13 palm
#   joints that hold (finger_motors: rigid): S1 30 any link, 50 palm; S2 26 any link, 28 palm
palm:
  shape: cylinder
  radius: 0.3225806        # 50 mm
  thickness: 0.2           # 31 mm of the housing behind the front face (the rest of the 74.5 mm body is wrist)
  colour: [0.55, 0.57, 0.6, 1.0]
finger_colour: [0.25, 0.3, 0.45, 1.0]

finger_models:
  finger_left:     # finger 1: its knuckle turns it positively about the palm normal
    - &knuckle {name: knuckle, axis: [1, 0, 0], limits_deg: [0, 90], closes: false,
                length: 0.1064516, width: 0.1806452, thickness: 0.1806452}      # 16.5 mm, 28 x 28 mm
    - &proximal {name: proximal, limits_deg: [-90, 90],
                 length: 0.5580645, width: 0.1612903, thickness: 0.1290323}    # 86.5 mm, 25 x 20 mm
    - &distal {name: distal, limits_deg: [-90, 90],
               length: 0.4419355, width: 0.1419355, thickness: 0.1161290}      # 68.5 mm, 22 x 18 mm
  finger_right:    # finger 2: the mirrored knuckle axis, so one command turns both fingers towards the centric spread
    - {<<: *knuckle, axis: [-1, 0, 0]}
    - *proximal
    - *distal
  thumb:           # finger 3: no knuckle rotation
    - {name: knuckle, joint: fixed, length: 0.1064516, width: 0.1806452, thickness: 0.1806452}
    - *proximal
    - *distal

fingers:
  - {name: finger1, model: finger_left, mount: {radius: 0.2458065, azimuth_deg: 60, rpy_deg: [0, -90, 0]}}
  - {name: finger2, model: finger_right, mount: {radius: 0.2458065, azimuth_deg: -60, rpy_deg: [0, -90, 0]}}
  - {name: thumb, model: thumb, mount: {radius: 0.2458065, azimuth_deg: 180, rpy_deg: [0, -90, 180]}}

couplings:
  - {leader: finger1_knuckle, follower: finger2_knuckle, multiplier: 1}

# Fig. 6a (S2): fingers at 120 deg (knuckle 60). Fig. 6b (S1): fingers 1 and 2
# parallel, opposing the thumb (knuckle 0). In both, the fingers open 30 deg
# outwards at the proximal joint, distal links straight (our choice: the paper shows
# the preshapes only in pictures).
preshapes:
  S2: {finger1_knuckle: 60, finger1_proximal: -30, finger2_proximal: -30, thumb_proximal: -30}
  S1: {finger1_knuckle: 0, finger1_proximal: -30, finger2_proximal: -30, thumb_proximal: -30}
