# The 'hexapus' (Zarubin et al., IROS 2013, Sec. IV-D, Fig. 6d): six fingers with
# equal angular spread around a round palm, each of six square segments joined by
# revolute joints (6 x 6 = 36 joints). Used for sphere (S2) caging only.
#
# Lengths are fractions of the finger length F_l (= the geodesic-ball radius r);
# angles in degrees. Hand frame: origin at the centre of the palm's front face,
# +z pointing at the object. Positive joint angles curl a finger towards +z.
name: hexapus
description: >
  Six tentacle-like fingers of six square plates (side F_l / 6, so a stretched finger
  is F_l long) at 60 deg intervals on the rim of a round palm.
sources:
  - "Zarubin et al. 2013, Sec. IV-D: 6 fingers, every finger of 6 square segments attached by revolute joints"
  - "palm radius 0.2 F_l, plate thickness F_l / 24 and joint limits [-30, 90] deg: our choice (the paper's libORS model is not published); the palm radius is the smallest that keeps adjacent finger roots apart (hexagon side = radius > plate width)"
cages: [S2]
mass_kg: 1.0              # our choice (the libORS model is not published)
joint_torque_nm: {default: 100.0}  # our choice: the paper's libORS hands had no motor limits; 100 N m holds the heaviest Table I object (about 30 kg at scale 8) at a finger's length
palm:
  shape: cylinder
  radius: 0.2
  thickness: 0.05
  colour: [0.35, 0.35, 0.42, 1.0]
finger_colour: [0.85, 0.55, 0.2, 1.0]

finger_models:
  tentacle:   # six square plates, root to tip
    - {name: s1, length: 0.1666667, width: 0.1666667, thickness: 0.0416667, limits_deg: [-30, 90]}
    - {name: s2, length: 0.1666667, width: 0.1666667, thickness: 0.0416667, limits_deg: [-30, 90]}
    - {name: s3, length: 0.1666667, width: 0.1666667, thickness: 0.0416667, limits_deg: [-30, 90]}
    - {name: s4, length: 0.1666667, width: 0.1666667, thickness: 0.0416667, limits_deg: [-30, 90]}
    - {name: s5, length: 0.1666667, width: 0.1666667, thickness: 0.0416667, limits_deg: [-30, 90]}
    - {name: s6, length: 0.1666667, width: 0.1666667, thickness: 0.0416667, limits_deg: [-30, 90]}

# Each finger points radially outwards (rpy yaw = azimuth) from the palm rim, its
# plates centred in the palm's thickness (height = -thickness / 2).
fingers:
  - {name: f0, model: tentacle, mount: {radius: 0.2, azimuth_deg: 0, height: -0.025, rpy_deg: [0, 0, 0]}}
  - {name: f1, model: tentacle, mount: {radius: 0.2, azimuth_deg: 60, height: -0.025, rpy_deg: [0, 0, 60]}}
  - {name: f2, model: tentacle, mount: {radius: 0.2, azimuth_deg: 120, height: -0.025, rpy_deg: [0, 0, 120]}}
  - {name: f3, model: tentacle, mount: {radius: 0.2, azimuth_deg: 180, height: -0.025, rpy_deg: [0, 0, 180]}}
  - {name: f4, model: tentacle, mount: {radius: 0.2, azimuth_deg: 240, height: -0.025, rpy_deg: [0, 0, 240]}}
  - {name: f5, model: tentacle, mount: {radius: 0.2, azimuth_deg: 300, height: -0.025, rpy_deg: [0, 0, 300]}}

# Fig. 6d: the open hand, every finger stretched in the palm plane (all joints 0).
preshapes:
  S2: {}
