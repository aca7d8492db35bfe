# The anthropomorphic hand (Zarubin et al., IROS 2013, Sec. IV-D, Fig. 6c): the
# metamorphic hand of J. S. Dai's laboratory at KCL (Wei, Dai, Wang, Luo, "Kinematic
# analysis and prototype of a metamorphic anthropomorphic hand with a reconfigurable
# palm", Int. J. Humanoid Robotics 8(3), 2011). Five fingers of 3 segments each
# (15 joints) and a reconfigurable palm joint that gives the thumb an extra DOF
# (16 revolute joints). The same preshape is used for both cage types.
#
# Lengths are fractions of F_l = the middle finger's length; angles in degrees.
# Hand frame: origin at the centre of the palm's front face, +z pointing at the
# object, +x along the stretched fingers. The four fingers leave the palm's +x edge;
# the thumb sits on a thenar plate at the -x edge, facing them (the opposed thumb
# configuration of the reconfigurable palm), so fingers and thumb close in x-z
# planes, across an S1 ball's major axis.
name: anthropomorphic
description: >
  Four fingers (index, middle, ring, little) side by side on a 0.6 x 0.8 F_l palm and
  an opposed thumb on a thenar plate that the palm joint swivels about the palm
  normal (-60..60 deg); three phalanges per finger.
sources:
  - "Zarubin et al. 2013, Sec. IV-D: every finger of the metamorphic hand consists of 3 segments; the reconfigurable palm gives the thumb additional freedom (Fig. 6c)"
  - "Wei, Dai, Wang, Luo, IJHR 8(3) 2011: five fingers, a reconfigurable (metamorphic) palm carrying the thumb"
  - "phalanx proportions of a human hand (middle finger: proximal 0.49, middle 0.30, distal 0.21 of its length), palm and plate sizes, the palm joint modelled as one swivel of the thumb's plate about the palm normal, and all joint limits: our choices, the KCL hand's drawings are not available to us"
cages: [S2, S1]
mass_kg: 1.2              # our choice, a human-sized robot hand
joint_torque_nm: {default: 100.0}  # our choice, as the hexapus: the paper's simulated hand had no motor limits
palm:
  shape: box
  length: 0.6
  width: 0.8
  thickness: 0.15
  colour: [0.8, 0.7, 0.6, 1.0]
finger_colour: [0.9, 0.75, 0.62, 1.0]

finger_models:
  index:
    - {name: proximal, limits_deg: [-10, 100], length: 0.45, width: 0.17, thickness: 0.15}
    - {name: middle, limits_deg: [0, 110], length: 0.27, width: 0.16, thickness: 0.14}
    - {name: distal, limits_deg: [0, 90], length: 0.20, width: 0.15, thickness: 0.13}
  middle:
    - {name: proximal, limits_deg: [-10, 100], length: 0.49, width: 0.18, thickness: 0.15}
    - {name: middle, limits_deg: [0, 110], length: 0.30, width: 0.17, thickness: 0.14}
    - {name: distal, limits_deg: [0, 90], length: 0.21, width: 0.16, thickness: 0.13}
  ring:
    - {name: proximal, limits_deg: [-10, 100], length: 0.46, width: 0.17, thickness: 0.15}
    - {name: middle, limits_deg: [0, 110], length: 0.28, width: 0.16, thickness: 0.14}
    - {name: distal, limits_deg: [0, 90], length: 0.20, width: 0.15, thickness: 0.13}
  little:
    - {name: proximal, limits_deg: [-10, 100], length: 0.37, width: 0.15, thickness: 0.13}
    - {name: middle, limits_deg: [0, 110], length: 0.22, width: 0.14, thickness: 0.12}
    - {name: distal, limits_deg: [0, 90], length: 0.18, width: 0.13, thickness: 0.11}
  thumb:
    - {name: palm, axis: [0, 0, 1], limits_deg: [-60, 60], closes: false,   # the reconfigurable palm joint
       length: 0.2, width: 0.36, thickness: 0.15, colour: [0.8, 0.7, 0.6, 1.0]}
    - {name: proximal, limits_deg: [-10, 100], length: 0.40, width: 0.20, thickness: 0.16}
    - {name: middle, limits_deg: [0, 100], length: 0.30, width: 0.19, thickness: 0.15}
    - {name: distal, limits_deg: [0, 90], length: 0.25, width: 0.18, thickness: 0.14}

# Finger roots on the palm's +x edge, centred in its thickness; the thumb's plate on
# the -x edge, pointing -x (yaw 180 deg, so its +z still faces the object).
fingers:
  - {name: index, model: index, mount: {xyz: [0.3, 0.285, -0.075]}}
  - {name: middle, model: middle, mount: {xyz: [0.3, 0.095, -0.075]}}
  - {name: ring, model: ring, mount: {xyz: [0.3, -0.095, -0.075]}}
  - {name: little, model: little, mount: {xyz: [0.3, -0.285, -0.075]}}
  - {name: thumb, model: thumb, mount: {xyz: [-0.3, 0.0, -0.075], rpy_deg: [0, 0, 180]}}

# Fig. 6c: one open preshape for both cages, fingers and thumb slightly flexed.
preshapes:
  S2: &open {index_proximal: 10, middle_proximal: 10, ring_proximal: 10, little_proximal: 10, thumb_proximal: 10}
  S1: *open
