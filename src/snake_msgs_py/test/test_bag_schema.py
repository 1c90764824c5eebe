"""Schema text of bag channels: rosbag2's concatenation rule (docs/design.md#schema-rule)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from snake_msgs_py import contract
from snake_msgs_py.bag import schema as S
from snake_msgs_py.errors import BagError

SAMPLES = Path(__file__).parent / 'data' / 'rosbag2-samples'
RULE = '\n' + '=' * 80 + '\n'


def _msg(type_name: str) -> str:
    return S.definition_path(type_name).read_text()


def _sample_schemas(tmp_path: Path) -> dict[str, bytes]:
    copy = tmp_path / 'cdr_test_0.mcap'
    shutil.copy(SAMPLES / 'cdr_test' / 'cdr_test_0.mcap', copy)
    with open(copy, 'rb') as stream:
        return {s.name: s.data for s in make_reader(stream).get_summary().schemas.values()}


def test_joint_state_schema_is_hand_checked_concatenation() -> None:
    # JointState uses std_msgs/Header, which uses builtin_interfaces/Time: depth first.
    expected = (_msg('sensor_msgs/msg/JointState')
                + RULE + 'MSG: std_msgs/Header\n' + _msg('std_msgs/msg/Header')
                + RULE + 'MSG: builtin_interfaces/Time\n' + _msg('builtin_interfaces/msg/Time'))
    got = S.full_text('sensor_msgs/msg/JointState')
    assert got.name == 'sensor_msgs/msg/JointState'
    assert got.encoding == 'ros2msg'
    assert got.text == expected
    assert got.text.startswith('# This is a message that holds data')
    assert got.text.count('=' * 80) == 2


def test_short_type_name_is_accepted_and_normalised() -> None:
    assert S.full_text('sensor_msgs/JointState').name == 'sensor_msgs/msg/JointState'
    assert S.full_text('sensor_msgs/JointState').text == S.full_text(
        'sensor_msgs/msg/JointState').text


def test_dependencies_sorted_prefixed_and_primitives_skipped() -> None:
    text = ('# Foo comment line\n'
            'Bar[3] bars\n'
            'other_pkg/Zed z\n'
            'string<=5 bounded\n'
            'int32 FOO=3\n'
            'float64[] values\n'
            '  Alpha alpha\n')
    assert S.msg_dependencies(text, 'my_pkg') == ['my_pkg/Alpha', 'my_pkg/Bar', 'other_pkg/Zed']


def test_each_dependency_once_depth_first() -> None:
    # Odometry: PoseWithCovariance -> Pose -> Point, Quaternion; TwistWithCovariance -> Twist
    # -> Vector3; Header -> Time. Pose appears once although two types could reach it.
    parts = [p.name for p in S.split_full_text(S.full_text('nav_msgs/msg/Odometry').text)]
    assert parts == ['', 'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose',
                     'geometry_msgs/Point', 'geometry_msgs/Quaternion',
                     'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist',
                     'geometry_msgs/Vector3', 'std_msgs/Header', 'builtin_interfaces/Time']


@pytest.mark.parametrize('type_name', sorted(set(contract.TOPIC_TYPES.values())))
def test_contract_types_have_schemas_without_repeats(type_name: str) -> None:
    schema = S.full_text(type_name)
    names = [p.name for p in S.split_full_text(schema.text)]
    assert len(names) == len(set(names))
    # Rebuilding from the parts with the same rule gives the identical text.
    texts = {('' if not p.name else p.name): p.text for p in S.split_full_text(schema.text)}
    texts[type_name] = texts.pop('')
    assert S.full_text(type_name, S.dict_loader(texts)).text == schema.text


def test_type_hash_is_rihs01() -> None:
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', S.type_hash('sensor_msgs/msg/JointState'))
    assert S.type_hash('sensor_msgs/msg/JointState') != S.type_hash('std_msgs/msg/Header')


def test_unknown_types_give_clear_errors() -> None:
    with pytest.raises(BagError, match='no_such_pkg'):
        S.full_text('no_such_pkg/msg/Thing')
    with pytest.raises(BagError, match='no .msg or .idl'):
        S.full_text('std_msgs/msg/NoSuchType')
    with pytest.raises(BagError, match='invalid message type name'):
        S.full_text('JointState')


def test_real_rosbag2_schemas_follow_the_rule(tmp_path: Path) -> None:
    # rosbag2 wrote these: split them into definitions and re-apply our rule to the parts.
    schemas = _sample_schemas(tmp_path)
    texts: dict[str, str] = {}
    for name, data in schemas.items():
        parts = S.split_full_text(data.decode())
        texts[name] = parts[0].text
        texts.update({p.name: p.text for p in parts[1:]})
    arrays = [p.name for p in S.split_full_text(schemas['test_msgs/msg/Arrays'].decode())]
    assert arrays == ['', 'test_msgs/BasicTypes', 'test_msgs/Constants', 'test_msgs/Defaults']
    for name, data in schemas.items():
        assert S.full_text(name, S.dict_loader(texts)).data == data


def test_real_rosbag2_schemas_byte_exact_from_msg_files(tmp_path: Path) -> None:
    # Needs the .msg files of test_msgs (ros-jazzy-test-msgs wheel) in the environment.
    try:
        S.share_directory('test_msgs')
    except BagError:
        pytest.skip('ros-jazzy-test-msgs is not installed (its .msg files are needed)')
    for name, data in _sample_schemas(tmp_path).items():
        assert S.full_text(name).data == data
