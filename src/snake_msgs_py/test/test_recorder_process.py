"""The recorder as a real process in an isolated graph: record, stop by signal, read the bag."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Iterator

import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from snake_msgs_py import contract, messages, qos
from snake_msgs_py.bag import BagReader
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until

NAMESPACE = '/rec_test'
N_STATES = 25
N_COMMANDS = 5
TIMEOUT_S = 60.0


class Graph:
    """The test's own rclpy context in the recorder's domain: publishers and a /diagnostics tap."""

    def __init__(self, env: dict[str, str]) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('recorder_test', namespace=NAMESPACE, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.counts: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag,
                                      qos.DIAGNOSTICS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith('recorder'):
                self.counts = {kv.key: kv.value for kv in status.values}

    def spin_a_little(self) -> None:
        self.executor.spin_once(timeout_sec=0.05)

    def recorded(self, topic: str) -> int:
        self.spin_a_little()
        return int(self.counts.get(topic, '0'))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def graph(monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Graph, dict[str, str]]]:
    env = isolated_env()
    monkeypatch.setenv('ROS_DOMAIN_ID', env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    g = Graph(env)
    yield g, env
    g.close()


def _recorder(env: dict[str, str], bag: Path, tmp_path: Path, *extra: str) -> NodeProcess:
    return NodeProcess([sys.executable, '-m', 'snake_msgs_py.recorder', '--ros-args',
                        '-r', f'__ns:={NAMESPACE}', '-p', f'output:={bag}', *extra],
                       env, name='recorder', workdir=tmp_path)


def _record(graph: Graph, env: dict[str, str], tmp_path: Path, sig: int) -> tuple[Path, list]:
    bag = tmp_path / 'bag'
    # A burst of N_STATES: a keep-last history of 10 on the sending side would drop the
    # oldest before delivery, so the test's publisher keeps them all.
    burst = QoSProfile(depth=2 * N_STATES, reliability=qos.STATES.reliability,
                       durability=qos.STATES.durability)
    states = graph.node.create_publisher(JointState, contract.JOINT_STATES, burst)
    commands = graph.node.create_publisher(UInt8MultiArray, contract.SERVO_COMMANDS,
                                           qos.COMMANDS)
    sent = []
    with _recorder(env, bag, tmp_path) as proc:
        wait_until(lambda: (graph.spin_a_little() or states.get_subscription_count() > 0
                            and commands.get_subscription_count() > 0) or not proc.alive(),
                   TIMEOUT_S, 'the recorder to subscribe')
        assert proc.alive(), proc.stderr()
        for i in range(N_STATES):
            msg = messages.joint_state(Time(sec=100 + i), contract.JOINT_NAMES,
                                       [0.01 * i] * 4, [0.1] * 4)
            states.publish(msg)
            sent.append(msg)
            if i < N_COMMANDS:
                commands.publish(UInt8MultiArray(data=bytes([0x80, i])))
        try:
            wait_until(lambda: graph.recorded(f'{NAMESPACE}/joint_states') >= N_STATES
                       and graph.recorded(f'{NAMESPACE}/servo_commands') >= N_COMMANDS,
                       TIMEOUT_S, 'the recorder to report every message')
        except TimeoutError as err:
            raise AssertionError(f'{err}; last report {graph.counts}; recorder log:'
                                 f' {proc.stderr()}') from err
        code = proc.stop(sig)
        assert code == 0, proc.stderr()
        assert 'bag finished' in proc.stderr()
    return bag, sent


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_records_and_finalises_on_signal(graph, tmp_path: Path, sig: int) -> None:
    g, env = graph
    bag, sent = _record(g, env, tmp_path, sig)
    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts[f'{NAMESPACE}/joint_states'] == N_STATES
    assert counts[f'{NAMESPACE}/servo_commands'] == N_COMMANDS

    # rosbags opens and lists (its own CDR decoder rejects Fast CDR's padding, SPEC §5).
    with AnyReader([bag]) as reader:
        listed = {c.topic: c.msgcount for c in reader.connections}
        assert listed[f'{NAMESPACE}/joint_states'] == N_STATES
        assert sum(1 for _ in reader.messages()) == info['message_count']

    # The mcap reader with CRC checks; content decoded from the embedded schemas.
    with open(bag / 'bag_0.mcap', 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        got = [m for _, _, _, m in reader.iter_decoded_messages(
            topics=[f'{NAMESPACE}/joint_states'])]
    assert [m.header.stamp.sec for m in got] == [m.header.stamp.sec for m in sent]
    assert list(got[-1].position) == pytest.approx(list(sent[-1].position))
    assert list(got[0].name) == list(contract.JOINT_NAMES)

    ours = BagReader(bag)
    states = ours.topics[f'{NAMESPACE}/joint_states']
    assert states.offered_qos_profiles and states.offered_qos_profiles[0].reliability == 'reliable'
    assert states.type_hash.startswith('RIHS01_')
    stored = list(ours.messages([f'{NAMESPACE}/joint_states']))
    assert all(0 < m.publish_time_ns <= m.log_time_ns for m in stored)


def test_refuses_existing_bag(graph, tmp_path: Path) -> None:
    _, env = graph
    bag = tmp_path / 'taken'
    bag.mkdir()
    (bag / 'taken_0.mcap').write_bytes(b'precious')
    proc = _recorder(env, bag, tmp_path)
    wait_until(lambda: not proc.alive(), TIMEOUT_S, 'the recorder to exit')
    assert proc.stop() == 1
    assert 'already exists' in proc.stderr()
    assert (bag / 'taken_0.mcap').read_bytes() == b'precious'
