# Every parameter of the snake graph, with its default. Pass it to any node with
#   --ros-args --params-file config/snake.yaml
# (the per-node scripts in scripts/ do). `/**/` matches the node in any namespace,
# so the same file serves /snake, /snake1, /snake2. Read-only parameters can only be
# set at start; the others can be changed at run time with `ros2 param set`.

# snake_gait: steps through the gait table and publishes joint_targets.
/**/gait_planner:
  ros__parameters:
    # start the gait at once (false: wait for gait/start or gait/step); control cmd_vel
    # always waits for cmd_vel [read-only]
    autostart: true
    # control cmd_vel: cmd_vel is geometry_msgs/TwistStamped (nav2) instead of
    # geometry_msgs/Twist [read-only]
    cmd_vel_stamped: false
    # control cmd_vel: hold when no cmd_vel came for this long (s)
    cmd_vel_timeout_s: 0.5
    # who drives: table (play the gait, start/stop by service) or cmd_vel (speed and
    # steering from cmd_vel through the steering map) [read-only]
    control: table
    # gait cycles to run (0 = forever)
    cycles: 0
    # period (s) of /diagnostics reports [read-only]
    diagnostics_period_s: 1.0
    # python: rclpy's SingleThreadedExecutor; events: rclpy's C++ EventsExecutor
    # (rclpy.experimental), cheaper per callback [read-only]
    executor: events
    # after the last cycle log "gait done: <C> cycles, <R> rows" and exit 0
    exit_when_done: false
    # joint_states older than this (s) do not count as the current pose
    feedback_max_age_s: 1.0
    # gait to run: a built-in name (khan, serpenoid) or a YAML/CSV gait file (degrees); a
    # change applies at the next cycle boundary
    gait: khan_table1.yaml
    # no target beyond ±this angle (deg); eq. 12 gives 45 [read-only]
    joint_limit_deg: 45.0
    # speed (°/s) of the joint with the largest move of each row
    max_speed_deg_s: 95.0
    # subscribers joint_targets needs before the first row (e.g. 2 for servo_driver and
    # recorder, so the bag has row 1) [read-only]
    min_subscribers: 1
    # closed loop: shortest move timeout (s), covers feedback latency
    min_timeout_s: 1.0
    # closed loop: send the next row target_latency_s plus the first servo command's wire
    # time (servo_config) before the end of the move predicted from the last two
    # joint_states (every joint keeping its speed), and not before it, instead of on the
    # report within tolerance; a joint that lags gives no prediction and still faults on the
    # timeout
    predict_arrival: true
    # serpenoid α (deg); α + |γ| must stay within the joint limit
    serpenoid_amplitude_deg: 30.0
    # serpenoid f = ω/2π (Hz); 0 = as fast as max_speed_deg_s allows
    serpenoid_frequency_hz: 0.25
    # serpenoid joint count (must match the running gait to switch)
    serpenoid_joints: 4
    # serpenoid γ (deg), turning offset
    serpenoid_offset_deg: 0.0
    # serpenoid β (deg), phase lag between neighbouring joints
    serpenoid_phase_lag_deg: 90.0
    # serpenoid rows (samples) per period
    serpenoid_rows: 8
    # closed_loop: next row when every joint_states joint is within tolerance_deg of its
    # target; timed: next row when the move time (max|Δθ| / max speed) has passed
    stepping: closed_loop
    # predict_arrival: the least time (s) from publishing a row to its first byte on the
    # servo line (DDS, the driver's plan and write); the row goes out this plus the wire time
    # of its first servo command (servo_config) before the predicted end, so its first frame
    # lands as the joints arrive: more supersedes their last degrees, less costs cycle time
    target_latency_s: 0.0005
    # timed stepping: extra time (s) added to every move for the serial line and the servos
    # (0 = exactly max|Δθ| / max speed)
    timed_margin_s: 0.0
    # closed loop: fault when a move takes longer than move time × factor
    timeout_factor: 3.0
    # closed loop: a joint has arrived within this many degrees
    tolerance_deg: 2.0
    # do not publish the first row until joint_targets has min_subscribers subscribers
    # [read-only]
    wait_for_subscriber: true

