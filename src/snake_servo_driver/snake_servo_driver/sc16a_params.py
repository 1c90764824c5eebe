"""The servo_driver node's SC16A parameters (board sc16a): their declaration, the core made
from them with every refusal naming the parameter and its value (exit 2), and their run-time
changes."""

from __future__ import annotations

import time
from typing import Callable

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from snake_msgs_py import contract

from snake_servo_driver.calibration import default_calibration, load_calibration
from snake_servo_driver.core import ServoCore
from snake_servo_driver.driver import SYNC_MODES, DriverConfig, ServoDriverCore
from snake_servo_driver.errors import SafetyError, ServoConfigurationError, ServoDriverError
from snake_servo_driver.sc16a import SC16ABoard
from snake_servo_driver.sync import DEFAULT_FILLER_BYTES

# The list parameter whose length is the joint count.
COUNT_PARAMETER = 'channels'
ENABLED_TEXT = 'enabled: the next joint_targets message is sent'
DISABLED_TEXT = 'disabled (emergency stop): no position frame is written until enabled'

# Settable parameters -> the DriverConfig field each one sets.
_FIELD_OF = {'sync_mode': 'sync_mode', 'max_move_stretch': 'max_stretch', 'max_filler_bytes': 'max_filler_bytes',
             'reply_tolerance_deg': 'reply_tolerance_deg', 'speed_tolerance': 'speed_tolerance',
             'health_window_s': 'health_window_s', 'max_bad_reply_share': 'max_bad_reply_share'}


def sync_mode_reason(mode: object) -> str:
    """Why ``mode`` is not a sync mode ('' if it is)."""
    if mode in SYNC_MODES:
        return ''
    return f'sync_mode {contract.quote(mode)}; expected one of {list(SYNC_MODES)}'


def declare(node: Node, descriptor: Callable[..., ParameterDescriptor]) -> None:
    """Declare the SC16A parameters on ``node`` (line, channels, calibration, reply checks, sync plan)."""
    P = ParameterType
    node.declare_parameter('baudrate', 9600, descriptor(
        'Line rate in baud, 8N1', P.PARAMETER_INTEGER, True, int_range=(300, 1_000_000)))
    node.declare_parameter('channels', [1, 2, 3, 4], descriptor(
        'SC16A channel (1-32) of joint_1..joint_N; the list length is the joint count',
        P.PARAMETER_INTEGER_ARRAY, True, constraints='each 1-32, no repeats'))
    node.declare_parameter('calibration_file', '', descriptor(
        'YAML calibration (position and speed tables per joint); empty = paper Tables 2 and 3',
        P.PARAMETER_STRING, True))
    node.declare_parameter('check_replies', 3, descriptor(
        'After every (re)connect or port change, consistent replies each joint must give'
        ' before any position frame is written; as many confirm a jump in the reports',
        P.PARAMETER_INTEGER, True, int_range=(2, 20)))
    node.declare_parameter('reply_tolerance_deg', 0.2, descriptor(
        'Slack (deg) on every reply plausibility bound (speed, targets, move plan); at least'
        ' 0.1, about one SC16A position step (less discards good replies)',
        P.PARAMETER_DOUBLE, float_range=(0.1, 10.0)))
    node.declare_parameter('speed_tolerance', 0.25, descriptor(
        'A reply may imply a speed up to this fraction above the commanded one; faster is'
        ' discarded and counted (at least 0.05: a servo is never exactly on its speed)',
        P.PARAMETER_DOUBLE, float_range=(0.05, 2.0)))
    node.declare_parameter('health_window_s', 2.0, descriptor(
        'Window (s) of the lost and discarded reply share', P.PARAMETER_DOUBLE,
        float_range=(0.2, 60.0)))
    node.declare_parameter('max_bad_reply_share', 0.2, descriptor(
        '/diagnostics WARN when more than this share of the replies due in the window were'
        ' lost or discarded (at least 0.05: below, one lost reply in a window is a warning)',
        P.PARAMETER_DOUBLE, float_range=(0.05, 1.0)))
    node.declare_parameter('sync_mode', 'synchronised', descriptor(
        'synchronised: planned speeds and frame offsets so joints arrive together;'
        ' paper: rounded speeds, frames back to back', P.PARAMETER_STRING,
        constraints=' or '.join(SYNC_MODES)))
    node.declare_parameter('max_move_stretch', 0.03, descriptor(
        'Largest fraction the synchronised plan may lengthen a move over its ideal time (at'
        ' least 0.005: the plan needs room to choose among the rounded speeds)',
        P.PARAMETER_DOUBLE, float_range=(0.005, 0.2)))
    node.declare_parameter('max_filler_bytes', DEFAULT_FILLER_BYTES, descriptor(
        'Synchronised plan: most bytes of position requests it may put between frames to'
        ' time them (0 = frames back to back, timing by slow starts and follow-up frames)',
        P.PARAMETER_INTEGER, int_range=(0, 240)))
    node.declare_parameter('reply_timeout_s', 0.05, descriptor(
        'Seconds a position reply may be late beyond its own wire time', P.PARAMETER_DOUBLE,
        True, float_range=(0.001, 5.0)))


