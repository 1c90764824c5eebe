"""Tests of the shared contract: names, units, validation."""

import math
from collections.abc import Sequence

import pytest

from snake_msgs_py import contract
from snake_msgs_py.errors import ContractError


def test_joint_and_link_names_follow_the_chain():
    assert contract.JOINT_NAMES == ('joint_1', 'joint_2', 'joint_3', 'joint_4')
    assert contract.LINK_FRAMES == ('link_1', 'link_2', 'link_3', 'link_4', 'link_5')
    assert contract.joint_names(6)[-1] == 'joint_6'
    assert len(contract.link_frames(8)) == 9
    with pytest.raises(ContractError, match='at least 1'):
        contract.joint_names(0)


def test_topic_names_are_relative_except_diagnostics():
    for topic in contract.TOPIC_TYPES:
        assert topic.startswith('/') == (topic == contract.DIAGNOSTICS), topic
    assert set(contract.TOPIC_TYPES) == set(contract.TOPIC_QOS)
    for service in (contract.GAIT_START, contract.GAIT_STOP, contract.GAIT_STEP,
                    contract.SERVO_ENABLE):
        assert not service.startswith('/')


def test_degree_radian_round_trip():
    assert contract.deg_to_rad([45.0, -90.0]) == pytest.approx([math.pi / 4, -math.pi / 2])
    assert contract.rad_to_deg(contract.deg_to_rad([-45, 19, 35.5])) == pytest.approx([-45, 19, 35.5])
    assert contract.JOINT_LIMIT_RAD == pytest.approx(math.radians(45))


def test_validation_reorders_to_contract_order():
    cmd = contract.validate_joint_vector(
        ['joint_3', 'joint_1', 'joint_4', 'joint_2'], [0.3, 0.1, 0.4, 0.2], [3, 1, 4, 2])
    assert cmd.names == contract.JOINT_NAMES
    assert cmd.positions == (0.1, 0.2, 0.3, 0.4)
    assert cmd.velocities == (1.0, 2.0, 3.0, 4.0)


@pytest.mark.parametrize('names, positions, velocities, message', [
    (['joint_1', 'joint_2', 'joint_3'], [0, 0, 0], [], 'missing'),
    (['joint_1', 'joint_2', 'joint_3', 'joint_9'], [0, 0, 0, 0], [], 'unknown'),
    (['joint_1', 'joint_1', 'joint_3', 'joint_4'], [0, 0, 0, 0], [], 'duplicate'),
    (list(contract.JOINT_NAMES), [0, 0, 0], [], '3 positions'),
    (list(contract.JOINT_NAMES), [0, 0, 0, 0], [1, 1], '2 velocities'),
    (list(contract.JOINT_NAMES), [0, math.nan, 0, 0], [], 'joint_2 position is nan'),
    (list(contract.JOINT_NAMES), [0, 0, math.inf, 0], [], 'joint_3 position is inf'),
    (list(contract.JOINT_NAMES), [0, 0, 0, 0], [1, -1, 1, 1], 'joint_2 velocity is -1'),
    (list(contract.JOINT_NAMES), [0, 0, 0, 0], [1, 1, 1, math.nan], 'joint_4 velocity'),
])
def test_validation_names_the_problem(names, positions, velocities, message):
    with pytest.raises(ContractError, match=message):
        contract.validate_joint_vector(names, positions, velocities)


def test_validation_limit_and_required_velocities():
    names = list(contract.JOINT_NAMES)
    contract.validate_joint_vector(names, [math.pi / 4] * 4, limit_rad=math.pi / 4)
    with pytest.raises(ContractError, match=r'joint_1 position 0\.8000 rad .* outside'):
        contract.validate_joint_vector(names, [0.8, 0, 0, 0], limit_rad=math.pi / 4)
    with pytest.raises(ContractError, match='0 velocities'):
        contract.validate_joint_vector(names, [0] * 4, require_velocities=True)


class CountingSequence(Sequence):
    """A list that counts how many elements were looked at (the work a check does)."""

    def __init__(self, items):
        self._items = list(items)
        self.touched = 0

    def __len__(self):
        return len(self._items)

    def __getitem__(self, key):
        if isinstance(key, slice):
            out = self._items[key]
            self.touched += len(out)
            return out
        self.touched += 1
        return self._items[key]


