# Calibration of the snake's servos on the Cytron SC16A board (read by servo_driver's
# `calibration_file` parameter; the built-in defaults are exactly these tables).
# Pairs are [physical input, controller value], linear interpolation in between.
# position: angle in degrees -> position value 0-1463 (paper Table 2)
# speed: speed in deg/s -> speed value 1-63 (paper Table 3; 0 is never sent)
default:
  position: [[-45.0, 420], [0.0, 811], [45.0, 1202]]
  speed: [[2, 1], [13, 10], [26, 20], [43, 30], [50, 40], [64, 50], [82, 60], [95, 63]]
# Per-joint overrides of `default`, e.g. a servo mounted the other way round:
#   joint_3:
#     position: [[-45.0, 1202], [0.0, 811], [45.0, 420]]
joints: {}
