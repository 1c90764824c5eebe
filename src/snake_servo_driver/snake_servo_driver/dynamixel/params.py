"""The servo_driver node's Dynamixel parameters (board dynamixel, named ``dynamixel.*``): their
declaration, the core made from them with every refusal naming the parameter and its value
(exit 2), and the configuration the bag review needs; all are read-only (the bus is set up
once per connection).

Until the next release each also answers to its old name (``dxl_ids``, ``dxl_baudrate``, ...)
with a deprecation warning (snake_msgs_py.parameters.declare_renamed)."""

from __future__ import annotations

from typing import Callable

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_msgs_py import contract
from snake_msgs_py.parameters import declare_renamed, descriptor

from snake_servo_driver.common import wire
from snake_servo_driver.dynamixel import packet
from snake_servo_driver.dynamixel import table as T
from snake_servo_driver.dynamixel.config import (MAX_RAMP_FRACTION, MAX_RETURN_DELAY_US, MAX_ZERO_OFFSET_DEG, PROFILES,
                                           DynamixelConfig)
from snake_servo_driver.common.interface import ServoCore
from snake_servo_driver.dynamixel.core import DynamixelCore
from snake_servo_driver.dynamixel.feedback import POLL_BUS_SHARE
from snake_servo_driver.dynamixel.link import SDK_MARGIN_MS
from snake_servo_driver.errors import DxlError, SafetyError, ServoConfigurationError, ServoDriverError

# The namespace of this board's parameters, and the prefix of their old names.
PREFIX = 'dynamixel.'
OLD_PREFIX = 'dxl_'
# The list parameter whose length is the joint count.
COUNT_PARAMETER = PREFIX + 'ids'
ENABLED_TEXT = 'enabled: torque on, the next joint_targets message is sent'
DISABLED_TEXT = 'disabled (emergency stop): torque off on every servo, no goal is written until enabled'

# DynamixelConfig field -> the node parameter it comes from.
PARAMETER_OF = {field: PREFIX + name for field, name in (
    ('ids', 'ids'), ('directions', 'directions'), ('zero_offsets_deg', 'zero_offsets_deg'),
    ('baudrate', 'baudrate'), ('profile', 'profile'), ('ramp_fraction', 'ramp_fraction'),
    ('return_delay_us', 'return_delay_us'))}


def declare(node: Node) -> None:
    """Declare the dynamixel.* parameters on ``node`` (read-only: the bus is set up once per connection)."""
    P = ParameterType

    def param(name: str, default: object, desc: ParameterDescriptor) -> None:
        declare_renamed(node, PREFIX + name, OLD_PREFIX + name, default, desc, ServoConfigurationError)

    param('ids', [1, 2, 3, 4], descriptor(
        f'servo ID (0-{T.MAX_ID}) of joint_1..joint_N; the list length is the joint count',
        P.PARAMETER_INTEGER_ARRAY, read_only=True, constraints=f'each 0-{T.MAX_ID}, no repeats'))
    param('directions', [1, 1, 1, 1], descriptor(
        '+1 or -1 per joint, the sign of the joint angle on the servo (the'
        " servo's own reverse bit in Drive Mode is cleared)", P.PARAMETER_INTEGER_ARRAY, read_only=True,
        constraints='each 1 or -1, one per ID'))
    param('zero_offsets_deg', [0.0, 0.0, 0.0, 0.0], descriptor(
        'servo angle (deg from position 2048) at joint angle 0, per joint',
        P.PARAMETER_DOUBLE_ARRAY, read_only=True, constraints=f'each within ±{MAX_ZERO_OFFSET_DEG:g}, one per ID'))
    param('baudrate', T.DEFAULT_BAUD, descriptor(
        'bus baud rate (57600 is the factory setting; 1000000 is common)',
        P.PARAMETER_INTEGER, read_only=True, constraints=' or '.join(str(b) for b in T.BAUD_RATES.values())))
    param('profile', 'time', descriptor(
        'time (Drive Mode bit 2: one move time for every joint of a target, so'
        ' they arrive together) or velocity (Profile Velocity per joint in 0.229 rpm steps)',
        P.PARAMETER_STRING, read_only=True, constraints=' or '.join(PROFILES)))
    param('ramp_fraction', 0.0, descriptor(
        'Time profile: acceleration ramp as a fraction of the move time'
        ' (0 = constant speed, as the planner assumes)', P.PARAMETER_DOUBLE, read_only=True,
        float_range=(0.0, MAX_RAMP_FRACTION)))
    param('read_margin_ms', SDK_MARGIN_MS, descriptor(
        'how long a read waits for status packets beyond their wire time (ms);'
        " the SDK's 34 covers the U2D2's 16 ms USB latency timer twice; bounds each blocking read",
        P.PARAMETER_DOUBLE, read_only=True, float_range=(1.0, 200.0)))
    param('return_delay_us', 0, descriptor(
        'Return Delay Time written to every servo at start-up (µs, even; the'
        ' factory 500 µs per servo lengthens every Sync Read round by 2 ms for 4 servos)',
        P.PARAMETER_INTEGER, read_only=True, int_range=(0, MAX_RETURN_DELAY_US)))
    param('error_check_period_s', 1.0, descriptor(
        'period (s) of the Hardware Error Status read (also read at once when'
        ' a status packet raises its alert bit)', P.PARAMETER_DOUBLE, read_only=True, float_range=(0.05, 60.0)))


