"""servo_driver node: a thin ROS adapter around a board's core (parameters in, messages out).

A managed (lifecycle) node, as a driver that owns hardware usually is: configure opens the
port and runs the start-up plausibility check (up to configure_timeout_s), activate lets
target frames through, deactivate holds (nothing is written, no polls, so no joint_states:
a closed-loop planner holds until gait/start after activation), cleanup closes the port,
shutdown closes it from any state. With autostart (the default) the node takes itself to
active: it services the port as it always did (opening, reconnecting, checking) until the
check passes, then configures and activates, so users that never drive the lifecycle see no
change. servo/enable stays the emergency stop in every state.

No polling timer: the port is serviced when reply bytes arrive (common.port_watch: a reader
thread wakes the executor through a guard condition), when a target arrives, and at the
time the core names for its next work (a poll round at poll_rate_hz, a reply's deadline, a
follow-up frame, a reopen attempt: ServoCore.next_due_s), so an idle line costs nothing
between poll rounds.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any, Sequence

from rcl_interfaces.msg import ParameterType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String, UInt8MultiArray
from std_srvs.srv import SetBool, Trigger

from snake_msgs_py import cdr, contract, diagnostics, messages, parameters, qos
from snake_msgs_py.errors import ContractError
from snake_msgs_py.intake import Batch, Intake
from snake_msgs_py.parameters import descriptor
from snake_msgs_py.runtime import spin
from snake_msgs_py.wake import Handoff, OneShot

from snake_servo_driver import boards
from snake_servo_driver.common import clocks, report
from snake_servo_driver.common.interface import ServoCore, Written
from snake_servo_driver.common.port_watch import PortWatch
from snake_servo_driver.common.params import MIN_POLL_RATE_HZ, BoardParams
from snake_servo_driver.common.targets import MAX_LIMIT_DEG, MIN_LIMIT_DEG
from snake_servo_driver.errors import ServoConfigurationError, ServoDriverError

# Longest device path accepted for ``port`` (Linux PATH_MAX).
MAX_PORT_CHARS = 4096
# joint_targets are handed over at most once per this period (s), all that waited in order:
# the planner sends a row at a time (tens of ms apart at least), so the limit only bounds
# what a flood from another node costs (at most the QoS depth a slot).
TARGETS_MIN_PERIOD_S = 0.005


def _poll_rate_reason(rate_hz: float) -> str:
    """Why a poll rate is refused ('' if it is fine)."""
    if rate_hz >= MIN_POLL_RATE_HZ:
        return ''
    return (f'poll_rate_hz {rate_hz:g}: below {MIN_POLL_RATE_HZ:g} rounds/s the replies are older than'
            ' the 0.5 s after which joint_states count as stopped (0 stops them and the check of the'
            f' device after a reconnect); expected {MIN_POLL_RATE_HZ:g}-100')


def port_change_reason(port: object) -> str:
    """Why ``port`` cannot become the driver's device path ('' if it can)."""
    if not isinstance(port, str) or not port:
        return f'port {contract.quote(port)}: expected a device path'
    if len(port) > MAX_PORT_CHARS or '\0' in port:
        return f'port {contract.quote(port)}: not a device path'
    if not os.path.exists(port):
        # Keep the current device rather than switch to nothing.
        return f'port {contract.quote(port)} does not exist; keeping the current port'
    return ''


