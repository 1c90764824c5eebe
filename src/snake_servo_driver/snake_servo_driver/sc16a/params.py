"""The servo_driver node's SC16A parameters (board sc16a, named ``sc16a.*``): their
declaration, the core made from them with every refusal naming the parameter and its value
(exit 2), their run-time changes, and the configuration the bag review needs.

Until the next release each also answers to its old bare name (``baudrate``, ``channels``, ...)
with a deprecation warning (snake_msgs_py.parameters.declare_renamed)."""

from __future__ import annotations

import time
from typing import Callable

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_msgs_py import contract
from snake_msgs_py.parameters import declare_renamed, descriptor

from snake_servo_driver.common import wire
from snake_servo_driver.common.interface import ServoCore
from snake_servo_driver.errors import SafetyError, ServoConfigurationError, ServoDriverError
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sc16a.arrival import DEFAULT_FILLER_BYTES
from snake_servo_driver.sc16a.board import SC16ABoard
from snake_servo_driver.sc16a.calibration import Calibration, default_calibration, load_calibration
from snake_servo_driver.sc16a.config import SYNC_MODES, SC16AConfig
from snake_servo_driver.sc16a.core import SC16ACore

# The namespace of this board's parameters.
PREFIX = 'sc16a.'
# The list parameter whose length is the joint count.
COUNT_PARAMETER = PREFIX + 'channels'
ENABLED_TEXT = 'enabled: the next joint_targets message is sent'
DISABLED_TEXT = 'disabled (emergency stop): no position frame is written until enabled'

# Settable parameters -> the SC16AConfig field each one sets.
_FIELD_OF = {PREFIX + name: field for name, field in (
    ('sync_mode', 'sync_mode'), ('max_move_stretch', 'max_stretch'), ('max_filler_bytes', 'max_filler_bytes'),
    ('reply_tolerance_deg', 'reply_tolerance_deg'), ('speed_tolerance', 'speed_tolerance'),
    ('health_window_s', 'health_window_s'), ('max_bad_reply_share', 'max_bad_reply_share'))}


def sync_mode_reason(mode: object) -> str:
    """Why ``mode`` is not a sync mode ('' if it is)."""
    if mode in SYNC_MODES:
        return ''
    return f'{PREFIX}sync_mode {contract.quote(mode)}; expected one of {list(SYNC_MODES)}'


def declare(node: Node) -> None:
    """Declare the SC16A parameters on ``node`` (line, channels, calibration, reply checks, sync plan)."""
    P = ParameterType

    def param(name: str, default: object, desc: ParameterDescriptor) -> None:
        declare_renamed(node, PREFIX + name, name, default, desc, ServoConfigurationError)

    param('baudrate', 9600, descriptor(
        'Line rate in baud, 8N1', P.PARAMETER_INTEGER, read_only=True, int_range=(300, 1_000_000)))
    param('channels', [1, 2, 3, 4], descriptor(
        'SC16A channel (1-32) of joint_1..joint_N; the list length is the joint count',
        P.PARAMETER_INTEGER_ARRAY, read_only=True, constraints='each 1-32, no repeats'))
    param('calibration_file', '', descriptor(
        'YAML calibration (position and speed tables per joint); empty = paper Tables 2 and 3',
        P.PARAMETER_STRING, read_only=True))
    param('check_replies', 3, descriptor(
        'After every (re)connect or port change, consistent replies each joint must give'
        ' before any position frame is written; as many confirm a jump in the reports',
        P.PARAMETER_INTEGER, read_only=True, int_range=(2, 20)))
    param('reply_tolerance_deg', 0.2, descriptor(
        'Slack (deg) on every reply plausibility bound (speed, targets, move plan); at least'
        ' 0.1, about one SC16A position step (less discards good replies)',
        P.PARAMETER_DOUBLE, float_range=(0.1, 10.0)))
    param('speed_tolerance', 0.25, descriptor(
        'A reply may imply a speed up to this fraction above the commanded one; faster is'
        ' discarded and counted (at least 0.05: a servo is never exactly on its speed)',
        P.PARAMETER_DOUBLE, float_range=(0.05, 2.0)))
    param('health_window_s', 2.0, descriptor(
        'Window (s) of the lost and discarded reply share', P.PARAMETER_DOUBLE,
        float_range=(0.2, 60.0)))
    param('max_bad_reply_share', 0.2, descriptor(
        '/diagnostics WARN when more than this share of the replies due in the window were'
        ' lost or discarded (at least 0.05: below, one lost reply in a window is a warning)',
        P.PARAMETER_DOUBLE, float_range=(0.05, 1.0)))
    param('sync_mode', 'synchronised', descriptor(
        'synchronised: planned speeds and frame offsets so joints arrive together;'
        ' paper: rounded speeds, frames back to back', P.PARAMETER_STRING,
        constraints=' or '.join(SYNC_MODES)))
    param('max_move_stretch', 0.03, descriptor(
        'Largest fraction the synchronised plan may lengthen a move over its ideal time (at'
        ' least 0.005: the plan needs room to choose among the rounded speeds)',
        P.PARAMETER_DOUBLE, float_range=(0.005, 0.2)))
    param('max_filler_bytes', DEFAULT_FILLER_BYTES, descriptor(
        'Synchronised plan: most bytes of position requests it may put between frames to'
        ' time them (0 = frames back to back, timing by slow starts and follow-up frames)',
        P.PARAMETER_INTEGER, int_range=(0, 240)))
    param('reply_timeout_s', 0.05, descriptor(
        'Seconds a position reply may be late beyond its own wire time', P.PARAMETER_DOUBLE,
        read_only=True, float_range=(0.001, 5.0)))


