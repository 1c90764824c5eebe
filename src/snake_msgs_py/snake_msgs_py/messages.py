"""JointState builders and readers that apply the contract's validation."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Sequence

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from snake_msgs_py import cdr, contract


def joint_state(
    stamp: Time,
    names: Sequence[str],
    positions_rad: Sequence[float],
    velocities_rad_s: Sequence[float] = (),
    frame_id: str = '',
) -> JointState:
    """Build a JointState (positions in rad, velocities in rad/s, effort left empty)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(p) for p in positions_rad]
    msg.velocity = [float(v) for v in velocities_rad_s]
    return msg


def read_joint_state(
    msg: JointState | SimpleNamespace,
    expected_names: Sequence[str] = contract.JOINT_NAMES,
    *,
    require_velocities: bool = False,
    limit_rad: float | None = None,
) -> contract.JointCommand:
    """Validate a measured JointState (joint_states: velocities signed, as the servos report
    them) against the contract; raises ContractError naming the problem."""
    return contract.validate_joint_vector(
        msg.name, msg.position, msg.velocity, expected_names,
        require_velocities=require_velocities, limit_rad=limit_rad, signed_velocities=True)


def read_serialised_joint_state(raw: bytes, what: str, count: int = contract.NUM_JOINTS) -> SimpleNamespace:
    """A serialised JointState (an intake's) with rclpy's field names: its size checked first,
    unread (contract.check_message_size), then read with snake_msgs_py.cdr; ContractError
    (CdrError for broken bytes) naming ``what`` and the problem."""
    contract.check_message_size(len(raw), what, count)
    return cdr.joint_state(raw)


def servo_commands(chunks: Sequence[bytes],
                   write_ns: Sequence[tuple[int, int] | None]) -> bytes:
    """servo_commands (std_msgs/UInt8MultiArray, serialised) of write chunks: the bytes back to
    back, one layout.dim per chunk with its size and, where known, the clock around its write
    (contract.WRITE_LABEL_PREFIX + 'before,after' in ns)."""
    w = cdr.Writer()
    w.u32(len(chunks))
    for chunk, t in zip(chunks, write_ns, strict=True):
        w.string('' if t is None else f'{contract.WRITE_LABEL_PREFIX}{t[0]},{t[1]}')
        w.u32(len(chunk))   # size
        w.u32(len(chunk))   # stride
    w.u32(0)                # data_offset
    w.octets(b''.join(chunks))
    return w.done()