# snake_servo_driver: joint_targets -> SC16A frames (or Dynamixel Sync Writes) on the serial
# port; joint_states back.
/**/servo_driver:
  ros__parameters:
    # Take the node to active by itself once the port is open and checked (false:
    # wait for configure and activate, e.g. ros2 lifecycle set) [read-only]
    autostart: true
    # Servo board: sc16a (Cytron SC16A, paper) or dynamixel (ROBOTIS X series, Protocol 2.0
    # through dynamixel-sdk, e.g. on a U2D2) [read-only]
    board: sc16a
    # Longest the configure transition waits for the port to open and pass the
    # start-up check (s); then it fails and the node stays unconfigured [read-only]
    configure_timeout_s: 5.0
    # python: rclpy's SingleThreadedExecutor; events: rclpy's C++ EventsExecutor
    # (rclpy.experimental), cheaper per callback [read-only]
    executor: events
    # Period of /diagnostics (s) [read-only]
    diagnostics_period_s: 1.0
    # Period of the serial service timer (s) [read-only]
    # Symmetric joint limit in degrees (paper eq. 12: at most 45); at run time only tighter
    joint_limit_deg: 45.0
    # Position poll rounds per second (every joint once per round); 0 is refused: without
    # replies there is no joint_states and no check of the device
    poll_rate_hz: 30.0
    # Serial device of the board (SC16A, U2D2, or board_sim's/dxl_sim's pseudo-terminal); a
    # symlink such as /dev/serial/by-id/... is resolved at every open. Settable at run time:
    # the driver closes the old device and checks the new one before any position frame
    port: ''
    # The SC16A board's parameters (board: sc16a); the old bare names (baudrate, channels,
    # ...) still work until the next release, with a deprecation warning.
    sc16a:
      # Line rate in baud, 8N1 [read-only]
      baudrate: 9600
      # YAML calibration (position and speed tables per joint); empty = paper Tables 2 and
      # 3 [read-only]
      calibration_file: ''
      # SC16A channel (1-32) of joint_1..joint_N; the list length is the joint count
      # [read-only]
      channels: [1, 2, 3, 4]
      # After every (re)connect or port change, consistent replies each joint must give
      # before any position frame is written; as many confirm a jump in the reports
      # [read-only]
      check_replies: 3
      # Window (s) of the lost and discarded reply share
      health_window_s: 2.0
      # /diagnostics WARN when more than this share of the replies due in the window were
      # lost or discarded
      max_bad_reply_share: 0.2
      # Synchronised plan: most bytes of position requests it may put between frames to
      # time them (0 = frames back to back, timing by slow starts and follow-up frames)
      max_filler_bytes: 0
      # Largest fraction the synchronised plan may lengthen a move over its ideal time
      max_move_stretch: 0.03
      # Seconds a position reply may be late beyond its own wire time [read-only]
      reply_timeout_s: 0.05
      # Slack (deg) on every reply plausibility bound (speed, targets, move plan)
      reply_tolerance_deg: 0.2
      # A reply may imply a speed up to this fraction above the commanded one; faster is
      # discarded and counted
      speed_tolerance: 0.25
      # synchronised: planned speeds and frame offsets so joints arrive together; paper:
      # rounded speeds, frames back to back
      sync_mode: synchronised
    # The Dynamixel board's parameters (board: dynamixel); the old dxl_* names still work
    # until the next release, with a deprecation warning.
    dynamixel:
      # Bus baud rate (57600 is the factory setting; 1000000 is common) [read-only]
      baudrate: 57600
      # +1 or -1 per joint, the sign of the joint angle on the servo (the servo's own
      # reverse bit in Drive Mode is cleared) [read-only]
      directions: [1, 1, 1, 1]
      # Period (s) of the Hardware Error Status read (also read at once when a status
      # packet raises its alert bit) [read-only]
      error_check_period_s: 1.0
      # Servo ID (0-252) of joint_1..joint_N; the list length is the joint count
      # [read-only]
      ids: [1, 2, 3, 4]
      # time (Drive Mode bit 2: one move time for every joint of a target, so they arrive
      # together) or velocity (Profile Velocity per joint in 0.229 rpm steps) [read-only]
      profile: time
      # Time profile: acceleration ramp as a fraction of the move time (0 = constant
      # speed, as the planner assumes) [read-only]
      ramp_fraction: 0.0
      # How long a read waits for status packets beyond their wire time (ms); the SDK's 34
      # covers the U2D2's 16 ms USB latency timer twice; bounds each blocking read
      # [read-only]
      read_margin_ms: 34.0
      # Return Delay Time written to every servo at start-up (µs, even; the factory 500 µs
      # per servo lengthens every Sync Read round by 2 ms for 4 servos) [read-only]
      return_delay_us: 0
      # Servo angle (deg from position 2048) at joint angle 0, per joint [read-only]
      zero_offsets_deg: [0.0, 0.0, 0.0, 0.0]