class ServoDriverNode(LifecycleNode):
    """joint_targets -> SC16A frames on a serial port; position replies -> joint_states.

    servo_commands: one message per write burst (the bytes written by one serial service
    call: a move's burst, a follow-up frame, or a poll round's requests), published
    right after the write; layout.dim has one entry per write, its label the clock around the
    write call (contract.WRITE_LABEL_PREFIX). servo_config: the configuration
    (the board's params.configuration), latched. The bytes of one message leave the wire back to back, 10 bits per
    byte at ``baudrate`` (8N1), the first when the line is free (at most one poll round's
    bytes after the publish); so byte i of a message left the wire (i + 1) × 10 / baud s after
    its first byte began.

    joint_states: one message per poll round; each position is the joint's last report moved
    on by its move plan to header.stamp (sc16a.tracking.MoveTracker.estimate_deg), so the joints
    are seen at one time, not each as last read, up to a round apart.
    """

    def __init__(self) -> None:
        super().__init__('servo_driver')
        # An override out of its descriptor's range or of the wrong type: exit 2 naming it.
        self._board: BoardParams = self._declare_parameters()
        self._setup()

    def _declare_parameters(self) -> BoardParams:
        """Declare every parameter, the chosen board's too (rclpy enforces the descriptors'
        ranges at start and on set); the chosen board's params module."""
        P = ParameterType

        def declare(name: str, default: Any, desc: Any) -> None:
            parameters.declare(self, name, default, desc, ServoConfigurationError)

        declare('board', 'sc16a', descriptor(
            'Servo board: sc16a (Cytron SC16A, paper) or dynamixel (ROBOTIS X series, Protocol 2.0'
            ' through dynamixel-sdk, e.g. on a U2D2)', P.PARAMETER_STRING, read_only=True,
            constraints=' or '.join(boards.BOARDS)))
        declare('port', '', descriptor(
            'Serial device of the board (SC16A, U2D2, or board_sim\'s/dxl_sim\'s pseudo-terminal); a'
            ' symlink such as /dev/serial/by-id/... is resolved at every open. Settable at run time:'
            ' the driver closes the old device and checks the new one before any position frame',
            P.PARAMETER_STRING, constraints='an existing device path'))
        declare('joint_limit_deg', MAX_LIMIT_DEG, descriptor(
            f'Symmetric joint limit in degrees (paper eq. 12: at most 45; at least {MIN_LIMIT_DEG:g},'
            ' tighter refuses every gait row); at run time only tighter',
            P.PARAMETER_DOUBLE, float_range=(MIN_LIMIT_DEG, MAX_LIMIT_DEG)))
        declare('poll_rate_hz', 30.0, descriptor(
            'Position poll rounds per second (every joint once per round); a change applies at'
            f' once. Below {MIN_POLL_RATE_HZ:g} the replies go stale between rounds (joint_states'
            ' stopped)', P.PARAMETER_DOUBLE, float_range=(MIN_POLL_RATE_HZ, 100.0)))
        declare('diagnostics_period_s', 1.0, descriptor(
            'Period of /diagnostics (s)', P.PARAMETER_DOUBLE, read_only=True, float_range=(0.1, 60.0)))
        declare('autostart', True, descriptor(
            'Take the node to active by itself once the port is open and checked (false: wait for'
            ' configure and activate, e.g. ros2 lifecycle set)', P.PARAMETER_BOOL, read_only=True))
        declare('configure_timeout_s', 5.0, descriptor(
            'Longest the configure transition waits for the port to open and pass the start-up'
            ' check (s); then it fails and the node stays unconfigured',
            P.PARAMETER_DOUBLE, read_only=True, float_range=(0.1, 120.0)))
        self.executor_kind = parameters.executor(self, 'events', ServoConfigurationError)
        board = boards.load(self.get_parameter('board').value)
        board.declare(self)
        return board

    def _setup(self) -> None:
        """The core, topics, services and timers from the declared parameters."""
        g = self.get_parameter
        self._port = g('port').value
        self.board = g('board').value
        self._names = contract.joint_names(max(1, len(g(self._board.COUNT_PARAMETER).value)))
        self.core: ServoCore = self._board.make_core(self, self._names, self._port, _poll_rate_reason)
        self._states = self.create_publisher(JointState, contract.JOINT_STATES, qos.STATES)
        self._commands = self.create_publisher(UInt8MultiArray, contract.SERVO_COMMANDS, qos.COMMANDS)
        # What the bag review needs to time the bytes as the board did, once, latched.
        self._config = self.create_publisher(String, contract.SERVO_CONFIG, qos.LATCHED)
        self._config.publish(String(data=json.dumps(self._board.configuration(self.core),
                                                    separators=(',', ':'))))
        # Through an intake (snake_msgs_py.intake): on the EventsExecutor a flood from another
        # node would queue a callback per message ahead of the serial port's. A slot hands
        # over what waited, in order (up to the QoS depth); newest wins in the core.
        self._intake = Intake(self)
        self._intake.subscribe(JointState, contract.JOINT_TARGETS, TARGETS_MIN_PERIOD_S,
                               self._on_targets, keep=contract.QOS_COMMANDS.depth)
        self.create_service(SetBool, contract.SERVO_ENABLE, self._on_enable)
        self.create_service(Trigger, contract.SERVO_REBOOT, self._on_reboot)
        # Event-driven serial work: when reply bytes arrive (the reader thread hands the
        # serial service to the executor: wake.Handoff), when a target arrives, and when the
        # core next has work due.
        self._port_watch = PortWatch(Handoff(self, self._service).post, name='servo-port-watch')
        self._wake = OneShot(self, self._service)
        self._diagnostics = diagnostics.Updater(self, g('diagnostics_period_s').value, self._port)
        self._diagnostics.add(self.core.task_name, self._diagnose)
        parameters.on_set(self, self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._was_open = False
        self._was_checked = False
        self._episode: tuple[int, str] = (report.OK, '')
        # Serial work happens while active, and (autostart) before the first configure.
        self._autostarting = bool(g('autostart').value)
        self._active = False
        self.get_logger().info(self._board.started_line(self, self._port))
        self._wake.set(time.monotonic())   # the first open attempt

    # ---- lifecycle -----------------------------------------------------------------------
    def _state(self) -> str:
        return str(self._state_machine.current_state[1])

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the port and run the start-up check; FAILURE (unconfigured, port closed) if it does not pass in time."""
        deadline = time.monotonic() + self.get_parameter('configure_timeout_s').value
        while not self.core.checked and time.monotonic() < deadline:
            self._service_port()
            if not self.core.checked:
                time.sleep(0.005)   # the serial service's own pace while waiting for replies
        if not self.core.checked:
            reason = self.core.link_state if not self.core.is_open else self.core.check_state()
            self.get_logger().error(contract.cap_reason(f'configure failed: port {self._port}: {reason}'))
            self.core.close()
            self._was_open = self._was_checked = False
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f'configured: port {self._port} open and checked')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Let target frames through (and polls, so joint_states flow)."""
        self._active = True
        self.get_logger().info('active: target frames allowed')
        self._wake.set(time.monotonic())   # polls resume now
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Hold: write nothing until activated again (targets meanwhile are refused)."""
        self._active = False
        self.get_logger().warning('inactive: holding, nothing is written to the port')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the port."""
        self._active = False
        self.core.close()
        self._was_open = self._was_checked = False
        self.get_logger().info(f'cleaned up: port {self._port} closed')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the port, from any state."""
        return self.on_cleanup(state)

    def _autostart(self) -> None:
        """Once the port passed its check: configure and activate (autostart)."""
        self._autostarting = False
        if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            self.trigger_activate()

    # ---- callbacks -----------------------------------------------------------------------
    def _on_targets(self, batch: Batch) -> None:
        """The intake's joint_targets (serialised, oldest first): each to the core, then the line."""
        # Before autostart's first activation targets queue as they always did (the core
        # holds them until the check passes); after a deactivate or cleanup they are refused.
        if not (self._active or self._autostarting):
            self.get_logger().warning(f'servo_driver is {self._state()}: target not taken',
                                      throttle_duration_sec=1.0)
            return
        taken = False
        for raw in batch:
            # Sizes first, unread; then submit_target checks the rest and caps its reason.
            try:
                msg = messages.read_serialised_joint_state(raw, 'joint_targets', len(self._names))
            except ContractError as err:
                reason = self.core.refuse_target(str(err), time.monotonic())
            else:
                reason = self.core.submit_target(msg.name, msg.position, msg.velocity, time.monotonic())
            if reason:
                self.get_logger().error(contract.cap_reason(reason), throttle_duration_sec=1.0)
            else:
                taken = True
        if taken:
            self._service()   # a free line takes the target now

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.core.set_enabled(request.data)
        response.success = True
        response.message = self._board.ENABLED_TEXT if request.data else self._board.DISABLED_TEXT
        self.get_logger().warning(response.message)
        self._publish_written()
        self._arm()
        return response

    def _on_reboot(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        # As targets: allowed while autostart brings the node up (a servo with a hardware
        # error may need it to pass its check), refused after a deactivate or cleanup.
        if not (self._active or self._autostarting):
            response.success, response.message = False, f'servo_driver is {self._state()}: nothing is written'
            return response
        response.success, response.message = self.core.reboot()
        (self.get_logger().warning if response.success else self.get_logger().error)(
            f'servo/reboot: {response.message}')
        self._publish_written()
        self._arm()
        return response

    def _publish_written(self) -> None:
        chunks = self.core.take_written()
        if chunks:
            # One message per write burst (see the class docstring for the byte timing), each
            # write's time (the core's clock) moved onto the ROS clock.
            offset = clocks.offset_ns(time.monotonic, lambda: self.get_clock().now().nanoseconds)
            times = [(round(c.before * 1e9) + offset, round(c.after * 1e9) + offset)
                     if isinstance(c, Written) else None for c in chunks]
            self._commands.publish(messages.servo_commands(chunks, times))

    def _service(self) -> None:
        """The serial work due now; then wait for the next reply byte or the core's next due time."""
        if self._active:
            self._service_port()
        elif self._autostarting:
            self._service_port()
            if self.core.checked:
                self._autostart()
        self._arm()

    def _arm(self) -> None:
        """Watch the port and set the wake for the core's next work (nothing while inactive)."""
        if not (self._active or self._autostarting):
            self._port_watch.watch(None)
            self._wake.set(None)
            return
        now = time.monotonic()
        due = self.core.next_due_s(now)
        read_from = self.core.read_from_s(now)
        if read_from <= now:
            self._port_watch.watch(self.core.fileno())
        else:
            # The awaited reply cannot be whole yet: wake when it can (one wake-up a reply).
            self._port_watch.watch(None)
            due = read_from if due is None else min(due, read_from)
        self._wake.set(due)

    def _service_port(self) -> None:
        core = self.core
        core.service()
        self._publish_written()
        if core.checked != self._was_checked:
            self._was_checked = core.checked
            if core.checked:
                ms = '' if core.check_s is None else f' in {core.check_s * 1e3:.0f} ms'
                self.get_logger().info(self._board.checked_line(self._port, ms))
            elif core.is_open:
                self.get_logger().warning(f'port {self._port}: {core.check_state()}')
        if core.is_open != self._was_open:
            self._was_open = core.is_open
            if self._was_open:
                self.get_logger().info(f'port {self._port} open')
            else:
                self.get_logger().error(f'port {self._port}: {core.link_state}')
        elif not core.is_open:
            self.get_logger().error(f'port {self._port}: {core.link_state}', throttle_duration_sec=5.0)
        mono = time.monotonic()
        sample = core.sample(mono)
        if sample is not None:
            # Stamped when the board read the positions (the core's clock mapped onto ROS time).
            # Published as bytes (snake_msgs_py.cdr: the message object's conversion is most
            # of a publish).
            # Never before time 0 (a sim clock that has not started): 0 reads as unstamped.
            age_ns = max(0, int((mono - sample.t) * 1e9))
            stamp_ns = max(0, self.get_clock().now().nanoseconds - age_ns)
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            self._states.publish(cdr.write_joint_state(
                sec, nanosec, self._names, sample.positions_rad, sample.velocities_rad_s,
                sample.efforts_nm))

    def _diagnose(self, stat: diagnostics.StatusWrapper) -> None:
        now = time.monotonic()
        level, message = self.core.status(now)
        self._log_episode(level, message)
        stat.summary(diagnostics.level_of(level), message)
        stat.update(self.core.values(now))
        stat.update(self._intake.values())
        stat.add('lifecycle', self._state())

    def _log_episode(self, level: int, message: str) -> None:
        """Log a WARN/ERROR status once when it starts (the fault with its joint, ID and reason),
        and the return to OK, as well as reporting it on /diagnostics."""
        key = report.episode(level, message)
        if key == self._episode:
            return
        was_bad, self._episode = self._episode[0] != report.OK, key
        if message.startswith('port '):
            return   # the link's and the start-up check's states are logged by _service
        if level == report.ERROR:
            self.get_logger().error(message)
        elif level == report.WARN:
            self.get_logger().warning(message)
        elif was_bad:
            self.get_logger().info(f'status back to {message}')

    def _check_parameters(self, params: Sequence) -> str:
        """Why the whole batch is refused if any change is bad ('' to accept; nothing applied yet: post-set applies)."""
        for p in params:
            reason = ''
            if p.name == 'joint_limit_deg':
                try:
                    self.core.check_limit_change(p.value)
                except ServoDriverError as err:
                    reason = str(err)
            elif p.name == 'poll_rate_hz':
                reason = _poll_rate_reason(p.value)
            elif p.name == 'port':
                reason = port_change_reason(p.value)
            else:
                reason = self._board.check_change(p)
            if reason:
                return reason
        return ''

    def _apply_parameters(self, params: Sequence) -> None:
        """Apply an accepted batch (all of it was checked by _check_parameters)."""
        core = self.core
        for p in params:
            if p.name == 'joint_limit_deg':
                core.set_limit_deg(p.value)
                self.get_logger().warning(f'joint limit tightened to ±{p.value}°')
            elif p.name == 'poll_rate_hz':
                core.config.poll_rate_hz = p.value
            elif p.name == 'port' and p.value != core.config.port:
                old = self._port
                core.set_port(p.value)
                self._port = p.value
                self._diagnostics.setHardwareID(p.value)
                self._was_open = self._was_checked = False
                self.get_logger().warning(f'port changed from {old} to {p.value}: checking the new'
                                          ' device before any position frame')
            else:
                self._board.apply_change(core, p)
        self._arm()   # a new poll rate or port: the next work moves

    def destroy_node(self) -> None:
        """Stop the intake's and the reader's threads, close the port, then the node."""
        self._intake.close()
        self._port_watch.close()
        self.core.close()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> None:
    """Console entry point: servo_driver --ros-args -p port:=/dev/pts/N (exit 2 on bad configuration)."""
    sys.exit(spin.run(ServoDriverNode, args, executor_kind=_executor_kind))


def _executor_kind(node: Node) -> str:
    """The executor the node's ``executor`` parameter chose."""
    return node.executor_kind if isinstance(node, ServoDriverNode) else 'python'


if __name__ == '__main__':
    main()
