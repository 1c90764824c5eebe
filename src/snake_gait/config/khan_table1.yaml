# The narrow-space gait of Khan, Billah, Watanabe and Shafie, "Development of a Novel
# Locomotion Algorithm for Snake Robot", Table 1 (joint angles θ1..θ4 in degrees).
# Row 7 repeats row 1: one cycle is six moves. The planner derives the synchronised speeds
# (the paper's Tables 4 and 5) from these rows.
name: khan
units: deg
rows:
  - [-45,  45, -45,  45]
  - [ -3,  19, -30,  38]
  - [ 35, -25,  13,   3]
  - [ 45, -45,  45, -45]
  - [  1, -17,  28, -37]
  - [-36,  27, -16,   0]
  - [-45,  45, -45,  45]
