"""The gait_planner node's parameters: names, defaults, descriptions and ranges (rclpy descriptors).

Ranges live only in the descriptors (rclpy enforces them at start and on every change);
what a range cannot say is checked by snake_gait.settings.
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S
from snake_msgs_py.parameters import declare_renamed, descriptor

from snake_gait.drive import DEFAULT_TIMEOUT_S
from snake_gait.gaits import DEFAULT_GAIT, builtin_names
from snake_gait.planner import PlannerConfig, Stepping
from snake_gait.errors import GaitConfigurationError
from snake_gait.planner_types import MAX_TARGET_LATENCY_S
from snake_gait.serpenoid import SerpenoidParams


def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def declare_parameters(n: Node) -> None:
    """Declare every gait_planner parameter with its descriptor (ranges, read-only)."""
    d = ParameterDescriptor
    n.declare_parameter('gait', DEFAULT_GAIT, d(
        description='gait to run: a built-in name (' + ', '.join(builtin_names())
                    + ') or a YAML/CSV gait file (degrees); a change applies at the next'
                      ' cycle boundary'))
    n.declare_parameter('max_speed_deg_s', JOINT_SPEED_LIMIT_DEG_S, d(
        description='speed (°/s) of the joint with the largest move of each row',
        floating_point_range=_float_range(1.0, JOINT_SPEED_LIMIT_DEG_S)))
    n.declare_parameter('cycles', 0, d(
        description='gait cycles to run (0 = forever)',
        integer_range=[IntegerRange(from_value=0, to_value=1_000_000, step=1)]))
    n.declare_parameter('exit_when_done', False, d(
        description='after the last cycle log "gait done: <C> cycles, <R> rows" and exit 0'))
    n.declare_parameter('stepping', Stepping.CLOSED_LOOP.value, d(
        description='closed_loop: next row when every joint_states joint is within'
                    ' tolerance_deg of its target; timed: next row when the move time'
                    ' (max|Δθ| / max speed) has passed'))
    n.declare_parameter('tolerance_deg', 2.0, d(
        description='closed loop: a joint has arrived within this many degrees',
        floating_point_range=_float_range(0.1, 10.0)))
    n.declare_parameter('timeout_factor', 3.0, d(
        description='closed loop: fault when a move takes longer than move time × factor',
        floating_point_range=_float_range(1.0, 100.0)))
    n.declare_parameter('min_timeout_s', 1.0, d(
        description='closed loop: shortest move timeout (s), covers feedback latency',
        floating_point_range=_float_range(0.1, 60.0)))
    n.declare_parameter('feedback_max_age_s', 1.0, d(
        description='joint_states older than this (s) do not count as the current pose',
        floating_point_range=_float_range(0.01, 60.0)))
    n.declare_parameter('timed_margin_s', 0.0, d(
        description='timed stepping: extra time (s) added to every move for the serial'
                    ' line and the servos (0 = exactly max|Δθ| / max speed)',
        floating_point_range=_float_range(0.0, 10.0)))
    n.declare_parameter('predict_arrival', PlannerConfig().predict_arrival, d(
        description='closed loop: send the next row target_latency_s plus the first servo'
                    " command's wire time (servo_config) before the end of the move predicted"
                    ' from the last two joint_states (every joint keeping its speed), and not'
                    ' before it, instead of on the report within tolerance; a joint that lags'
                    ' gives no prediction and still faults on the timeout'))
    # Was predict_lead_s, which held the first frame's wire time at 9600 baud too; the wire
    # time now comes from servo_config for the driver's baud rate.
    declare_renamed(n, 'target_latency_s', 'predict_lead_s', PlannerConfig().target_latency_s,
                    descriptor('predict_arrival: the least time (s) from publishing a row to its'
                               ' first byte on the servo line (DDS, the driver\'s plan and write);'
                               ' the row goes out this plus the wire time of its first servo'
                               ' command (servo_config) before the predicted end, so its first'
                               ' frame lands as the joints arrive: more supersedes their last'
                               ' degrees, less costs cycle time',
                               float_range=(0.0, MAX_TARGET_LATENCY_S)),
                    GaitConfigurationError)
    n.declare_parameter('autostart', True, d(
        description='start the gait at once (false: wait for gait/start or gait/step);'
                    ' control cmd_vel always waits for cmd_vel', read_only=True))
    n.declare_parameter('control', 'table', d(
        description='who drives: table (play the gait, start/stop by service) or cmd_vel'
                    ' (speed and steering from cmd_vel through the steering map)',
        read_only=True))
    n.declare_parameter('cmd_vel_timeout_s', DEFAULT_TIMEOUT_S, d(
        description='control cmd_vel: hold when no cmd_vel came for this long (s)',
        floating_point_range=_float_range(0.05, 10.0)))
    n.declare_parameter('cmd_vel_stamped', False, d(
        description='control cmd_vel: cmd_vel is geometry_msgs/TwistStamped (nav2) instead'
                    ' of geometry_msgs/Twist', read_only=True))
    n.declare_parameter('wait_for_subscriber', True, d(
        description='do not publish the first row until joint_targets has min_subscribers'
                    ' subscribers', read_only=True))
    n.declare_parameter('min_subscribers', 1, d(
        description='subscribers joint_targets needs before the first row (e.g. 2 for'
                    ' servo_driver and recorder, so the bag has row 1)', read_only=True,
        integer_range=[IntegerRange(from_value=1, to_value=100, step=1)]))
    n.declare_parameter('diagnostics_period_s', 1.0, d(
        description='period (s) of /diagnostics reports', read_only=True,
        floating_point_range=_float_range(0.05, 60.0)))
    n.declare_parameter('joint_limit_deg', JOINT_LIMIT_DEG, d(
        description='no target beyond ±this angle (deg); eq. 12 gives 45',
        read_only=True, floating_point_range=_float_range(1.0, JOINT_LIMIT_DEG)))

    sp = SerpenoidParams()
    n.declare_parameter('serpenoid_amplitude_deg', sp.amplitude_deg, d(
        description='serpenoid α (deg); α + |γ| must stay within the joint limit',
        floating_point_range=_float_range(0.1, JOINT_LIMIT_DEG)))
    n.declare_parameter('serpenoid_phase_lag_deg', sp.phase_lag_deg, d(
        description='serpenoid β (deg), phase lag between neighbouring joints',
        floating_point_range=_float_range(-360.0, 360.0)))
    n.declare_parameter('serpenoid_frequency_hz', sp.frequency_hz, d(
        description='serpenoid f = ω/2π (Hz); 0 = as fast as max_speed_deg_s allows',
        floating_point_range=_float_range(0.0, 10.0)))
    n.declare_parameter('serpenoid_offset_deg', sp.offset_deg, d(
        description='serpenoid γ (deg), turning offset',
        floating_point_range=_float_range(-JOINT_LIMIT_DEG, JOINT_LIMIT_DEG)))
    n.declare_parameter('serpenoid_rows', sp.rows_per_cycle, d(
        description='serpenoid rows (samples) per period',
        integer_range=[IntegerRange(from_value=3, to_value=360, step=1)]))
    n.declare_parameter('serpenoid_joints', sp.joints, d(
        description='serpenoid joint count (must match the running gait to switch)',
        integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))