HOSTILE = {
    '1e5 duplicate names': (['joint_1'] * 100_000, [0.0] * 100_000, []),
    '1e5 unique names': ([f'joint_{i}' for i in range(100_000)], [0.0] * 100_000, []),
    '1e6 positions': (list(contract.JOINT_NAMES), [0.0] * 1_000_000, []),
    '1e6 velocities': (list(contract.JOINT_NAMES), [0.0] * 4, [1.0] * 1_000_000),
    '1 MB name': (['x' * 1_000_000, 'joint_2', 'joint_3', 'joint_4'], [0.0] * 4, []),
    '4 copies of a 1 MB name': (['x' * 1_000_000] * 4, [0.0] * 4, []),
}


@pytest.mark.parametrize('case', list(HOSTILE))
def test_hostile_vectors_are_refused_after_bounded_work_with_a_short_reason(case):
    names, positions, velocities = (CountingSequence(v) for v in HOSTILE[case])
    with pytest.raises(ContractError) as info:
        contract.validate_joint_vector(names, positions, velocities)
    reason = str(info.value)
    assert len(reason) <= contract.MAX_REASON_CHARS + 60, len(reason)
    # The work is bounded by the contract's joint count, not by the message's size.
    budget = 4 * (contract.NUM_JOINTS + contract.MAX_LISTED_NAMES)
    assert names.touched + positions.touched + velocities.touched <= budget
    # The reason says how big the bad part was.
    assert any(str(size) in reason for size in ('100000', '1000000')), reason


def test_duplicate_names_named_once_in_the_reason():
    with pytest.raises(ContractError, match=r"duplicate joint names \['joint_2'\]"):
        contract.validate_joint_vector(['joint_1', 'joint_2', 'joint_2', 'joint_4'], [0] * 4)


def test_cap_reason_and_quote_say_how_long_the_text_was():
    assert contract.cap_reason('short') == 'short'
    capped = contract.cap_reason('y' * 10_000)
    assert len(capped) < contract.MAX_REASON_CHARS + 60 and '10000 characters' in capped
    assert '1000000 characters' in contract.quote('z' * 1_000_000)
    assert contract.quote_names([f'n{i}' for i in range(100)]).endswith('… 94 more]')


def test_arrival_spread_and_joint_facts():
    assert contract.arrival_spread_s([1.0, 1.25, 1.1]) == pytest.approx(0.25)
    assert contract.arrival_spread_s([]) is None
    assert contract.JOINT_LIMIT_RAD == pytest.approx(math.radians(contract.JOINT_LIMIT_DEG))
    assert contract.JOINT_SPEED_LIMIT_DEG_S == 95.0   # docs/design.md#servo-calibration: speed 63, 0→180° in ≈1.9 s


def test_tf_and_robot_description_follow_the_ros_conventions():
    """tf reliable volatile; tf_static and robot_description transient local; all relative names."""
    from snake_msgs_py import qos
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    assert set(contract.CONVENTION_TOPIC_QOS) == set(contract.CONVENTION_TOPIC_TYPES)
    assert not set(contract.CONVENTION_TOPIC_TYPES) & set(contract.TOPIC_TYPES)
    tf, static, description = (qos.for_topic(t) for t in
                               (contract.TF, contract.TF_STATIC, contract.ROBOT_DESCRIPTION))
    assert tf.reliability == ReliabilityPolicy.RELIABLE and tf.durability == DurabilityPolicy.VOLATILE
    for profile in (static, description):
        assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert not any(t.startswith('/') for t in contract.CONVENTION_TOPIC_TYPES)


def test_json_object_checks_size_first_then_syntax_depth_and_kind():
    assert contract.json_object('{"a": [1, 2]}', 'servo_config', 100) == {'a': [1, 2]}
    for text, why in (('{' * 101, 'of 101 characters; expected at most 100'),
                      ('{"a": ', 'servo_config is not JSON'),
                      ('[' * 99, 'not JSON'),              # shallow enough: a syntax error
                      ('[1]', 'a JSON list; expected an object')):
        with pytest.raises(ContractError, match=why):
            contract.json_object(text, 'servo_config', 100)
    with pytest.raises(ContractError, match='of 20000 characters is nested too deep'):
        contract.json_object('[' * 20_000, 'servo_config', 100_000)
