# Parameters of the kinematics node, at their built-in defaults (the node runs without
# this file; pass it with --params-file to change them in one place).
kinematics:
  ros__parameters:
    l: 0.05                       # link half-length (m); r = sqrt(2) * l
    joint_count: 4                # read-only: joints joint_1..joint_N, links N + 1
    joint_limit_rad: 0.872664626  # 45° (eq. 12) + 5° measurement margin
    friction_forward: 0.1         # scale tips sliding towards the head
    friction_backward: 1.0        # scale tips sliding backwards
    friction_lateral: 1.0         # scale tips sliding sideways
    friction_connector: 0.1       # tips of the plain links 2, 4 (isotropic)
    world_step_rad: 0.034906585   # 2°: joint motion per world-motion solve
    max_steps_per_message: 100
    process_rate_hz: 100.0        # read-only: most joint_states processed per second
    executor: events              # read-only: events (rclpy C++ EventsExecutor) or python
    max_output_rate_hz: 100.0     # body_poses / odom (0 = one per processed joint_states)
    max_markers_rate_hz: 10.0     # markers (0 = one per processed joint_states)
    odom_variance_per_m: 0.003        # m^2 per m travelled, odom x and y (scripts/odom_drift.py)
    odom_yaw_variance_per_m: 0.0004   # rad^2 per m travelled, odom yaw (odom_drift.py)
    odom_yaw_variance_per_rad: 0.01   # rad^2 per rad turned (engineering estimate)
    odom_twist_relative_error: 0.2    # twist standard deviation / twist
    twist_window_s: 0.1               # odom twist: mean velocity of base_link over this window
    path_length: 2000             # points of the path marker (one per 0.2 l travelled)
    diagnostics_period_s: 1.0