def make_core(node: Node, names: tuple[str, ...], port: str,
              poll_rate_reason: Callable[[float], str]) -> DynamixelCore:
    """The Dynamixel core from ``node``'s parameters; ServoConfigurationError naming the bad one."""
    g = node.get_parameter

    def bad(name: str, err: Exception) -> ServoConfigurationError:
        return ServoConfigurationError(
            contract.cap_reason(f'parameter {name} = {contract.quote(g(name).value)}: {err}'))
    reason = poll_rate_reason(g('poll_rate_hz').value)
    if reason:
        raise bad('poll_rate_hz', SafetyError(reason))
    config = DynamixelConfig(
        port=port, joint_names=names, ids=tuple(g(PREFIX + 'ids').value),
        directions=tuple(g(PREFIX + 'directions').value),
        zero_offsets_deg=tuple(float(v) for v in g(PREFIX + 'zero_offsets_deg').value),
        baudrate=g(PREFIX + 'baudrate').value, limit_deg=g('joint_limit_deg').value,
        poll_rate_hz=g('poll_rate_hz').value, profile=g(PREFIX + 'profile').value,
        ramp_fraction=g(PREFIX + 'ramp_fraction').value, read_margin_ms=g(PREFIX + 'read_margin_ms').value,
        error_check_period_s=g(PREFIX + 'error_check_period_s').value,
        return_delay_us=g(PREFIX + 'return_delay_us').value)
    field, reason = config.problem()
    if reason:
        raise bad(PARAMETER_OF.get(field, PREFIX + 'ids'), DxlError(reason))
    try:
        core = DynamixelCore(config)
    except ServoDriverError as err:
        # The configuration passed its check: what is left is the joint limit against the offsets.
        raise bad('joint_limit_deg', err) from err
    if config.poll_rate_hz > core.poll_rate_fit_hz:
        node.get_logger().warning(
            f'poll_rate_hz {config.poll_rate_hz:g}: a Sync Read round of {len(names)} servos at'
            f' {config.baudrate} baud fits {core.poll_rate_fit_hz:.1f} times a second in'
            f' {POLL_BUS_SHARE:.0%} of the bus; polling at that rate')
    return core


def started_line(node: Node, port: str) -> str:
    """The node's start-up log line for this board."""
    g = node.get_parameter
    return (f'servo_driver (dynamixel) on {port!r} at {g(PREFIX + "baudrate").value} baud,'
            f' IDs {list(g(PREFIX + "ids").value)}, {g(PREFIX + "profile").value}-based profile')


def checked_line(port: str, ms: str) -> str:
    """The log line once every servo passed the start-up set-up (``ms``: ' in N ms' or '')."""
    return f'port {port}: every servo set up and answering{ms}; goals allowed'


def check_change(param: Parameter) -> str:
    """Why a run-time change of one of these parameters is refused: never, all are read-only."""
    return ''


def apply_change(core: ServoCore, param: Parameter) -> bool:
    """Apply a run-time change: none of these parameters has one (all are read-only)."""
    return False


def configuration(core: ServoCore) -> dict[str, object]:
    """What the bag review needs to replay the bytes (JSON-ready): baud rate, profile, and each
    joint's ID, direction and zero offset."""
    config = core.config
    # A move is one Sync Write of the move block carrying every joint; all act at its end.
    move_bytes = len(packet.build_packet(T.BROADCAST_ID, packet.INST_SYNC_WRITE,
                                         bytes(4 + (1 + T.MOVE_BLOCK_SIZE) * len(config.ids))))
    return {'board': 'dynamixel', 'baudrate': int(config.baudrate), 'profile': config.profile,
            'first_command_wire_s': wire.wire_time_s(move_bytes, int(config.baudrate)),
            'joints': [{'name': n, 'id': int(i), 'direction': int(d), 'zero_offset_deg': float(o)}
                       for n, i, d, o in zip(config.joint_names, config.ids, config.directions,
                                             config.zero_offsets_deg)]}
