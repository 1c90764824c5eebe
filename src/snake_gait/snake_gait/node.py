"""gait_planner node: parameters in, one JointState target per gait row out (thin rclpy adapter).

All stepping logic lives in snake_gait.planner (and, with control:=cmd_vel, in
snake_gait.drive); what services and cmd_vel do to them is in snake_gait.control;
parameters are read and batches validated by snake_gait.settings. This node feeds
the cores time, joint_states and cmd_vel, publishes what they return on joint_targets
(positions rad, velocities rad/s) and reports their state through the diagnostics Updater.
It is event-driven: it steps on joint_states, cmd_vel, services and parameter changes, and
otherwise only on a one-shot wake set to the next time the cores name (a timed row's
deadline, a timeout, a predicted end of a move); no fixed-rate tick.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from snake_msgs_py import contract, diagnostics, messages, parameters, qos
from snake_msgs_py.errors import ContractError
from snake_msgs_py.intake import Batch, Intake
from snake_msgs_py.runtime import spin
from snake_msgs_py.wake import OneShot

from snake_gait import control, report
from snake_gait.arrival import lead_s
from snake_gait.drive import Drive
from snake_gait.errors import GaitConfigurationError, PlannerError, SnakeGaitError
from snake_gait.feedback import (COMMAND_WIRE_KEY, DRIVER_REJECT_KEY, DRIVER_STATUS_NAME,
                                 MAX_SERVO_CONFIG_BYTES, command_wire_s, driver_note)
from snake_gait.parameters import declare_parameters
from snake_gait.planner import GaitPlanner, Level, Phase, Target, report_time_s
from snake_gait.settings import Current, Staged, apply, stage, startup

# Before the first row: the joint_targets publisher's matched event starts the gait as soon
# as enough subscribers are there; this slow look (s) only covers a middleware without it.
SUBSCRIBER_POLL_S = 0.5
# cmd_vel is applied when it arrives, at most once per this period (s), whatever the input
# rate (teleop sends 10-20 Hz, nav2's controller 20 Hz); one that comes sooner waits for
# the next slot, and a newer one supersedes it.
CMD_VEL_MIN_PERIOD_S = 0.02
# servo_config and /diagnostics are taken at most once per these periods (s): the driver
# latches its configuration once and every node reports about once a second, so the limits
# only bound what a flood from another node costs. A slot hands over up to the topic's
# QoS depth of /diagnostics messages (another node's report does not hide the driver's).
SERVO_CONFIG_MIN_PERIOD_S = 0.1
# joint_states are taken at most once per this period (s), the newest: the driver polls at
# most 100 Hz.
JOINT_STATES_MIN_PERIOD_S = 0.005
DIAGNOSTICS_MIN_PERIOD_S = 0.05
# A serialised /diagnostics message longer than this (bytes) is dropped unread: the driver's
# report is a few hundred bytes, and deserialising is linear in the message's size.
MAX_DIAGNOSTICS_BYTES = 256 * 1024
# How often (s) the cmd_vel topic's publishers are looked at (count, types).
PUBLISHER_CHECK_S = 1.0
# Most statuses of one /diagnostics message looked at (each node sends one or two).
MAX_DIAGNOSTIC_STATUSES = 64


class GaitPlannerNode(Node):
    """Steps a gait table and publishes synchronised joint targets."""

    def __init__(self) -> None:
        super().__init__('gait_planner')
        declare_parameters(self)   # a bad override: GaitConfigurationError naming it
        # events by default, as in the robot process (every subscription comes through an
        # intake, so a flood costs the same on either executor).
        self.executor_kind = parameters.executor(self, 'events', GaitConfigurationError)
        p = self.get_parameter
        self._limit_deg = float(p('joint_limit_deg').value)
        self._gait_spec = str(p('gait').value)
        self._control = str(p('control').value)
        gait, config, self._serpenoid = startup(lambda name: p(name).value, self._control,
                                                self._gait_spec, self._limit_deg)
        by_cmd_vel = self._control == 'cmd_vel'
        self._planner = GaitPlanner(gait, config,
                                    autostart=bool(p('autostart').value) and not by_cmd_vel)
        self._drive: Drive | None = None
        if by_cmd_vel:
            try:
                self._drive = Drive(self._planner, control.steering_map(gait),
                                    timeout_s=float(p('cmd_vel_timeout_s').value))
            except SnakeGaitError as err:
                raise GaitConfigurationError(f'control cmd_vel: {err}') from err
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
        self._staged: Staged | None = None

        self._pub = self.create_publisher(
            JointState, contract.JOINT_TARGETS, qos.for_topic(contract.JOINT_TARGETS),
            event_callbacks=PublisherEventCallbacks(matched=self._on_targets_matched))
        self._diag = diagnostics.Updater(self, float(p('diagnostics_period_s').value),
                                         hardware_id='snake_gait')
        self._diag.add('gait planner', self._diagnose)
        # Every topic comes through an intake (snake_msgs_py.intake: on this node's executor a
        # flood from another node would cost a callback per message), serialised, at most
        # once per slot each.
        self._intake = Intake(self)
        self._intake.subscribe(JointState, contract.JOINT_STATES, JOINT_STATES_MIN_PERIOD_S,
                               self._on_joint_states)
        self._cmd_pending: bytes | None = None
        self._cmd_type: Any = Twist
        if self._drive is not None:
            stamped = bool(p('cmd_vel_stamped').value)
            self._cmd_type = TwistStamped if stamped else Twist
            self._cmd_type_name = 'geometry_msgs/msg/' + self._cmd_type.__name__
            # Deserialised only when applied: the newest of each slot.
            self._intake.subscribe(self._cmd_type, contract.CMD_VEL, CMD_VEL_MIN_PERIOD_S,
                                   self._on_cmd_vel)
            self.create_timer(PUBLISHER_CHECK_S, self._check_cmd_vel_publishers)
        # The servo driver's report, so a fault names the cause it sees (a rejected target,
        # a silent servo) and not only the joint that is off.
        self._driver_status = self.get_namespace().rstrip('/') + DRIVER_STATUS_NAME
        self._named_note = ''   # the driver's cause last logged for a hold or fault
        self._intake.subscribe(DiagnosticArray, contract.DIAGNOSTICS, DIAGNOSTICS_MIN_PERIOD_S,
                               self._on_diagnostics, keep=contract.QOS_DIAGNOSTICS.depth)
        # The driver's line (latched): a predicted row goes out its first command's wire
        # time earlier, so its frames land as the joints arrive at any baud rate.
        self._intake.subscribe(String, contract.SERVO_CONFIG, SERVO_CONFIG_MIN_PERIOD_S,
                               self._on_servo_config)
        self.create_service(Trigger, contract.GAIT_START, self._on_start)
        self.create_service(Trigger, contract.GAIT_STOP, self._on_stop)
        self.create_service(Trigger, contract.GAIT_STEP, self._on_step)
        parameters.on_set(self, self._check_batch)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        # One-shot: set after every step for the next time the cores name.
        self._wake = OneShot(self, self._step)
        self._wake.set(time.monotonic())
        self.get_logger().info(
            f'gait {gait.name!r}: {gait.rows_per_cycle} rows per cycle, {gait.joint_count}'
            f' joints, {config.stepping.value} stepping at {config.max_speed_deg_s:g} °/s'
            f' (ideal cycle {gait.cycle_time_s(config.max_speed_deg_s):.3f} s), cycles'
            f' {config.cycles or "forever"}, control {self._control}')

    # -- time, stepping and publishing ----------------------------------------------------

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

    def _step(self) -> None:
        """Advance the cores to now, publish what they return, then re-arm the one-shot wake."""
        if self._finished:
            return
        now = self._now_s()
        if not self._started:
            if (self._wait_for_subscriber
                    and self._pub.get_subscription_count() < self._min_subscribers):
                self._wake.set(now + SUBSCRIBER_POLL_S)
                return
            self._started = True
        try:
            if self._drive is not None:
                self._publish_targets(self._drive.tick(now))
                self._log_drive_events()
            self._publish_targets(self._planner.tick(now))
        except (SnakeGaitError, ContractError) as err:
            self._report_error(f'cannot step: {err}')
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
            self._diag.force_update()
        if phase is Phase.DONE and self._exit_when_done:
            self._finish()
            return
        wakes = [self._planner.next_wakeup_s(now)]
        if self._drive is not None:
            wakes.append(self._drive.next_wakeup_s())
        self._wake.set(min((w for w in wakes if w is not None), default=None))

    def _on_targets_matched(self, status: Any) -> None:
        """A joint_targets subscriber came or went: before the first row, see whether to start."""
        if not self._started and not self._finished:
            self._step()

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
        self._wake.set(None)
        self.get_logger().info(
            f'gait done: {self._planner.cycles_done} cycles, {self._planner.rows_published} rows')
        self._diag.force_update()
        self.context.try_shutdown()

    def _report_error(self, text: str) -> None:
        self._last_error = text
        self.get_logger().error(text, throttle_duration_sec=1.0)
        self._diag.force_update()

    # -- feedback -----------------------------------------------------------------------

    def _on_joint_states(self, batch: Batch) -> None:
        """The intake's newest joint_states (serialised): a measurement, then the next step."""
        now = self._now_s()
        raw = batch[-1]
        try:
            msg = messages.read_serialised_joint_state(raw, 'joint_states', len(self._names))
            stamp = msg.header.stamp
            delivery_s = (self.get_clock().now().nanoseconds - (stamp.sec * 10**9 + stamp.nanosec)) * 1e-9
            state = messages.read_joint_state(msg, self._names)
            # servo_driver's positions hold at the stamp: date them so, not by receipt.
            self._planner.measure(report_time_s(now, delivery_s), contract.rad_to_deg(state.positions))
        except (ContractError, SnakeGaitError) as err:
            self._bad_states += 1
            self._last_error = contract.cap_reason(f'joint_states rejected: {err}')
            self.get_logger().warning(self._last_error, throttle_duration_sec=1.0)
            return
        if self._started:
            self._step()

    def _on_servo_config(self, batch: Batch) -> None:
        """Take the wire time of a move's first servo command from the driver's configuration."""
        raw = batch[-1]
        try:
            if len(raw) > MAX_SERVO_CONFIG_BYTES:
                raise PlannerError(f'servo_config of {len(raw)} bytes; expected at most'
                                   f' {MAX_SERVO_CONFIG_BYTES}')
            wire_s = command_wire_s(deserialize_message(raw, String).data)
            if wire_s is not None:
                self._planner.configure(self._now_s(), command_wire_s=wire_s)
        except SnakeGaitError as err:
            self._report_error(contract.cap_reason(f'servo_config not used: {err}'))
            return
        lead = lead_s(self._planner.config)
        said = (f'its first command takes {wire_s * 1e3:.2f} ms on the line' if wire_s is not None
                else f'it does not give {COMMAND_WIRE_KEY}')
        self.get_logger().info(f'servo_config: {said}; a predicted row goes out {lead * 1e3:.2f} ms'
                               ' before the end of the move')

    def _on_diagnostics(self, batch: Batch) -> None:
        """Keep what the servo driver of this namespace reports as wrong (bounded: a few statuses)."""
        for raw in batch:
            if len(raw) <= MAX_DIAGNOSTICS_BYTES:
                self._read_diagnostics(deserialize_message(raw, DiagnosticArray))

    def _read_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status[:MAX_DIAGNOSTIC_STATUSES]:
            if status.name.startswith(self._driver_status):
                reject = next((kv.value for kv in status.values[:diagnostics.MAX_VALUES]
                               if kv.key == DRIVER_REJECT_KEY), '')
                note = driver_note(status.level == diagnostics.OK, status.message, reject)
                self._planner.driver_note = note
                self._name_late_cause(note)

    def _name_late_cause(self, note: str) -> None:
        """A hold or fault logged before the driver's report of its cause came (the driver's
        /diagnostics can trail the planner's own timeout on a busy machine): log the cause
        once, when it comes, so the planner's log names it either way."""
        phase = self._planner.phase
        if not note or phase not in (Phase.HELD, Phase.FAULTED) or note == self._named_note:
            if phase is Phase.RUNNING:
                self._named_note = ''
            return
        status = self._planner.status(self._now_s())
        if note in status.message:
            self._named_note = note   # the hold or fault message already says it
            return
        self._named_note = note
        self.get_logger().warning(f'{phase.value} at row {status.row} (cycle {status.cycle});'
                                  f' servo_driver reports: {note}')

    def _on_cmd_vel(self, batch: Batch) -> None:
        """The intake's command for this slot (the newest): apply it."""
        self._cmd_pending = batch[-1]
        self._apply_cmd_vel()

    def destroy_node(self) -> None:
        """Stop the intake (its thread and node), then the node."""
        self._intake.close()
        super().destroy_node()

    def _check_cmd_vel_publishers(self) -> None:
        """Report a second cmd_vel publisher or one of another type (on /diagnostics, logged once)."""
        if self._drive is None:
            return
        topic = self.resolve_topic_name(contract.CMD_VEL)
        types = [info.topic_type for info in self.get_publishers_info_by_topic(topic)]
        self._drive.set_topic_warning(control.publishers_warning(topic, self._cmd_type_name, types))
        self._log_drive_events()

    def _apply_cmd_vel(self) -> None:
        raw, self._cmd_pending = self._cmd_pending, None
        if self._drive is None or raw is None:
            return
        msg = deserialize_message(raw, self._cmd_type)
        stamped = isinstance(msg, TwistStamped)
        frame = msg.header.frame_id if stamped else None
        twist = msg.twist if stamped else msg
        lin, ang = twist.linear, twist.angular
        done = control.cmd_vel(self._drive, self._now_s(), (lin.x, lin.y, lin.z),
                               (ang.x, ang.y, ang.z), frame)
        if done.rejected:
            self._last_error = contract.cap_reason(f'cmd_vel rejected: {done.rejected}')
            self.get_logger().warning(self._last_error, throttle_duration_sec=1.0)
            return
        if done.error:
            self._report_error(done.error)
            return
        try:
            self._publish_targets(done.targets)
        except ContractError as err:
            self._report_error(f'hold target not sent: {err}')
        self._log_drive_events()
        if self._started:
            self._step()

    def _log_drive_events(self) -> None:
        """Log what cmd_vel control says once per episode (refusals, clamps, hand-overs)."""
        if self._drive is None:
            return
        events = self._drive.take_events()
        for level, text in events:
            if level is Level.OK:
                self.get_logger().info(text)
            else:
                self.get_logger().warning(text)
        if events:
            self._diag.force_update()

    # -- services -----------------------------------------------------------------------

    def _reply(self, response: Trigger.Response, ok: bool, message: str,
               resume: bool = False) -> Trigger.Response:
        """Answer a service call; ``resume`` (start, step) lets the node step (again) first."""
        if resume:
            self._started, self._finished = True, False
        response.success = ok
        response.message = message
        self.get_logger().info(message)
        self._diag.force_update()
        if self._started:
            self._step()
        return response

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok, message = control.start(self._planner, self._drive, self._now_s())
        self._log_drive_events()
        return self._reply(response, ok, message, resume=True)

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok, message, hold = control.stop(self._planner, self._drive, self._now_s())
        self._log_drive_events()
        if hold is not None:
            try:
                self._publish_targets([hold])
            except ContractError as err:
                self._report_error(f'hold target not sent: {err}')
        return self._reply(response, ok, message)

    def _on_step(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok, message = control.step(self._planner, self._drive, self._now_s())
        if ok:
            self._log_drive_events()
        return self._reply(response, ok, message, resume=True)

    # -- parameters ---------------------------------------------------------------------

    def _check_batch(self, params: Sequence[Parameter]) -> str:
        """Validate the whole batch, nothing applied yet ('' or why not); post-set applies it."""
        drive = self._drive
        current = Current(
            config=self._planner.config, joint_count=self._planner.gait.joint_count,
            gait_spec=self._gait_spec, serpenoid=self._serpenoid, limit_deg=self._limit_deg,
            drive=None if drive is None else (drive.timeout_s, drive.max_speed_deg_s),
            steering_for=None if drive is None else control.steering_map)
        try:
            staged = stage({param.name: param.value for param in params}, current)
            if staged.gait is not None and staged.steering is None:
                self._planner.check_gait(staged.gait)
        except SnakeGaitError as err:
            self._staged = None
            return str(err)
        self._staged = staged
        return ''

    def _on_parameters_set(self, params: list[Parameter]) -> None:
        """Apply the batch the on-set callback validated (it cannot fail any more)."""
        staged, self._staged = self._staged, None
        if staged is None:
            return
        if staged.exit_when_done is not None:
            self._exit_when_done = staged.exit_when_done
        if staged.serpenoid is not None:
            self._serpenoid = staged.serpenoid
        if staged.gait_spec is not None:
            self._gait_spec = staged.gait_spec
        line = apply(staged, self._planner, self._drive, self._now_s())
        if line:
            self.get_logger().info(line)
        if self._started:
            self._step()

    # -- diagnostics --------------------------------------------------------------------

    def _diagnose(self, stat: diagnostics.StatusWrapper) -> None:
        """The Updater's task: the planner's (or cmd_vel control's, if worse) state and figures."""
        now = self._now_s()
        s = self._planner.status(now)
        drive = self._drive.status(now) if self._drive is not None else None
        level, message = report.summary(s, drive)
        if not self._started and s.phase is Phase.RUNNING:
            level, message = diagnostics.WARN, (
                f'waiting for {self._min_subscribers} joint_targets subscriber(s),'
                f' have {self._pub.get_subscription_count()}')
        stat.summary(level, message)
        stat.update(report.planner_values(s, self._planner.config.cycles))
        stat.update({'rejected_joint_states': self._bad_states, 'last_error': self._last_error,
                     'control': self._control})
        stat.update(self._intake.values())
        if drive is not None and self._drive is not None:
            stat.update(report.drive_values(drive, self._drive.steering.gait_name))


def main(args: list[str] | None = None) -> None:
    """Entry point of the gait_planner executable (exit 2 on bad start-up configuration)."""
    sys.exit(spin.run(GaitPlannerNode, args))


if __name__ == '__main__':
    main()
