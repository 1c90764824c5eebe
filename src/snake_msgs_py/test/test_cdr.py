"""snake_msgs_py.cdr reads what rclpy serialises, and refuses broken bytes with a CdrError."""

from __future__ import annotations

import struct

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from snake_msgs_py import cdr, contract, messages
from snake_msgs_py.errors import BagError, CdrError, ContractError


def _message() -> JointState:
    msg = JointState(name=['joint_1', 'j2', 'a_longer_name', 'ünï'], position=[0.1, -0.2, 0.3, 4.5],
                     velocity=[1.0, 2.0], effort=[])
    msg.header.stamp.sec, msg.header.stamp.nanosec = -5, 999_999_999
    msg.header.frame_id = 'base'
    return msg


def test_joint_state_reads_the_fields_rclpy_wrote() -> None:
    got = cdr.joint_state(serialize_message(_message()))
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (-5, 999_999_999, 'base')
    assert got.name == ['joint_1', 'j2', 'a_longer_name', 'ünï']
    assert list(got.position) == [0.1, -0.2, 0.3, 4.5]
    assert list(got.velocity) == [1.0, 2.0] and list(got.effort) == []


def test_empty_joint_state() -> None:
    got = cdr.joint_state(serialize_message(JointState()))
    assert got.name == [] and got.position == () and got.header.frame_id == ''


def test_every_truncation_into_the_fields_is_a_cdr_error() -> None:
    data = serialize_message(_message())
    full = cdr.joint_state(data)
    whole = [cut for cut in range(len(data) + 1) if _reads(data[:cut])]
    # rclpy's buffer runs on past the last field (the effort count, 0) with bytes of no
    # meaning; every cut before that field's end raises, every cut after it reads the same.
    end = whole[0]
    assert whole == list(range(end, len(data) + 1)) and data[end - 4:end] == bytes(4)
    assert all(cdr.joint_state(data[:cut]) == full for cut in whole)


def _reads(data: bytes) -> bool:
    try:
        cdr.joint_state(data)
    except CdrError:
        return False
    return True


def test_a_cdr_error_is_a_contract_error_and_a_bag_error() -> None:
    # Nodes refuse a broken message as they refuse an invalid one; the review reports it as
    # a bag problem.
    with pytest.raises(ContractError):
        cdr.joint_state(b'\x00\x01\x00\x00')
    with pytest.raises(BagError):
        cdr.joint_state(b'\x00\x01\x00\x00')


def test_a_length_past_the_end_is_refused_at_once() -> None:
    data = bytearray(serialize_message(JointState(name=['joint_1'])))
    # The name count (after stamp and the empty frame_id) claims 2**32 - 1 names.
    struct.pack_into('<I', data, 4 + 8 + 4 + 4, 0xFFFF_FFFF)
    with pytest.raises(CdrError, match='runs past the end'):
        cdr.joint_state(bytes(data))
    data = bytearray(serialize_message(JointState(position=[1.0])))
    struct.pack_into('<I', data, 4 + 8 + 4 + 4 + 4, 0x1000_0000)   # position count
    with pytest.raises(CdrError, match='float64 sequence of 2147483648 bytes'):
        cdr.joint_state(bytes(data))


def test_text_that_is_not_utf8() -> None:
    data = bytearray(serialize_message(JointState(name=['joint_1'])))
    name_at = data.index(b'joint_1')
    data[name_at] = 0xFF
    with pytest.raises(CdrError, match='not UTF-8'):
        cdr.joint_state(bytes(data))


def test_a_string_must_end_at_its_one_nul() -> None:
    data = bytearray(serialize_message(JointState(name=['joint_1'])))
    name_at = data.index(b'joint_1')
    without_nul = bytearray(data)
    without_nul[name_at + 7] = ord('X')   # 'joint_1X': no NUL at the end
    with pytest.raises(CdrError, match='does not end at its one NUL'):
        cdr.joint_state(bytes(without_nul))
    inner_nul = bytearray(data)
    inner_nul[name_at + 5] = 0            # a NUL inside the name
    with pytest.raises(CdrError, match='does not end at its one NUL'):
        cdr.joint_state(bytes(inner_nul))


def test_big_endian_and_other_encodings_are_refused() -> None:
    data = serialize_message(JointState())
    with pytest.raises(CdrError, match='encapsulation 0x0000'):
        cdr.joint_state(b'\x00\x00' + data[2:])
    with pytest.raises(CdrError, match='encapsulation 0x0007'):
        cdr.joint_state(b'\x00\x07' + data[2:])


def test_read_serialised_joint_state_checks_the_size_unread() -> None:
    big = serialize_message(JointState(name=['x' * 5000]))
    with pytest.raises(ContractError, match=f'joint_targets of {len(big)} bytes'):
        messages.read_serialised_joint_state(big, 'joint_targets', 4)
    names = list(contract.JOINT_NAMES)
    msg = messages.read_serialised_joint_state(
        serialize_message(JointState(name=names, position=[0.0] * len(names))), 'joint_states')
    assert messages.read_joint_state(msg).names == tuple(names)


@pytest.mark.parametrize('frame', ['', 'b', 'ba', 'bas', 'base', 'ünï'])
def test_written_joint_state_is_what_rclpy_reads(frame: str) -> None:
    from rclpy.serialization import deserialize_message
    names = ['joint_1', 'j2', 'a_longer_name', frame]
    data = cdr.write_joint_state(-5, 999_999_999, names, (0.1, -0.2, 0.3, 4.5), (1.0, 2.0), (), frame)
    expected = JointState(name=names, position=[0.1, -0.2, 0.3, 4.5], velocity=[1.0, 2.0], effort=[])
    expected.header.stamp.sec, expected.header.stamp.nanosec = -5, 999_999_999
    expected.header.frame_id = frame
    assert deserialize_message(data, JointState) == expected
    # The stack's reader reads it back, and needs its last byte: nothing is left out or over.
    got = cdr.joint_state(data)
    assert got.name == names and list(got.position) == [0.1, -0.2, 0.3, 4.5]
    with pytest.raises(CdrError):
        cdr.joint_state(data[:-1])


def test_empty_written_joint_state_is_rclpys_empty_one() -> None:
    from rclpy.serialization import deserialize_message
    assert deserialize_message(cdr.write_joint_state(0, 0, [], []), JointState) == JointState()


def test_writer_refuses_a_nul_inside_a_string() -> None:
    with pytest.raises(CdrError, match='NUL inside'):
        cdr.write_joint_state(0, 0, ['joint\x001'], [0.0])


def test_servo_commands_are_what_rclpy_reads() -> None:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import UInt8MultiArray
    chunks = [b'\x80\x01\x7f', b'', b'\xff' * 5]
    times = [(10, 20), None, (1_700_000_000_000_000_000, 1_700_000_000_000_000_123)]
    msg = deserialize_message(messages.servo_commands(chunks, times), UInt8MultiArray)
    assert bytes(msg.data) == b''.join(chunks) and msg.layout.data_offset == 0
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
        (f'{contract.WRITE_LABEL_PREFIX}10,20', 3, 3), ('', 0, 0),
        (f'{contract.WRITE_LABEL_PREFIX}1700000000000000000,1700000000000000123', 5, 5)]
