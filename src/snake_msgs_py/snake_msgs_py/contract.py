"""The ROS 2 contract of the snake stack: names, joints, frames, QoS and units (no rclpy).

Every node takes its topic, service and joint names from here, so the graph can be
renamed or pushed into a namespace in one place. Names are relative (docs/design.md#names-and-namespaces) except
``/diagnostics``, which ROS tools expect at the root.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

from snake_msgs_py.errors import ContractError

# Topics (relative, so `--ros-args -r __ns:=/snake1` moves the whole graph).
JOINT_TARGETS = 'joint_targets'
JOINT_STATES = 'joint_states'
SERVO_COMMANDS = 'servo_commands'
# The servo driver's configuration as the bag review needs it (board, baud rate, channels or
# IDs, calibration), one JSON text, latched: a bag then carries what timed its bytes.
SERVO_CONFIG = 'servo_config'
# servo_commands layout.dim: one entry per write, size = its bytes, label = this prefix and
# 'before,after': the ROS clock (ns since the epoch) around the write call; the device had
# the bytes in between (each then takes its wire time, behind any still on the line).
WRITE_LABEL_PREFIX = 'write_ns='
BODY_POSES = 'body_poses'
ODOM = 'odom'
MARKERS = 'markers'
# Velocity commands in (geometry_msgs/Twist, or TwistStamped by the planner's parameter).
CMD_VEL = 'cmd_vel'
DIAGNOSTICS = '/diagnostics'

# Services.
GAIT_START = 'gait/start'
GAIT_STOP = 'gait/stop'
GAIT_STEP = 'gait/step'
SERVO_ENABLE = 'servo/enable'
# std_srvs/Trigger: reboot the servos that report a hardware error (Dynamixel).
SERVO_REBOOT = 'servo/reboot'

# TF and the robot model, by ROS convention. Relative like every name here, so a robot under
# a namespace has its own TF tree on <ns>/tf and <ns>/tf_static (nav2's multi-robot
# convention: its bring-up remaps /tf to tf) and its own <ns>/robot_description (as
# robot_state_publisher in that namespace publishes it); frame names stay unprefixed.
TF = 'tf'
TF_STATIC = 'tf_static'
ROBOT_DESCRIPTION = 'robot_description'

# Frames (REP 103/105).
ODOM_FRAME = 'odom'
# The body frame odom reports: the virtual chassis (centre of the links, x along the body's
# principal axis towards the head; snake_kinematics.chassis).
BASE_FRAME = 'base_link'

NUM_JOINTS = 4
JOINT_PREFIX = 'joint_'
LINK_PREFIX = 'link_'


def joint_names(count: int = NUM_JOINTS) -> tuple[str, ...]:
    """Joint names joint_1..joint_<count> (joint i sits between link i and link i+1)."""
    if count < 1:
        raise ContractError(f'joint count must be at least 1, got {count}')
    return tuple(f'{JOINT_PREFIX}{i}' for i in range(1, count + 1))


def link_frames(joint_count: int = NUM_JOINTS) -> tuple[str, ...]:
    """Frame ids link_1..link_<joint_count + 1> of the chain."""
    return tuple(f'{LINK_PREFIX}{i}' for i in range(1, joint_count + 2))


JOINT_NAMES = joint_names()
LINK_FRAMES = link_frames()

# Joint limit of the paper's linkage, eq. 12: |θ| ≤ π/4 (toggle position beyond). Every
# package takes it from here; configured limits may only be tighter.
JOINT_LIMIT_DEG = 45.0
JOINT_LIMIT_RAD = math.radians(JOINT_LIMIT_DEG)
# Top speed of the joints' servos (Cytron C36S at SC16A speed 63: 0→180° in ≈1.9 s, docs/design.md#servo-calibration,
# the top row of the paper's Table 3). The driver's calibration table ends at it and the
# planner takes it as its default speed limit.
JOINT_SPEED_LIMIT_DEG_S = 95.0


def arrival_spread_s(arrival_times_s: Iterable[float]) -> float | None:
    """Time between the first and the last joint of a move reaching its target (s); None if no joint."""
    times = [float(t) for t in arrival_times_s]
    if not times:
        return None
    return max(times) - min(times)


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile described without rclpy (turned into a QoSProfile by snake_msgs_py.qos)."""

    depth: int
    reliable: bool = True
    transient_local: bool = False