def make_core(node: Node, names: tuple[str, ...], port: str,
              poll_rate_reason: Callable[[float], str]) -> SC16ACore:
    """The SC16A core from ``node``'s parameters; ServoConfigurationError naming the bad one."""
    g = node.get_parameter

    def bad(name: str, err: Exception) -> ServoConfigurationError:
        return ServoConfigurationError(
            contract.cap_reason(f'parameter {name} = {contract.quote(g(name).value)}: {err}'))
    try:
        path = g(PREFIX + 'calibration_file').value
        calibration = load_calibration(path, names) if path else default_calibration(names)
    except ServoDriverError as err:
        raise bad(PREFIX + 'calibration_file', err) from err
    for name, reason in (('poll_rate_hz', poll_rate_reason(g('poll_rate_hz').value)),
                         (PREFIX + 'sync_mode', sync_mode_reason(g(PREFIX + 'sync_mode').value))):
        if reason:
            raise bad(name, SafetyError(reason))
    try:
        board = SC16ABoard(names, tuple(g(PREFIX + 'channels').value), calibration, g(PREFIX + 'baudrate').value)
    except ServoDriverError as err:
        raise bad(PREFIX + 'channels', err) from err
    config = SC16AConfig(
        port=port, joint_names=names, channels=tuple(g(PREFIX + 'channels').value),
        calibration=calibration, baudrate=g(PREFIX + 'baudrate').value,
        limit_deg=g('joint_limit_deg').value, poll_rate_hz=g('poll_rate_hz').value,
        sync_mode=g(PREFIX + 'sync_mode').value, max_stretch=g(PREFIX + 'max_move_stretch').value,
        max_filler_bytes=g(PREFIX + 'max_filler_bytes').value,
        reply_timeout_s=g(PREFIX + 'reply_timeout_s').value, check_replies=g(PREFIX + 'check_replies').value,
        reply_tolerance_deg=g(PREFIX + 'reply_tolerance_deg').value,
        speed_tolerance=g(PREFIX + 'speed_tolerance').value, health_window_s=g(PREFIX + 'health_window_s').value,
        max_bad_reply_share=g(PREFIX + 'max_bad_reply_share').value)
    try:
        return SC16ACore(config, time.monotonic, board=board)
    except ServoDriverError as err:
        raise bad('joint_limit_deg', err) from err


def started_line(node: Node, port: str) -> str:
    """The node's start-up log line for this board."""
    g = node.get_parameter
    return (f'servo_driver on {port!r} at {g(PREFIX + "baudrate").value} baud,'
            f' channels {list(g(PREFIX + "channels").value)}')


def checked_line(port: str, ms: str) -> str:
    """The log line once every joint passed the start-up check (``ms``: ' in N ms' or '')."""
    return f'port {port}: every joint answered plausibly{ms}; position frames allowed'


def check_change(param: Parameter) -> str:
    """Why a run-time change of one of these parameters is refused ('' if it is fine or not ours)."""
    return sync_mode_reason(param.value) if param.name == PREFIX + 'sync_mode' else ''


def apply_change(core: ServoCore, param: Parameter) -> bool:
    """Apply an accepted change to the SC16A core; False if ``param`` is not a settable one of ours."""
    field = _FIELD_OF.get(param.name)
    if field is None or not isinstance(core, SC16ACore):
        return False
    setattr(core.config, field, param.value)
    return True


def configuration(core: ServoCore) -> dict[str, object]:
    """What the bag review needs to replay the bytes (JSON-ready): baud rate, sync mode, and each
    joint's channel and calibration tables."""
    config = core.config
    calibration: Calibration = config.calibration
    # A move's first servo command is its first 4-byte frame (the gait planner sends a row
    # that much earlier, so the frame lands as the joints arrive).
    return {'board': 'sc16a', 'baudrate': int(config.baudrate), 'sync_mode': config.sync_mode,
            'first_command_wire_s': wire.wire_time_s(protocol.FRAME_BYTES, int(config.baudrate)),
            'joints': [{'name': n, 'channel': int(c),
                        'position': calibration[n].position.as_pairs(),
                        'speed': calibration[n].speed.as_pairs()}
                       for n, c in zip(config.joint_names, config.channels)]}
