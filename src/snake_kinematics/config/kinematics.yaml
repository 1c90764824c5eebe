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
    process_rate_hz: 100.0        # read-only: newest joint_states processed at this rate (0 = every message)
    joint_states_input: poll      # read-only: poll (timer drains the queue) or callback
    executor: events              # read-only: events (rclpy C++ EventsExecutor) or python
    max_output_rate_hz: 100.0     # body_poses / odom (0 = one per processed joint_states)
    max_markers_rate_hz: 10.0     # markers (0 = one per processed joint_states)
    path_length: 2000             # points of the path marker (one per 0.2 l travelled)
    diagnostics_period_s: 1.0
