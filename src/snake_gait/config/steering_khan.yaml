# Steering map of the khan gait, measured in the quasi-static world model of
# snake_kinematics. Generated; do not edit: regenerate with
#   python src/snake_kinematics/scripts/steering_map.py --step 5
# Columns: bias_deg (+ turns left), curvature_per_m (+ = left, CCW), turn_per_cycle_rad,
# advance_per_cycle_m (arc of the cycle-averaged centroid, for link_half_length_m).
gait: khan
family: bias_clipped
limit_deg: 45
link_half_length_m: 0.05
friction: {forward: 0.1, backward: 1, lateral: 1, connector: 0.1}
rows:
  - [-45, 45, -45, 45]
  - [-3, 19, -30, 38]
  - [35, -25, 13, 3]
  - [45, -45, 45, -45]
  - [1, -17, 28, -37]
  - [-36, 27, -16, 0]
columns: [bias_deg, curvature_per_m, turn_per_cycle_rad, advance_per_cycle_m]
points:
  - [-40, -9.0481753, -0.749045456, 0.082784145]
  - [-35, -6.17406865, -0.60989498, 0.0987833169]
  - [-30, -4.69824017, -0.615062246, 0.130913326]
  - [-25, -3.95001983, -0.538838983, 0.136414248]
  - [-20, -3.2658817, -0.428285478, 0.131139311]
  - [-15, -2.5673703, -0.322154126, 0.125480195]
  - [-10, -1.85324523, -0.215582777, 0.116327173]
  - [-5, -1.00512509, -0.105812178, 0.105272646]
  - [0, 0.00625184405, 0.000623558336, 0.0997399057]
  - [5, 1.00590574, 0.106012668, 0.10539026]
  - [10, 1.85290466, 0.215857424, 0.116496779]
  - [15, 2.56380776, 0.322819571, 0.12591411]
  - [20, 3.26552219, 0.429974389, 0.131670944]
  - [25, 3.93819051, 0.542469903, 0.137745978]
  - [30, 4.68350339, 0.614278662, 0.131157941]
  - [35, 6.28797824, 0.567749596, 0.0902912787]
  - [40, 9.20206446, 0.708292982, 0.0769710954]
