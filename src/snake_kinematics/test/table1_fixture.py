"""A local copy of the paper's Table 1 (Khan et al., section 2.3), in degrees.

Kept here on purpose: packages depend only on snake_msgs_py, so the kinematics tests do not
import snake_gait's tables. Row 7 repeats row 1.
"""

TABLE1_DEG = (
    (-45, 45, -45, 45),
    (-3, 19, -30, 38),
    (35, -25, 13, 3),
    (45, -45, 45, -45),
    (1, -17, 28, -37),
    (-36, 27, -16, 0),
    (-45, 45, -45, 45),
)