# snake_kinematics: joint_states -> body_poses, odom, markers, tf, robot_description.
/**/kinematics:
  ros__parameters:
    # Frame id of the body frame (the virtual chassis): odom's child frame [read-only]
    base_frame: base_link
    # Period of the /diagnostics report in s [read-only]
    diagnostics_period_s: 1.0
    # events: rclpy's C++ EventsExecutor (cheap per message); python: rclpy's
    # SingleThreadedExecutor [read-only]
    executor: events
    # Friction coefficient of a scale tip sliding backwards
    friction_backward: 1.0
    # Isotropic friction coefficient of the tips of the plain links 2, 4, ...
    friction_connector: 0.1
    # Friction coefficient of a scale tip sliding forwards (towards the head)
    friction_forward: 0.1
    # Friction coefficient of a scale tip sliding sideways
    friction_lateral: 1.0
    # Number of joints (links = joints + 1); names joint_1..joint_N [read-only]
    joint_count: 4
    # Largest |joint angle| in rad accepted from joint_states (eq. 12 limit plus a margin
    # for measurement); beyond it a message is rejected
    joint_limit_rad: 0.8726646259971648
    # Link half-length l in m: half the centre member and the transverse half-length of each
    # cross (r = sqrt(2)*l)
    l: 0.05
    # Most markers messages per second (0 = one per processed joint_states)
    max_markers_rate_hz: 10.0
    # Most body_poses/odom messages per second (0 = one per processed joint_states)
    max_output_rate_hz: 100.0
    # Most world-motion steps for one joint_states message (a larger jump is walked in
    # fewer, larger steps)
    max_steps_per_message: 100
    # Frame id of the world-fixed odometry frame (REP 105): the parent of odom,
    # body_poses, markers and the tf tree [read-only]
    odom_frame: odom
    # Standard deviation of the odom twist as a fraction of it (plus a small floor)
    odom_twist_relative_error: 0.2
    # Variance in m^2 added to odom x and y per m the body travels (a dead-reckoned model
    # drifts). Default: the spread of the model's travel per Table 1 cycle with every friction
    # coefficient off by up to x2 (src/snake_kinematics/scripts/odom_drift.py)
    odom_variance_per_m: 0.003
    # Variance in rad^2 added to odom yaw per m the body travels. Default: the model's turn
    # per cycle with joint offsets of up to ±1° (odom_drift.py)
    odom_yaw_variance_per_m: 0.0004
    # Variance in rad^2 added to odom yaw per rad the body turns. Default: an engineering
    # estimate (turns not measured yet)
    odom_yaw_variance_per_rad: 0.01
    # Points kept of the body path drawn in markers [read-only]
    path_length: 2000
    # Rate in Hz of the timer that processes the newest joint_states (messages in between
    # are superseded, which the world motion does not notice) [read-only]
    process_rate_hz: 100.0
    # Also publish the joints down the chain on tf (off when robot_state_publisher
    # runs with the robot model and publishes them) [read-only]
    publish_link_tf: true
    # Publish the URDF of the current geometry on robot_description (off when
    # robot_state_publisher publishes it) [read-only]
    publish_robot_description: true
    # Publish odom -> base_link -> link_1 on tf with each odom (needs tf2_msgs) [read-only]
    publish_tf: true
    # The odom twist is the mean velocity of base_link over this window in s (0 = the
    # difference to the previous odom)
    twist_window_s: 0.1
    # Joint change in rad that triggers a world-motion step (and the step size a big jump is
    # walked in)
    world_step_rad: 0.03490658503988659

# snake_msgs_py: records the contract topics into a rosbag2-compatible MCAP bag.
/**/recorder:
  ros__parameters:
    # MCAP chunk size (KiB); a chunk is also closed every flush_period_s [read-only]
    chunk_size_kib: 256
    # chunk compression, one of ['lz4', 'none', 'zstd'] [read-only]
    compression: zstd
    # period (s) of the /diagnostics report [read-only]
    diagnostics_period_s: 1.0
    # period (s) of the topic discovery and QoS check [read-only]
    discovery_period_s: 0.5
    # stop recording, with the bag finalised, once the free space (MiB) falls below this
    # (room for the summary and metadata.yaml)
    disk_reserve_mib: 64.0
    # /diagnostics WARN when the free space lasts fewer minutes than this at the bag's
    # current growth rate (before disk_reserve_mib is reached)
    disk_warn_minutes: 10.0
    # regular expressions: never record discovered topics matching one [read-only]
    exclude: ['']
    # events: rclpy's C++ events executor, the cheaper per message; python: rclpy's Python
    # executor. Either way log_time is the receive time and publish_time the sender's source
    # timestamp [read-only]
    executor: events
    # longest time (s) data waits in memory; bounds the loss after SIGKILL
    flush_period_s: 1.0
    # regular expressions: also record discovered topics whose full name matches one (e.g.
    # ".*" for everything) [read-only]
    include: ['']
    # bag directory to create (must not exist, or be empty) [read-only]
    output: ''
    # subscription queue depth (messages) absorbing bursts [read-only]
    queue_depth: 1000
    # topics to record (relative names resolve in the node namespace); empty: every topic of
    # the contract [read-only]
    topics: ['']