def make_core(node: Node, names: tuple[str, ...], port: str,
              poll_rate_reason: Callable[[float], str]) -> ServoDriverCore:
    """The SC16A core from ``node``'s parameters; ServoConfigurationError naming the bad one."""
    g = node.get_parameter

    def bad(name: str, err: Exception) -> ServoConfigurationError:
        return ServoConfigurationError(
            contract.cap_reason(f'parameter {name} = {contract.quote(g(name).value)}: {err}'))
    try:
        path = g('calibration_file').value
        calibration = load_calibration(path, names) if path else default_calibration(names)
    except ServoDriverError as err:
        raise bad('calibration_file', err) from err
    for name, reason in (('poll_rate_hz', poll_rate_reason(g('poll_rate_hz').value)),
                         ('sync_mode', sync_mode_reason(g('sync_mode').value))):
        if reason:
            raise bad(name, SafetyError(reason))
    try:
        board = SC16ABoard(names, tuple(g('channels').value), calibration, g('baudrate').value)
    except ServoDriverError as err:
        raise bad('channels', err) from err
    config = DriverConfig(
        port=port, joint_names=names, channels=tuple(g('channels').value),
        calibration=calibration, baudrate=g('baudrate').value,
        limit_deg=g('joint_limit_deg').value, poll_rate_hz=g('poll_rate_hz').value,
        sync_mode=g('sync_mode').value, max_stretch=g('max_move_stretch').value,
        max_filler_bytes=g('max_filler_bytes').value,
        reply_timeout_s=g('reply_timeout_s').value, check_replies=g('check_replies').value,
        reply_tolerance_deg=g('reply_tolerance_deg').value,
        speed_tolerance=g('speed_tolerance').value, health_window_s=g('health_window_s').value,
        max_bad_reply_share=g('max_bad_reply_share').value)
    try:
        return ServoDriverCore(config, time.monotonic, board=board)
    except ServoDriverError as err:
        raise bad('joint_limit_deg', err) from err


def started_line(node: Node, port: str) -> str:
    """The node's start-up log line for this board."""
    g = node.get_parameter
    return f'servo_driver on {port!r} at {g("baudrate").value} baud, channels {list(g("channels").value)}'


def checked_line(port: str, ms: str) -> str:
    """The log line once every joint passed the start-up check (``ms``: ' in N ms' or '')."""
    return f'port {port}: every joint answered plausibly{ms}; position frames allowed'


def check_change(param: Parameter) -> str:
    """Why a run-time change of one of these parameters is refused ('' if it is fine or not ours)."""
    return sync_mode_reason(param.value) if param.name == 'sync_mode' else ''


def apply_change(core: ServoCore, param: Parameter) -> bool:
    """Apply an accepted change to the SC16A core; False if ``param`` is not a settable one of ours."""
    field = _FIELD_OF.get(param.name)
    if field is None or not isinstance(core, ServoDriverCore):
        return False
    setattr(core.config, field, param.value)
    return True
