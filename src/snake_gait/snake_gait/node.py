"""gait_planner node: parameters in, one JointState target per gait row out (thin rclpy adapter).

All stepping logic lives in snake_gait.planner (and, with control:=cmd_vel, in
snake_gait.drive); this node feeds them time, joint_states and cmd_vel, publishes what they
return on joint_targets (positions rad, velocities rad/s) and reports their state on
/diagnostics.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from snake_msgs_py import contract, diagnostics, messages, qos, spin
from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S
from snake_msgs_py.errors import ContractError

from snake_gait.drive import DEFAULT_TIMEOUT_S, MAX_FRAME_ID_CHARS, Drive
from snake_gait.errors import DriveError, SnakeGaitError
from snake_gait.gaits import DEFAULT_GAIT, builtin_names, load_gait
from snake_gait.planner import GaitPlanner, Level, Phase, PlannerConfig, Stepping, Target
from snake_gait.serpenoid import SerpenoidParams
from snake_gait.tables import GaitTable

if TYPE_CHECKING:
    from snake_gait.steering import SteeringMap

_LEVELS = {Level.OK: diagnostics.OK, Level.WARN: diagnostics.WARN, Level.ERROR: diagnostics.ERROR}
_SEVERITY = {Level.OK: 0, Level.WARN: 1, Level.ERROR: 2}
CONTROLS = ('table', 'cmd_vel')

# Parameters that map one-to-one onto PlannerConfig fields.
_CONFIG_PARAMS = ('max_speed_deg_s', 'cycles', 'tolerance_deg', 'timeout_factor',
                  'min_timeout_s', 'feedback_max_age_s', 'timed_margin_s')
# Parameters of the serpenoid gait: parameter name -> SerpenoidParams field.
_SERPENOID_PARAMS = {
    'serpenoid_amplitude_deg': 'amplitude_deg', 'serpenoid_phase_lag_deg': 'phase_lag_deg',
    'serpenoid_frequency_hz': 'frequency_hz', 'serpenoid_offset_deg': 'offset_deg',
    'serpenoid_rows': 'rows_per_cycle', 'serpenoid_joints': 'joints',
}


def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


class GaitPlannerNode(Node):
    """Steps a gait table and publishes synchronised joint targets."""

    def __init__(self) -> None:
        super().__init__('gait_planner')
        d = ParameterDescriptor
        self.declare_parameter('gait', DEFAULT_GAIT, d(
            description='gait to run: a built-in name (' + ', '.join(builtin_names())
                        + ') or a YAML/CSV gait file (degrees); a change applies at the next'
                          ' cycle boundary'))
        self.declare_parameter('max_speed_deg_s', JOINT_SPEED_LIMIT_DEG_S, d(
            description='speed (°/s) of the joint with the largest move of each row',
            floating_point_range=_float_range(1.0, JOINT_SPEED_LIMIT_DEG_S)))
        self.declare_parameter('cycles', 0, d(
            description='gait cycles to run (0 = forever)',
            integer_range=[IntegerRange(from_value=0, to_value=1_000_000, step=1)]))
        self.declare_parameter('exit_when_done', False, d(
            description='after the last cycle log "gait done: <C> cycles, <R> rows" and exit 0'))
        self.declare_parameter('stepping', Stepping.CLOSED_LOOP.value, d(
            description='closed_loop: next row when every joint_states joint is within'
                        ' tolerance_deg of its target; timed: next row when the move time'
                        ' (max|Δθ| / max speed) has passed'))
        self.declare_parameter('tolerance_deg', 2.0, d(
            description='closed loop: a joint has arrived within this many degrees',
            floating_point_range=_float_range(0.1, 10.0)))
        self.declare_parameter('timeout_factor', 3.0, d(
            description='closed loop: fault when a move takes longer than move time × factor',
            floating_point_range=_float_range(1.0, 100.0)))
        self.declare_parameter('min_timeout_s', 1.0, d(
            description='closed loop: shortest move timeout (s), covers feedback latency',
            floating_point_range=_float_range(0.1, 60.0)))
        self.declare_parameter('feedback_max_age_s', 1.0, d(
            description='joint_states older than this (s) do not count as the current pose',
            floating_point_range=_float_range(0.01, 60.0)))
        self.declare_parameter('timed_margin_s', 0.0, d(
            description='timed stepping: extra time (s) added to every move for the serial'
                        ' line and the servos (0 = exactly max|Δθ| / max speed)',
            floating_point_range=_float_range(0.0, 10.0)))
        self.declare_parameter('autostart', True, d(
            description='start the gait at once (false: wait for gait/start or gait/step);'
                        ' control cmd_vel always waits for cmd_vel', read_only=True))
        self.declare_parameter('control', 'table', d(
            description='who drives: table (play the gait, start/stop by service) or cmd_vel'
                        ' (speed and steering from cmd_vel through the steering map)',
            read_only=True))
        self.declare_parameter('cmd_vel_timeout_s', DEFAULT_TIMEOUT_S, d(
            description='control cmd_vel: hold when no cmd_vel came for this long (s)',
            floating_point_range=_float_range(0.05, 10.0)))
        self.declare_parameter('cmd_vel_stamped', False, d(
            description='control cmd_vel: cmd_vel is geometry_msgs/TwistStamped (nav2) instead'
                        ' of geometry_msgs/Twist', read_only=True))
        self.declare_parameter('wait_for_subscriber', True, d(
            description='do not publish the first row until joint_targets has min_subscribers'
                        ' subscribers', read_only=True))
        self.declare_parameter('min_subscribers', 1, d(
            description='subscribers joint_targets needs before the first row (e.g. 2 for'
                        ' servo_driver and recorder, so the bag has row 1)', read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=100, step=1)]))
        self.declare_parameter('rate_hz', 100.0, d(
            description='stepping timer rate (Hz)', read_only=True,
            floating_point_range=_float_range(1.0, 1000.0)))
        self.declare_parameter('diagnostics_period_s', 1.0, d(
            description='period (s) of /diagnostics reports', read_only=True,
            floating_point_range=_float_range(0.05, 60.0)))
        self.declare_parameter('joint_limit_deg', JOINT_LIMIT_DEG, d(
            description='no target beyond ±this angle (deg); eq. 12 gives 45',
            read_only=True, floating_point_range=_float_range(1.0, JOINT_LIMIT_DEG)))

        sp = SerpenoidParams()
        self.declare_parameter('serpenoid_amplitude_deg', sp.amplitude_deg, d(
            description='serpenoid α (deg); α + |γ| must stay within the joint limit',
            floating_point_range=_float_range(0.1, JOINT_LIMIT_DEG)))
        self.declare_parameter('serpenoid_phase_lag_deg', sp.phase_lag_deg, d(
            description='serpenoid β (deg), phase lag between neighbouring joints',
            floating_point_range=_float_range(-360.0, 360.0)))
        self.declare_parameter('serpenoid_frequency_hz', sp.frequency_hz, d(
            description='serpenoid f = ω/2π (Hz); 0 = as fast as max_speed_deg_s allows',
            floating_point_range=_float_range(0.0, 10.0)))
        self.declare_parameter('serpenoid_offset_deg', sp.offset_deg, d(
            description='serpenoid γ (deg), turning offset',
            floating_point_range=_float_range(-JOINT_LIMIT_DEG, JOINT_LIMIT_DEG)))
        self.declare_parameter('serpenoid_rows', sp.rows_per_cycle, d(
            description='serpenoid rows (samples) per period',
            integer_range=[IntegerRange(from_value=3, to_value=360, step=1)]))
        self.declare_parameter('serpenoid_joints', sp.joints, d(
            description='serpenoid joint count (must match the running gait to switch)',
            integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))

        p = self.get_parameter
        self._limit_deg = float(p('joint_limit_deg').value)
        self._gait_spec = str(p('gait').value)
        self._serpenoid = self._serpenoid_params({})
        gait = load_gait(self._gait_spec, self._limit_deg, self._serpenoid)
        config = PlannerConfig(
            max_speed_deg_s=float(p('max_speed_deg_s').value), cycles=int(p('cycles').value),
            stepping=Stepping(str(p('stepping').value)),
            tolerance_deg=float(p('tolerance_deg').value),
            timeout_factor=float(p('timeout_factor').value),
            min_timeout_s=float(p('min_timeout_s').value),
            feedback_max_age_s=float(p('feedback_max_age_s').value),
            timed_margin_s=float(p('timed_margin_s').value),
            limit_deg=self._limit_deg)
        self._control = str(p('control').value)
        if self._control not in CONTROLS:
            raise SnakeGaitError(f'control {self._control!r}; expected one of {list(CONTROLS)}')
        by_cmd_vel = self._control == 'cmd_vel'
        self._planner = GaitPlanner(gait, config,
                                    autostart=bool(p('autostart').value) and not by_cmd_vel)
        self._drive: Drive | None = None
        if by_cmd_vel:
            self._drive = Drive(self._planner, self._steering_map(gait),
                                timeout_s=float(p('cmd_vel_timeout_s').value))
        self._names = contract.joint_names(gait.joint_count)
        self._exit_when_done = bool(p('exit_when_done').value)
        self._wait_for_subscriber = bool(p('wait_for_subscriber').value)
        self._min_subscribers = int(p('min_subscribers').value)
        self._started = False
        self._finished = False
        self._bad_states = 0
        self._last_error = ''
        self._last_phase: Phase | None = None
        self._last_warning = ''

        self._pub = self.create_publisher(JointState, contract.JOINT_TARGETS,
                                          qos.for_topic(contract.JOINT_TARGETS))
        self._diag_pub = self.create_publisher(
            DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
        self.create_subscription(JointState, contract.JOINT_STATES, self._on_joint_states,
                                 qos.for_topic(contract.JOINT_STATES))
        if self._drive is not None:
            stamped = bool(p('cmd_vel_stamped').value)
            self.create_subscription(TwistStamped if stamped else Twist, contract.CMD_VEL,
                                     self._on_cmd_vel, qos.for_topic(contract.CMD_VEL))
        self.create_service(Trigger, contract.GAIT_START, self._on_start)
        self.create_service(Trigger, contract.GAIT_STOP, self._on_stop)
        self.create_service(Trigger, contract.GAIT_STEP, self._on_step)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / float(p('rate_hz').value), self._on_tick)
        self.create_timer(float(p('diagnostics_period_s').value), self._publish_diagnostics)
        self.get_logger().info(
            f'gait {gait.name!r}: {gait.rows_per_cycle} rows per cycle, {gait.joint_count}'
            f' joints, {config.stepping.value} stepping at {config.max_speed_deg_s:g} °/s'
            f' (ideal cycle {gait.cycle_time_s(config.max_speed_deg_s):.3f} s), cycles'
            f' {config.cycles or "forever"}, control {self._control}')

    def _steering_map(self, gait: 'GaitTable') -> 'SteeringMap':
        """The shipped steering map of a gait; SnakeGaitError if it has none (cmd_vel needs one)."""
        from snake_gait.steering import steering_map_for
        steering = steering_map_for(gait)
        if steering is None:
            raise SnakeGaitError(
                f'gait {gait.name!r} has no steering map; control cmd_vel needs a gait that'
                ' has one (khan, serpenoid)')
        return steering

    # -- time and publishing ------------------------------------------------------------

    @staticmethod
    def _now_s() -> float:
        return time.monotonic()

    def _publish_targets(self, targets: Sequence[Target]) -> None:
        for target in targets:
            command = contract.validate_joint_vector(
                self._names, contract.deg_to_rad(target.positions_deg),
                contract.deg_to_rad(target.speeds_deg_s), self._names,
                require_velocities=True, limit_rad=contract.deg_to_rad([self._limit_deg])[0])
            msg = messages.joint_state(self.get_clock().now().to_msg(), command.names,
                                       command.positions, command.velocities)
            self._pub.publish(msg)
            kind = 'hold' if target.hold else f'cycle {target.cycle} row {target.row}'
            speeds = tuple(round(v, 2) for v in target.speeds_deg_s)
            self.get_logger().debug(f'{kind}: {target.positions_deg} deg at {speeds} °/s')

    def _on_tick(self) -> None:
        if self._finished:
            return
        now = self._now_s()
        if not self._started:
            if (self._wait_for_subscriber
                    and self._pub.get_subscription_count() < self._min_subscribers):
                return
            self._started = True
        try:
            if self._drive is not None:
                self._publish_targets(self._drive.tick(now))
                self._log_drive_events()
            self._publish_targets(self._planner.tick(now))
        except (SnakeGaitError, ContractError) as err:
            self._report_error(f'cannot step: {err}')
            return
        self._log_warning_once(now)
        phase = self._planner.phase
        if phase is not self._last_phase:
            self._last_phase = phase
            status = self._planner.status(now)
            if phase is Phase.FAULTED:
                self.get_logger().error(f'{status.message}; holding (gait/start retries the row)')
            else:
                self.get_logger().info(
                    f'{phase.value}: gait {status.gait}, cycle {status.cycle}, row {status.row}')
            self._publish_diagnostics()
        if phase is Phase.DONE and self._exit_when_done:
            self._finish()

    def _log_warning_once(self, now: float) -> None:
        """Log a planner warning (e.g. "no joint_states yet") once, when it first appears."""
        status = self._planner.status(now)
        if status.level is not Level.WARN:
            self._last_warning = ''
            return
        if status.message != self._last_warning:
            self._last_warning = status.message
            self.get_logger().warning(status.message)

    def _finish(self) -> None:
        """Log the summary and end the process cleanly (spin returns once the context is down)."""
        self._finished = True
        self.get_logger().info(
            f'gait done: {self._planner.cycles_done} cycles, {self._planner.rows_published} rows')
        self._publish_diagnostics()
        self.context.try_shutdown()

    def _report_error(self, text: str) -> None:
        self._last_error = text
        self.get_logger().error(text, throttle_duration_sec=1.0)
        self._publish_diagnostics()

    # -- feedback -----------------------------------------------------------------------

    def _on_joint_states(self, msg: JointState) -> None:
        now = self._now_s()
        try:
            state = messages.read_joint_state(msg, self._names)
            self._planner.measure(now, contract.rad_to_deg(state.positions))
        except (ContractError, SnakeGaitError) as err:
            self._bad_states += 1
            self._last_error = contract.cap_reason(f'joint_states rejected: {err}')
            self.get_logger().warning(self._last_error, throttle_duration_sec=1.0)
            return
        if self._started and not self._finished:
            self._on_tick()

    def _on_cmd_vel(self, msg) -> None:
        now = self._now_s()
        drive = self._drive
        twist = msg
        if isinstance(msg, TwistStamped):
            # Bounded before anything else: the frame is not used, its size is checked.
            frame = msg.header.frame_id
            if len(frame) > MAX_FRAME_ID_CHARS:
                self._reject_cmd_vel(
                    f'cmd_vel header.frame_id of {len(frame)} characters, starting'
                    f' {contract.quote(frame[:20])}; expected at most {MAX_FRAME_ID_CHARS}')
                return
            twist = msg.twist
        lin, ang = twist.linear, twist.angular
        try:
            targets = drive.command(now, (lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z))
        except DriveError as err:
            self._reject_cmd_vel(str(err), counted=True)
            return
        except SnakeGaitError as err:
            # A valid twist the planner could not take (a steering or planner limit).
            self._report_error(contract.cap_reason(f'cmd_vel not applied: {err}'))
            return
        try:
            self._publish_targets(targets)
        except ContractError as err:
            self._report_error(f'hold target not sent: {err}')
        self._log_drive_events()
        if self._started and not self._finished:
            self._on_tick()

    def _reject_cmd_vel(self, reason: str, counted: bool = False) -> None:
        if not counted:
            self._drive.reject(reason)
        self._last_error = contract.cap_reason(f'cmd_vel rejected: {reason}')
        self.get_logger().warning(self._last_error, throttle_duration_sec=1.0)

    def _log_drive_events(self) -> None:
        """Log what cmd_vel control says once per episode (refusals, clamps, hand-overs)."""
        events = self._drive.take_events()
        for level, text in events:
            if level is Level.OK:
                self.get_logger().info(text)
            else:
                self.get_logger().warning(text)
        if events:
            self._publish_diagnostics()

    # -- services -----------------------------------------------------------------------

    def _reply(self, response: Trigger.Response, ok: bool, message: str) -> Trigger.Response:
        response.success = ok
        response.message = message
        self.get_logger().info(message)
        self._publish_diagnostics()
        return response

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._drive is not None:
            # cmd_vel drives: gait/start hands control back to it (the next command resumes).
            ok, message = self._drive.service_start()
            self._log_drive_events()
            self._started = True
            self._finished = False
            return self._reply(response, ok, f'gait/start: {message}')
        ok, message = self._planner.start(self._now_s())
        self._started = True
        self._finished = False
        return self._reply(response, ok, f'gait/start: {message}')

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok, message, hold = self._planner.stop(self._now_s())
        if self._drive is not None:
            self._drive.service_stop()
            self._log_drive_events()
            message += '; cmd_vel ignored until gait/start'
        if hold is not None:
            try:
                self._publish_targets([hold])
            except ContractError as err:
                self._report_error(f'hold target not sent: {err}')
        return self._reply(response, ok, f'gait/stop: {message}')

    def _on_step(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok, message = self._planner.step(self._now_s())
        if ok and self._drive is not None:
            self._drive.service_stop()
            self._log_drive_events()
            message += '; cmd_vel ignored until gait/start'
        self._started = True
        self._finished = False
        return self._reply(response, ok, f'gait/step: {message}')

    # -- parameters ---------------------------------------------------------------------

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes: dict[str, object] = {}
        serpenoid_changes: dict[str, object] = {}
        gait_spec: str | None = None
        drive_changes: dict[str, float] = {}
        for param in params:
            name = param.name
            if self._drive is not None and name == 'max_speed_deg_s':
                # cmd_vel sets the joint speed; this is its ceiling.
                drive_changes['max_speed_deg_s'] = float(param.value)
                if self._planner.config.max_speed_deg_s > float(param.value):
                    changes[name] = param.value
            elif name == 'cmd_vel_timeout_s':
                drive_changes['timeout_s'] = float(param.value)
            elif name in _CONFIG_PARAMS:
                # Types and ranges are enforced by rclpy from the descriptors.
                changes[name] = param.value
            elif name == 'stepping':
                try:
                    changes['stepping'] = Stepping(str(param.value))
                except ValueError:
                    return SetParametersResult(
                        successful=False,
                        reason=f'stepping {param.value!r}; expected one of'
                               f' {[s.value for s in Stepping]}')
            elif name == 'gait':
                gait_spec = str(param.value)
            elif name in _SERPENOID_PARAMS:
                serpenoid_changes[_SERPENOID_PARAMS[name]] = param.value
            elif name == 'exit_when_done':
                self._exit_when_done = bool(param.value)
        gait = None
        serpenoid = self._serpenoid
        if gait_spec is not None or serpenoid_changes:
            spec = self._gait_spec if gait_spec is None else gait_spec
            try:
                serpenoid = self._serpenoid_params(serpenoid_changes)
                if gait_spec is not None or spec.strip() == 'serpenoid':
                    gait = load_gait(spec, self._limit_deg, serpenoid)
            except SnakeGaitError as err:
                return SetParametersResult(successful=False, reason=str(err))
        now = self._now_s()
        steering = None
        try:
            if gait is not None and self._drive is not None:
                steering = self._steering_map(gait)
            if gait is not None and gait.joint_count != self._planner.gait.joint_count:
                raise SnakeGaitError(
                    f'gait {gait.name!r} has {gait.joint_count} joints; the running gait has'
                    f' {self._planner.gait.joint_count}')
            if changes:
                self._planner.configure(now, **changes)
            if drive_changes and self._drive is not None:
                self._drive.configure(**drive_changes)
            if steering is not None:
                # The next cmd_vel requests the new gait's steered rows.
                self._drive.set_steering(steering)
                self.get_logger().info(f'gait {gait.name!r} steers the next cmd_vel')
            elif gait is not None:
                applied = self._planner.request_gait(gait)
                self.get_logger().info(
                    f'gait {gait.name!r} ' + ('selected' if applied else
                                              'will start at the next cycle boundary'))
        except SnakeGaitError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._serpenoid = serpenoid
        if gait_spec is not None:
            self._gait_spec = gait_spec
        return SetParametersResult(successful=True)

    def _serpenoid_params(self, changes: dict[str, object]) -> SerpenoidParams:
        """Serpenoid settings from the parameters, with pending changes applied; validated."""
        values = {field: self.get_parameter(name).value
                  for name, field in _SERPENOID_PARAMS.items()}
        values.update(changes)
        return SerpenoidParams(**values).validated(self._limit_deg)

    # -- diagnostics --------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now = self._now_s()
        s = self._planner.status(now)
        level, message = _LEVELS[s.level], s.message
        drive = self._drive.status(now) if self._drive is not None else None
        if drive is not None and _SEVERITY[drive.level] >= _SEVERITY[s.level]:
            level, message = _LEVELS[drive.level], drive.message
        if not self._started and s.phase is Phase.RUNNING:
            level, message = diagnostics.WARN, (
                f'waiting for {self._min_subscribers} joint_targets subscriber(s),'
                f' have {self._pub.get_subscription_count()}')
        values = {
            'state': s.phase.value, 'gait': s.gait, 'cycle': s.cycle, 'row': s.row,
            'cycles_done': s.cycles_done, 'cycles': self._planner.config.cycles,
            'rows_published': s.rows_published, 'stepping': s.stepping.value,
            'max_speed_deg_s': s.max_speed_deg_s,
            'last_move_time_s': '' if s.last_move_time_s is None else s.last_move_time_s,
            'last_spread_ms': '' if s.last_spread_ms is None else s.last_spread_ms,
            'pending_gait': s.pending_gait or '', 'fault': s.fault or '',
            'hold_reason': s.hold_reason or '',
            'feedback_age_s': '' if s.feedback_age_s is None else round(s.feedback_age_s, 3),
            'rejected_joint_states': self._bad_states, 'last_error': self._last_error,
            'control': self._control,
        }
        if drive is not None:
            plan = drive.plan
            values.update({
                'cmd_vel_state': drive.state.value, 'cmd_vel_commands': drive.commands,
                'cmd_vel_rejected': drive.rejected, 'cmd_vel_last_reject': drive.last_reject,
                'cmd_vel_age_s': '' if drive.command_age_s is None else round(
                    drive.command_age_s, 3),
                'steering_map': self._drive.steering.gait_name,
            })
            if plan is not None:
                values.update({
                    'cmd_linear_x_m_s': plan.requested_speed_m_s,
                    'cmd_curvature_per_m': plan.requested_curvature_per_m,
                    'speed_m_s': plan.speed_m_s, 'top_speed_m_s': plan.top_speed_m_s,
                    'curvature_per_m': plan.curvature_per_m, 'bias_deg': plan.point.bias_deg,
                    'joint_speed_deg_s': plan.speed_deg_s,
                    'speed_clamped': plan.speed_clamped,
                    'curvature_clamped': plan.curvature_clamped,
                })
        status = diagnostics.status(f'{self.get_fully_qualified_name()}: gait planner', level, message,
                                    hardware_id='snake_gait', values=values)
        self._diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))


def main(args: list[str] | None = None) -> None:
    """Entry point of the gait_planner executable (exit 2 on a bad start-up parameter)."""
    try:
        spin.run(GaitPlannerNode, args)
    except SnakeGaitError as err:
        print(f'gait_planner: {err}', file=sys.stderr)
        sys.exit(2)


if __name__ == '__main__':
    main()