# Commands: reliable, so no gait row or byte audit is dropped silently.
QOS_COMMANDS = QosSpec(depth=10)
# Measured states: reliable keep-last; the newest sample is what matters.
QOS_STATES = QosSpec(depth=10)
# Visualisation and pose outputs: a subscriber that falls behind skips frames.
QOS_OUTPUTS = QosSpec(depth=10)
# Velocity commands: best effort, newest only. A best-effort reader matches reliable and
# best-effort writers alike (teleop_twist_keyboard/joy and nav2 publish reliable), and a
# command that is late is worth less than the next one, which follows within 0.1 s.
QOS_CMD_VEL = QosSpec(depth=1, reliable=False)
# /diagnostics as the diagnostic_updater publishes it.
QOS_DIAGNOSTICS = QosSpec(depth=10)
# A fact published once that late joiners (the recorder) still get: reliable, latched.
QOS_LATCHED = QosSpec(depth=1, transient_local=True)

# TF's own QoS (tf2_ros): /tf reliable volatile, deep enough for bursts of transforms;
# /tf_static and robot_description transient local, so a late subscriber gets the last one.
QOS_TF = QosSpec(depth=100)
QOS_TF_STATIC = QosSpec(depth=1, transient_local=True)
QOS_ROBOT_DESCRIPTION = QosSpec(depth=1, transient_local=True)

# QoS per topic of the contract, the recorder's default topic list.
TOPIC_QOS: dict[str, QosSpec] = {
    JOINT_TARGETS: QOS_COMMANDS,
    JOINT_STATES: QOS_STATES,
    SERVO_COMMANDS: QOS_COMMANDS,
    SERVO_CONFIG: QOS_LATCHED,
    BODY_POSES: QOS_OUTPUTS,
    ODOM: QOS_OUTPUTS,
    MARKERS: QOS_OUTPUTS,
    CMD_VEL: QOS_CMD_VEL,
    DIAGNOSTICS: QOS_DIAGNOSTICS,
}

