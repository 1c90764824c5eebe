"""Tests of the shared contract: names, units, validation."""

import math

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
