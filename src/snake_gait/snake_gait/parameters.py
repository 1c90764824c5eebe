"""The gait_planner node's parameters: names, defaults, descriptions and ranges.

Declared with the stack's one parameter toolkit (snake_msgs_py.parameters). Ranges live
only in the descriptors (rclpy enforces them at start and on every change); what a range
cannot say is checked by snake_gait.settings.
"""

from __future__ import annotations

import functools

from rclpy.node import Node

from snake_msgs_py import parameters
from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S

from snake_gait.drive import DEFAULT_TIMEOUT_S
from snake_gait.errors import GaitConfigurationError
from snake_gait.gaits import DEFAULT_GAIT, builtin_names
from snake_gait.planner import PlannerConfig, Stepping
from snake_gait.planner_types import MAX_TARGET_LATENCY_S
from snake_gait.serpenoid import SerpenoidParams


def declare_parameters(n: Node) -> None:
    """Declare every gait_planner parameter with its descriptor (ranges, read-only).

    An override of the wrong type or out of its range is a GaitConfigurationError naming it.
    """
    declare = functools.partial(parameters.declare, n, error=GaitConfigurationError)
    d = parameters.descriptor
    declare('gait', DEFAULT_GAIT, d(
        'gait to run: a built-in name (' + ', '.join(builtin_names())
        + ') or a YAML/CSV gait file (degrees); a change applies at the next'
          ' cycle boundary'))
    declare('max_speed_deg_s', JOINT_SPEED_LIMIT_DEG_S, d(
        'speed (°/s) of the joint with the largest move of each row',
        float_range=(1.0, JOINT_SPEED_LIMIT_DEG_S)))
    declare('cycles', 0, d(
        'gait cycles to run (0 = forever)',
        int_range=(0, 1_000_000)))
    declare('exit_when_done', False, d(
        'after the last cycle log "gait done: <C> cycles, <R> rows" and exit 0'))
    declare('stepping', Stepping.CLOSED_LOOP.value, d(
        'closed_loop: next row when every joint_states joint is within'
        ' tolerance_deg of its target; timed: next row when the move time'
        ' (max|Δθ| / max speed) has passed'))
    declare('tolerance_deg', 2.0, d(
        'closed loop: a joint has arrived within this many degrees',
        float_range=(0.1, 10.0)))
    declare('timeout_factor', 3.0, d(
        'closed loop: fault when a move takes longer than move time × factor',
        float_range=(1.0, 100.0)))
    declare('min_timeout_s', 1.0, d(
        'closed loop: shortest move timeout (s), covers feedback latency',
        float_range=(0.1, 60.0)))
    declare('feedback_max_age_s', 1.0, d(
        'joint_states older than this (s) do not count as the current pose',
        float_range=(0.01, 60.0)))
    declare('timed_margin_s', 0.0, d(
        'timed stepping: extra time (s) added to every move for the serial'
        ' line and the servos (0 = exactly max|Δθ| / max speed)',
        float_range=(0.0, 10.0)))
    declare('predict_arrival', PlannerConfig().predict_arrival, d(
        'closed loop: send the next row target_latency_s plus the first servo'
        " command's wire time (servo_config) before the end of the move predicted"
        ' from the last two joint_states (every joint keeping its speed), and not'
        ' before it, instead of on the report within tolerance; a joint that lags'
        ' gives no prediction and still faults on the timeout'))
    # Was predict_lead_s, which held the first frame's wire time at 9600 baud too; the wire
    # time now comes from servo_config for the driver's baud rate.
    parameters.declare_renamed(
        n, 'target_latency_s', 'predict_lead_s', PlannerConfig().target_latency_s,
        d('predict_arrival: the least time (s) from publishing a row to its first byte on the'
          ' servo line (DDS, the driver\'s plan and write); the row goes out this plus the wire'
          ' time of its first servo command (servo_config) before the predicted end, so its'
          ' first frame lands as the joints arrive: more supersedes their last degrees, less'
          ' costs cycle time', float_range=(0.0, MAX_TARGET_LATENCY_S)),
        GaitConfigurationError)
    declare('autostart', True, d(
        'start the gait at once (false: wait for gait/start or gait/step);'
        ' control cmd_vel always waits for cmd_vel', read_only=True))
    declare('control', 'table', d(
        'who drives: table (play the gait, start/stop by service) or cmd_vel'
        ' (speed and steering from cmd_vel through the steering map)',
        read_only=True))
    declare('cmd_vel_timeout_s', DEFAULT_TIMEOUT_S, d(
        'control cmd_vel: hold when no cmd_vel came for this long (s)',
        float_range=(0.05, 10.0)))
    declare('cmd_vel_stamped', False, d(
        'control cmd_vel: cmd_vel is geometry_msgs/TwistStamped (nav2) instead'
        ' of geometry_msgs/Twist', read_only=True))
    declare('wait_for_subscriber', True, d(
        'do not publish the first row until joint_targets has min_subscribers'
        ' subscribers', read_only=True))
    declare('min_subscribers', 1, d(
        'subscribers joint_targets needs before the first row (e.g. 2 for'
        ' servo_driver and recorder, so the bag has row 1)', read_only=True,
        int_range=(1, 100)))
    declare('diagnostics_period_s', 1.0, d(
        'period (s) of /diagnostics reports', read_only=True,
        float_range=(0.05, 60.0)))
    declare('joint_limit_deg', JOINT_LIMIT_DEG, d(
        'no target beyond ±this angle (deg); eq. 12 gives 45',
        read_only=True, float_range=(1.0, JOINT_LIMIT_DEG)))

    sp = SerpenoidParams()
    declare('serpenoid_amplitude_deg', sp.amplitude_deg, d(
        'serpenoid α (deg); α + |γ| must stay within the joint limit',
        float_range=(0.1, JOINT_LIMIT_DEG)))
    declare('serpenoid_phase_lag_deg', sp.phase_lag_deg, d(
        'serpenoid β (deg), phase lag between neighbouring joints',
        float_range=(-360.0, 360.0)))
    declare('serpenoid_frequency_hz', sp.frequency_hz, d(
        'serpenoid f = ω/2π (Hz); 0 = as fast as max_speed_deg_s allows',
        float_range=(0.0, 10.0)))
    declare('serpenoid_offset_deg', sp.offset_deg, d(
        'serpenoid γ (deg), turning offset',
        float_range=(-JOINT_LIMIT_DEG, JOINT_LIMIT_DEG)))
    declare('serpenoid_rows', sp.rows_per_cycle, d(
        'serpenoid rows (samples) per period',
        int_range=(3, 360)))
    declare('serpenoid_joints', sp.joints, d(
        'serpenoid joint count (must match the running gait to switch)',
        int_range=(1, 64)))
