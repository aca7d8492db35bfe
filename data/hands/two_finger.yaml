# The 2-finger hand (Zarubin et al., IROS 2013, Sec. IV-D, Fig. 6e): "only 2 opposing
# fingers of this 'hexapus' hand" (2 x 6 = 12 joints). Used for circle (S1) caging
# only. Palm, segments and limits are the hexapus's (data/hands/hexapus.yaml); the
# two fingers kept lie along the hand's +x and -x, the direction placed across the
# major axis of the S1 ball.
name: two_finger
extends: hexapus
keep_fingers: [f0, f3]
description: >
  Two opposing hexapus fingers (azimuth 0 and 180 deg), six square plates each.
sources:
  - "Zarubin et al. 2013, Sec. IV-D: the 2-finger hand uses only 2 opposing fingers of the hexapus"
cages: [S1]
mass_kg: 0.5              # our choice: the hexapus's palm and two of its fingers
# Fig. 6e: both fingers stretched.
preshapes:
  S1: {}