# ROS type of each topic of the contract.
TOPIC_TYPES: dict[str, str] = {
    JOINT_TARGETS: 'sensor_msgs/msg/JointState',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    SERVO_COMMANDS: 'std_msgs/msg/UInt8MultiArray',
    SERVO_CONFIG: 'std_msgs/msg/String',
    BODY_POSES: 'geometry_msgs/msg/PoseArray',
    ODOM: 'nav_msgs/msg/Odometry',
    MARKERS: 'visualization_msgs/msg/MarkerArray',
    CMD_VEL: 'geometry_msgs/msg/Twist',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
# Topics that may carry another type than TOPIC_TYPES names (the planner's cmd_vel_stamped
# takes nav2's TwistStamped): a reader takes the type its publishers offer.
TOPIC_TYPE_ALTERNATIVES: dict[str, tuple[str, ...]] = {
    CMD_VEL: ('geometry_msgs/msg/TwistStamped',),
}


# Topics of the ROS conventions the graph publishes when it can (tf2_msgs is not part of the
# ROS wheels): recorded when they exist, their type taken from their publishers.
CONVENTION_TOPIC_QOS: dict[str, QosSpec] = {
    TF: QOS_TF,
    TF_STATIC: QOS_TF_STATIC,
    ROBOT_DESCRIPTION: QOS_ROBOT_DESCRIPTION,
}
CONVENTION_TOPIC_TYPES: dict[str, str] = {
    TF: 'tf2_msgs/msg/TFMessage',
    TF_STATIC: 'tf2_msgs/msg/TFMessage',
    ROBOT_DESCRIPTION: 'std_msgs/msg/String',
}


def deg_to_rad(values_deg: Iterable[float]) -> list[float]:
    """Degrees to radians, element-wise."""
    return [math.radians(v) for v in values_deg]


def rad_to_deg(values_rad: Iterable[float]) -> list[float]:
    """Radians to degrees, element-wise."""
    return [math.degrees(v) for v in values_rad]


@dataclass(frozen=True)
class JointCommand:
    """A validated joint vector in contract order: positions (rad), velocities (rad/s, may be empty)."""

    names: tuple[str, ...]
    positions: tuple[float, ...]
    velocities: tuple[float, ...]


# Reason texts (logs, /diagnostics, service replies) never carry more than this: they say
# what was wrong and how big it was, not the whole offending content.
MAX_REASON_CHARS = 240
# A value quoted inside a reason is cut to this many characters.
MAX_QUOTE_CHARS = 40
# Names listed inside a reason at most.
MAX_LISTED_NAMES = 6


def quote(value: object, limit: int = MAX_QUOTE_CHARS) -> str:
    """repr() of ``value`` cut to ``limit`` characters, naming the full size when cut."""
    if isinstance(value, str) and len(value) > limit:
        return f'{value[:limit]!r}… ({len(value)} characters)'
    text = repr(value)
    if len(text) > limit:
        return f'{text[:limit]}… ({len(text)} characters)'
    return text


def quote_names(names: Sequence[str], limit: int = MAX_LISTED_NAMES) -> str:
    """A short list of names for a reason text: at most ``limit`` of them, each cut."""
    shown = ', '.join(quote(n) for n in names[:limit])
    more = f', … {len(names) - limit} more' if len(names) > limit else ''
    return f'[{shown}{more}]'


def cap_reason(text: str, limit: int = MAX_REASON_CHARS) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was."""
    if len(text) <= limit:
        return text
    return f'{text[:limit]}… (reason cut, {len(text)} characters)'


def json_object(text: str, what: str, max_chars: int) -> dict[str, Any]:
    """The JSON object in ``text`` (servo_config and the like); ContractError naming ``what``
    was wrong: too long (checked first), not JSON, nested too deep, or not an object."""
    if len(text) > max_chars:
        raise ContractError(f'{what} of {len(text)} characters; expected at most {max_chars}')
    try:
        value = json.loads(text)
    except ValueError as err:
        raise ContractError(f'{what} is not JSON: {cap_reason(str(err))}') from err
    except RecursionError as err:
        # json gives up past the interpreter's recursion limit (about 1000 levels): a few
        # kilobytes of brackets would otherwise escape a callback as a RecursionError.
        raise ContractError(f'{what} of {len(text)} characters is nested too deep;'
                            ' expected a flat JSON object') from err
    if not isinstance(value, dict):
        raise ContractError(f'{what} is a JSON {type(value).__name__}; expected an object')
    return value


# A serialized JointState longer than this for ``count`` joints is refused unread (before it
# is deserialized, which would copy every name and array element): the bound allows names
# of up to MAX_JOINT_NAME_CHARS, a frame_id of up to MAX_FRAME_ID_CHARS and position,
# velocity and effort of ``count`` values each, with every CDR length and padding.
MAX_JOINT_NAME_CHARS = 64
MAX_FRAME_ID_CHARS = 256


def max_joint_state_bytes(count: int = NUM_JOINTS) -> int:
    """Largest serialized JointState (bytes, CDR with its 4-byte header) that can be valid for ``count`` joints."""
    header = 4 + 8 + 4 + MAX_FRAME_ID_CHARS + 1 + 3          # encapsulation, stamp, frame_id
    names = 4 + count * (4 + MAX_JOINT_NAME_CHARS + 1 + 3)   # sequence of strings
    arrays = 3 * (4 + 4 + 8 * count)                          # length, alignment, float64s
    return header + names + arrays


def check_message_size(size_bytes: int, what: str, count: int = NUM_JOINTS) -> None:
    """Raise ContractError if a serialized JointState of size_bytes cannot be valid for ``count`` joints."""
    limit = max_joint_state_bytes(count)
    if size_bytes > limit:
        raise ContractError(f'{what} of {size_bytes} bytes; expected at most {limit} bytes for '
                            f'{count} joints (names ≤ {MAX_JOINT_NAME_CHARS} characters, frame_id '
                            f'≤ {MAX_FRAME_ID_CHARS})')


def validate_joint_vector(
    names: Sequence[str],
    positions: Sequence[float],
    velocities: Sequence[float] = (),
    expected_names: Sequence[str] = JOINT_NAMES,
    *,
    require_velocities: bool = False,
    limit_rad: float | None = None,
    signed_velocities: bool = False,
) -> JointCommand:
    """Check a JointState-like vector against the contract and return it in contract order.

    Names must be exactly ``expected_names`` (any order, no duplicates); positions and, if
    given, velocities must match in length and be finite; velocities must be ≥ 0 (they are
    speeds of a synchronised move) unless ``signed_velocities`` (measured joint_states, whose
    velocity has the joint's sign, REP 103); with ``limit_rad`` every |position| must be within it.
    Sizes are checked first and the rest in one pass, so the work is bounded by the
    number of expected joints whatever the message holds. Raises ContractError naming the
    first problem, in a reason of at most MAX_REASON_CHARS characters.
    """
    expected = tuple(expected_names)
    count = len(expected)
    n_names, n_pos = len(names), len(positions)
    n_vel = len(velocities)
    if n_names != count:
        raise ContractError(cap_reason(_name_count_reason(names, expected)))
    if n_pos != count:
        raise ContractError(f'{n_pos} positions for {count} joint names; expected one per joint')
    if (n_vel or require_velocities) and n_vel != count:
        raise ContractError(
            f'{n_vel} velocities for {count} joint names; expected one per joint')
    index = {name: i for i, name in enumerate(expected)}
    order = [-1] * count
    for i, name in enumerate(names):
        slot = index.get(name) if isinstance(name, str) else None
        if slot is None:
            raise ContractError(cap_reason(_name_content_reason(names, expected)))
        if order[slot] >= 0:
            raise ContractError(cap_reason(f'duplicate joint names [{quote(name)}]'))
        order[slot] = i
    pos = tuple(float(positions[i]) for i in order)
    vel = tuple(float(velocities[i]) for i in order) if n_vel else ()
    for name, value in zip(expected, pos):
        if not math.isfinite(value):
            raise ContractError(f'{name} position is {value}; expected a finite angle in rad')
        if limit_rad is not None and abs(value) > limit_rad + 1e-9:
            raise ContractError(
                f'{name} position {value:.4f} rad ({math.degrees(value):.2f}°) is outside'
                f' the joint limit ±{limit_rad:.4f} rad ({math.degrees(limit_rad):.2f}°)')
    for name, value in zip(expected, vel):
        if not math.isfinite(value) or (value < 0.0 and not signed_velocities):
            raise ContractError(
                f'{name} velocity is {value}; expected a finite'
                f' {"velocity" if signed_velocities else "speed ≥ 0"} in rad/s')
    return JointCommand(expected, pos, vel)


def _name_count_reason(names: Sequence[str], expected: Sequence[str]) -> str:
    """Why a name list of the wrong length is refused, looking at no more than it must."""
    head = list(names[:len(expected) + MAX_LISTED_NAMES])
    present = {n for n in head if isinstance(n, str)}
    missing = [n for n in expected if n not in present]
    detail = f'missing: {quote_names(missing)}' if missing else 'too many'
    return (f'{len(names)} joint names, starting {quote_names(head)}; expected the'
            f' {len(expected)} names {quote_names(list(expected))} ({detail})')


def _name_content_reason(names: Sequence[str], expected: Sequence[str]) -> str:
    """Why a name list of the right length is refused (the lists are as long as ``expected``)."""
    listed = list(names)
    unknown = [n for n in listed if n not in expected]
    missing = [n for n in expected if n not in listed]
    return (f'joint names {quote_names(listed)} do not match the expected'
            f' {quote_names(list(expected))} (unknown: {quote_names(unknown)},'
            f' missing: {quote_names(missing)})')
