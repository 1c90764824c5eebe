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
from snake_msgs_py.recorder.node import EXIT_WRITE_FAILED
from snake_msgs_py.runtime.spin import EXIT_BAD_CONFIGURATION
from snake_msgs_py.bag import BagReader
from snake_msgs_py.testing import NodeProcess, isolated_env, wait_until

NAMESPACE = '/rec_test'
N_STATES = 25
N_COMMANDS = 5
TIMEOUT_S = 60.0


class RecorderProbe:
    """The test's own rclpy context in the recorder's domain: publishers and a /diagnostics tap."""

    def __init__(self, env: dict[str, str], workdir: Path) -> None:
        # Only reports about bags under workdir count: another suite that happens to share
        # the random domain could run a recorder of its own.
        self.workdir = str(workdir)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('recorder_test', namespace=NAMESPACE, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.counts: dict[str, str] = {}
        self.summary: tuple[bytes, str] = (b'', '')
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag,
                                      qos.DIAGNOSTICS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith('recorder') and values.get('bag', '').startswith(
                    self.workdir):
                self.counts = values
                self.summary = (status.level, status.message)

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
def graph(monkeypatch: pytest.MonkeyPatch,
          tmp_path: Path) -> Iterator[tuple[RecorderProbe, dict[str, str]]]:
    env = isolated_env()
    monkeypatch.setenv('ROS_DOMAIN_ID', env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    g = RecorderProbe(env, tmp_path)
    yield g, env
    g.close()


def _recorder(env: dict[str, str], bag: Path, tmp_path: Path, *extra: str) -> NodeProcess:
    return NodeProcess([sys.executable, '-m', 'snake_msgs_py.recorder.node', '--ros-args',
                        '-r', f'__ns:={NAMESPACE}', '-p', f'output:={bag}', *extra],
                       env, name='recorder', workdir=tmp_path)


def _record(graph: RecorderProbe, env: dict[str, str], tmp_path: Path, sig: int,
            *extra: str) -> tuple[Path, list]:
    bag = tmp_path / 'bag'
    # A burst of N_STATES: a keep-last history of 10 on the sending side would drop the
    # oldest before delivery, so the test's publisher keeps them all.
    burst = QoSProfile(depth=2 * N_STATES, reliability=qos.STATES.reliability,
                       durability=qos.STATES.durability)
    states = graph.node.create_publisher(JointState, contract.JOINT_STATES, burst)
    commands = graph.node.create_publisher(UInt8MultiArray, contract.SERVO_COMMANDS,
                                           qos.COMMANDS)
    sent = []
    with _recorder(env, bag, tmp_path, *extra) as proc:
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


@pytest.mark.parametrize('sig,executor', [(signal.SIGINT, 'events'), (signal.SIGTERM, 'python')],
                         ids=['SIGINT-events', 'SIGTERM-python'])
def test_records_and_finalises_on_signal(graph, tmp_path: Path, sig: int, executor: str) -> None:
    g, env = graph
    bag, sent = _record(g, env, tmp_path, sig, '-p', f'executor:={executor}')
    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts[f'{NAMESPACE}/joint_states'] == N_STATES
    assert counts[f'{NAMESPACE}/servo_commands'] == N_COMMANDS

    # rosbags opens and lists (its own CDR decoder rejects Fast CDR's padding, docs/design.md#reader-quirks).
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
    # On either executor: the sender's source timestamp, before the receive time.
    assert all(0 < m.publish_time_ns < m.log_time_ns for m in stored)
    assert [m.sequence for m in stored] == list(range(1, N_STATES + 1))


def test_refuses_existing_bag(graph, tmp_path: Path) -> None:
    _, env = graph
    bag = tmp_path / 'taken'
    bag.mkdir()
    (bag / 'taken_0.mcap').write_bytes(b'precious')
    proc = _recorder(env, bag, tmp_path)
    wait_until(lambda: not proc.alive(), TIMEOUT_S, 'the recorder to exit')
    assert proc.stop() == EXIT_BAD_CONFIGURATION
    assert 'bad configuration: parameter output:' in proc.stderr()
    assert 'already exists' in proc.stderr()
    assert (bag / 'taken_0.mcap').read_bytes() == b'precious'


def test_discovered_topics_and_matched_qos(graph, tmp_path: Path) -> None:
    from rclpy.qos import ReliabilityPolicy
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    g, env = graph
    bag = tmp_path / 'disc'
    lossy = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
    extra = g.node.create_publisher(String, 'extra', lossy)
    ignored = g.node.create_publisher(String, 'extra_ignored', lossy)
    # A contract topic offered best-effort: a reliable subscription would never match it.
    markers = g.node.create_publisher(MarkerArray, contract.MARKERS, lossy)
    with _recorder(env, bag, tmp_path, '-p', f"include:=['{NAMESPACE}/extra.*']",
                   '-p', "exclude:=['.*_ignored']", '-p', 'discovery_period_s:=0.2') as proc:
        def delivered() -> bool:
            # Best-effort gives no delivery guarantee: publish until the recorder has some.
            extra.publish(String(data='hello'))
            ignored.publish(String(data='nope'))
            markers.publish(MarkerArray())
            return (g.recorded(f'{NAMESPACE}/extra') >= 3
                    and g.recorded(f'{NAMESPACE}/markers') >= 3) or not proc.alive()
        wait_until(delivered, TIMEOUT_S, 'the recorder to record the discovered topics')
        assert proc.stop(signal.SIGINT) == 0, proc.stderr()
    reader = BagReader(bag)
    assert f'{NAMESPACE}/extra_ignored' not in reader.topics
    topic = reader.topics[f'{NAMESPACE}/extra']
    assert topic.type == 'std_msgs/msg/String' and topic.message_count >= 3
    assert topic.offered_qos_profiles[0].reliability == 'best_effort'
    assert reader.topics[f'{NAMESPACE}/markers'].offered_qos_profiles[0].reliability == (
        'best_effort')
    assert {m.data for _, m in reader.decoded([f'{NAMESPACE}/extra'])} == {'hello'}


def _publish_states(g: RecorderProbe, count: int) -> None:
    burst = QoSProfile(depth=2 * count, reliability=qos.STATES.reliability,
                       durability=qos.STATES.durability)
    states = g.node.create_publisher(JointState, contract.JOINT_STATES, burst)
    wait_until(lambda: g.spin_a_little() or states.get_subscription_count() > 0,
               TIMEOUT_S, 'the recorder to subscribe')
    for i in range(count):
        states.publish(messages.joint_state(Time(sec=i), contract.JOINT_NAMES, [0.0] * 4))


def test_sigkill_leaves_everything_up_to_the_last_chunk(graph, tmp_path: Path) -> None:
    g, env = graph
    bag = tmp_path / 'killed'
    with _recorder(env, bag, tmp_path, '-p', 'flush_period_s:=0.2') as proc:
        _publish_states(g, N_STATES)
        wait_until(lambda: g.recorded(f'{NAMESPACE}/joint_states') >= N_STATES,
                   TIMEOUT_S, 'the recorder to report every message')

        def flushed() -> bool:
            # The flush timer closes the open chunk within flush_period_s.
            reader = BagReader(bag, allow_truncated=True)
            topic = reader.topics.get(f'{NAMESPACE}/joint_states')
            return topic is not None and topic.message_count >= N_STATES
        wait_until(flushed, TIMEOUT_S, 'the messages to reach the file')
        proc.stop(signal.SIGKILL)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(Exception, match='truncated'):
        BagReader(bag)
    reader = BagReader(bag, allow_truncated=True)
    states = [m for _, m in reader.decoded([f'{NAMESPACE}/joint_states'])]
    assert [m.header.stamp.sec for m in states] == list(range(N_STATES))


def test_unwritable_output_is_bad_configuration(graph, tmp_path: Path) -> None:
    _, env = graph
    (tmp_path / 'plain_file').write_text('not a directory')
    proc = _recorder(env, tmp_path / 'plain_file' / 'bag', tmp_path)
    wait_until(lambda: not proc.alive(), TIMEOUT_S, 'the recorder to exit')
    assert proc.stop() == EXIT_BAD_CONFIGURATION
    err = proc.stderr()
    assert 'bad configuration: parameter output: cannot create' in err and 'plain_file' in err


@pytest.mark.parametrize('executor', ['events', 'python'])
def test_full_disk_while_recording_is_a_write_failure_exit(graph, tmp_path: Path, executor: str) -> None:
    # A file size limit makes write() fail (EFBIG; Python ignores SIGXFSZ) as a full disk would.
    # The failure happens in a message's callback, which on the events executor must not raise
    # (an exception out of a Waitable crashes it): exit 1 with the reason, on both.
    g, env = graph
    bag = tmp_path / 'full'
    limit = 12_000
    wrapper = ('import os, resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE,'
               f' ({limit}, {limit})); os.execv(sys.executable, [sys.executable] + sys.argv[1:])')
    proc = NodeProcess([sys.executable, '-c', wrapper, '-m', 'snake_msgs_py.recorder.node',
                        '--ros-args', '-r', f'__ns:={NAMESPACE}', '-p', f'output:={bag}',
                        '-p', 'chunk_size_kib:=1', '-p', 'compression:=none',
                        '-p', f'executor:={executor}'],
                       env, name='recorder', workdir=tmp_path)
    try:
        burst = QoSProfile(depth=500, reliability=qos.STATES.reliability,
                           durability=qos.STATES.durability)
        states = g.node.create_publisher(JointState, contract.JOINT_STATES, burst)
        wait_until(lambda: g.spin_a_little() or states.get_subscription_count() > 0
                   or not proc.alive(), TIMEOUT_S, 'the recorder to subscribe')

        def stopped() -> bool:
            states.publish(messages.joint_state(Time(sec=1), contract.JOINT_NAMES, [0.0] * 4))
            return not proc.alive()
        wait_until(stopped, TIMEOUT_S, 'the recorder to stop on the write error')
    finally:
        code = proc.stop()
    assert code == EXIT_WRITE_FAILED, proc.stderr()
    assert 'recorder: error: cannot write' in proc.stderr()
    assert 'File too large' in proc.stderr()
    # Everything written before the failure is still readable.
    reader = BagReader(bag, allow_truncated=True)
    assert reader.topics[f'{NAMESPACE}/joint_states'].message_count > 0


def test_topics_parameter_limits_the_recording(graph, tmp_path: Path) -> None:
    g, env = graph
    bag = tmp_path / 'only'
    with _recorder(env, bag, tmp_path, '-p', "topics:=['joint_states']",
                   '-p', 'discovery_period_s:=0.2') as proc:
        burst = QoSProfile(depth=2 * N_STATES, reliability=qos.STATES.reliability,
                           durability=qos.STATES.durability)
        states = g.node.create_publisher(JointState, contract.JOINT_STATES, burst)
        targets = g.node.create_publisher(JointState, contract.JOINT_TARGETS, qos.COMMANDS)
        wait_until(lambda: g.spin_a_little() or states.get_subscription_count() > 0,
                   TIMEOUT_S, 'the recorder to subscribe to joint_states')
        for i in range(N_STATES):
            states.publish(messages.joint_state(Time(sec=i), contract.JOINT_NAMES, [0.0] * 4))
            targets.publish(messages.joint_state(Time(sec=i), contract.JOINT_NAMES, [0.0] * 4))
        wait_until(lambda: g.recorded(f'{NAMESPACE}/joint_states') >= N_STATES,
                   TIMEOUT_S, 'the recorder to report every message')
        assert targets.get_subscription_count() == 0
        assert proc.stop(signal.SIGINT) == 0, proc.stderr()
    assert set(BagReader(bag).topics) == {f'{NAMESPACE}/joint_states'}


def test_bad_parameter_leaves_no_bag_behind(graph, tmp_path: Path) -> None:
    _, env = graph
    bag = tmp_path / 'never'
    proc = _recorder(env, bag, tmp_path, '-p', "topics:=['joint_states']",
                     '-p', "include:=['(unclosed']")
    wait_until(lambda: not proc.alive(), TIMEOUT_S, 'the recorder to exit')
    assert proc.stop() == EXIT_BAD_CONFIGURATION
    assert 'include' in proc.stderr() and 'not a regular expression' in proc.stderr()
    assert not bag.exists()
    # An error after the bag was created removes the empty bag again.
    proc = _recorder(env, bag, tmp_path, '-p', "topics:=['bad name!']")
    wait_until(lambda: not proc.alive(), TIMEOUT_S, 'the recorder to exit')
    assert proc.stop() == EXIT_BAD_CONFIGURATION
    assert "'bad name!' is not a valid topic name" in proc.stderr()
    assert not bag.exists()


def test_repeated_signals_still_finish_the_bag(graph, tmp_path: Path) -> None:
    # An impatient Ctrl-C Ctrl-C (or SIGINT then SIGTERM) must not cut the summary short.
    g, env = graph
    bag = tmp_path / 'impatient'
    proc = _recorder(env, bag, tmp_path)
    try:
        _publish_states(g, N_STATES)
        wait_until(lambda: g.recorded(f'{NAMESPACE}/joint_states') >= N_STATES,
                   TIMEOUT_S, 'the recorder to report every message')
        for sig in (signal.SIGINT, signal.SIGINT, signal.SIGTERM, signal.SIGINT):
            proc.proc.send_signal(sig)
    finally:
        code = proc.stop(signal.SIGINT)
    assert code == 0, proc.stderr()
    assert (bag / 'metadata.yaml').exists()
    assert BagReader(bag).topics[f'{NAMESPACE}/joint_states'].message_count == N_STATES


def test_runtime_parameters_checked(graph, tmp_path: Path) -> None:
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    g, env = graph
    with _recorder(env, tmp_path / 'params', tmp_path) as proc:
        client = AsyncParameterClient(g.node, f'{NAMESPACE}/recorder')
        wait_until(lambda: g.spin_a_little() or client.services_are_ready()
                   or not proc.alive(), TIMEOUT_S, 'the recorder\'s parameter services')

        def set_(param: Parameter):
            future = client.set_parameters([param])
            wait_until(lambda: g.spin_a_little() or future.done(), TIMEOUT_S,
                       f'the answer to setting {param.name}')
            return future.result().results[0]

        bad = set_(Parameter('flush_period_s', Parameter.Type.DOUBLE, 600.0))
        assert not bad.successful and 'flush_period_s' in bad.reason
        assert set_(Parameter('flush_period_s', Parameter.Type.DOUBLE, 0.5)).successful
        got = client.get_parameters(['flush_period_s'])
        wait_until(lambda: g.spin_a_little() or got.done(), TIMEOUT_S, 'flush_period_s')
        assert got.result().values[0].double_value == 0.5
        fixed = set_(Parameter('output', Parameter.Type.STRING, str(tmp_path / 'other')))
        assert not fixed.successful  # read-only: the bag cannot move while recording
        assert proc.stop(signal.SIGINT) == 0, proc.stderr()


def test_topic_with_a_publisher_but_no_message_is_listed(graph, tmp_path: Path) -> None:
    from nav_msgs.msg import Odometry

    g, env = graph
    bag = tmp_path / 'quiet'
    odom = g.node.create_publisher(Odometry, contract.ODOM, qos.OUTPUTS)
    with _recorder(env, bag, tmp_path, '-p', 'discovery_period_s:=0.2') as proc:
        wait_until(lambda: g.spin_a_little() or odom.get_subscription_count() > 0
                   or not proc.alive(), TIMEOUT_S, 'the recorder to subscribe to odom')
        # Registration follows the subscription within one discovery period; wait on the
        # recorder's own reports to be sure a discovery pass ran after it subscribed.
        first = g.recorded('messages')
        wait_until(lambda: g.recorded('messages') > first + 1, TIMEOUT_S,
                   'two more recorder reports')
        assert proc.stop(signal.SIGINT) == 0, proc.stderr()
    reader = BagReader(bag)
    assert reader.topics[f'{NAMESPACE}/odom'].message_count == 0
    assert reader.topics[f'{NAMESPACE}/odom'].offered_qos_profiles[0].reliability == 'reliable'
    with AnyReader([bag]) as other:
        assert {c.topic: c.msgcount for c in other.connections}[f'{NAMESPACE}/odom'] == 0


@pytest.mark.parametrize('stamped', [False, True], ids=['Twist', 'TwistStamped'])
def test_cmd_vel_is_recorded_by_default_in_the_type_it_is_offered(graph, tmp_path: Path,
                                                                  stamped: bool) -> None:
    from geometry_msgs.msg import Twist, TwistStamped

    g, env = graph
    bag = tmp_path / 'cmd_vel'
    kind = TwistStamped if stamped else Twist
    pub = g.node.create_publisher(kind, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    with _recorder(env, bag, tmp_path, '-p', 'discovery_period_s:=0.2') as proc:
        def delivered() -> bool:
            msg = kind()
            (msg.twist if stamped else msg).linear.x = 0.02
            pub.publish(msg)   # best effort: publish until some are recorded
            g.spin_a_little()
            return g.recorded(f'{NAMESPACE}/cmd_vel') >= 3 or not proc.alive()
        wait_until(delivered, TIMEOUT_S, 'the recorder to record cmd_vel')
        assert proc.stop(signal.SIGINT) == 0, proc.stderr()
    reader = BagReader(bag)
    topic = reader.topics[f'{NAMESPACE}/cmd_vel']
    assert topic.type == f'geometry_msgs/msg/{kind.__name__}' and topic.message_count >= 3
    assert {round(getattr(m, 'twist', m).linear.x, 6)
            for _, m in reader.decoded([f'{NAMESPACE}/cmd_vel'])} == {0.02}


FLOOD_BYTES = 1 << 20   # one message's position array
STOP_BOUND_S = 2.0      # SIGTERM during a burst still exits within 2 s


def test_flood_of_large_messages_keeps_it_recording_reporting_and_stoppable(graph, tmp_path: Path) -> None:
    import subprocess
    import threading
    g, env = graph
    bag = tmp_path / 'flood'
    reports: list[int] = []   # the recorder's 'messages' value, one per /diagnostics report

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith('recorder') and values.get('bag', '').startswith(str(tmp_path)):
                reports.append(int(values['messages']))
                assert len(status.message) <= contract.MAX_REASON_CHARS
    g.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diag, qos.DIAGNOSTICS)
    states = g.node.create_publisher(JointState, contract.JOINT_STATES, qos.STATES)
    big = messages.joint_state(Time(sec=1), contract.JOINT_NAMES, [0.25] * (FLOOD_BYTES // 8))
    stop = threading.Event()
    sent = [0]

    def flood() -> None:
        while not stop.is_set():
            states.publish(big)
            sent[0] += 1
    with _recorder(env, bag, tmp_path) as proc:
        wait_until(lambda: g.spin_a_little() or states.get_subscription_count() > 0 or not proc.alive(),
                   TIMEOUT_S, 'the recorder to subscribe')
        assert proc.alive(), proc.stderr()
        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
        try:
            # While the flood goes on, the recorder keeps recording and keeps reporting.
            wait_until(lambda: g.spin_a_little() or len(reports) >= 2 and reports[-1] >= 20,
                       TIMEOUT_S, 'the recorder to record 20 large messages and report it')
            seen = len(reports)
            wait_until(lambda: g.spin_a_little() or len(reports) >= seen + 3, TIMEOUT_S,
                       'three more reports during the flood')
            assert reports[-1] > reports[seen - 1], reports   # still recording
            assert proc.alive(), proc.stderr()
            proc.proc.send_signal(signal.SIGTERM)   # in the middle of the flood
            try:
                code = proc.proc.wait(STOP_BOUND_S)
            except subprocess.TimeoutExpired:
                pytest.fail(f'recorder still running {STOP_BOUND_S} s after SIGTERM in a flood'
                            f' ({sent[0]} messages of {FLOOD_BYTES} bytes sent)')
        finally:
            stop.set()
            flooder.join(10)
        assert code == 0, proc.stderr()
        assert 'bag finished' in proc.stderr() and 'Traceback' not in proc.stderr()
    reader = BagReader(bag)   # finalised: summary and metadata.yaml, not truncated
    assert not reader.truncated and (bag / 'metadata.yaml').is_file()
    topic = reader.topics[f'{NAMESPACE}/joint_states']
    assert reader.message_count >= reports[-1] and 0 < topic.message_count <= sent[0]
    sizes = {len(m.data) for m in reader.messages() if m.topic == topic.name}
    assert min(sizes) > FLOOD_BYTES   # stored whole


def test_many_topics_give_capped_diagnostics(graph, tmp_path: Path) -> None:
    from snake_msgs_py.recorder.node import MAX_TOPIC_VALUES
    g, env = graph
    names = [f'silent_topic_{i:04d}' for i in range(300)]   # requested, never published
    latest = []

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith('recorder') and values.get('bag', '').startswith(str(tmp_path)):
                latest.append((status.message, values))
    g.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, on_diag, qos.DIAGNOSTICS)
    with _recorder(env, tmp_path / 'many', tmp_path, '-p', f'topics:=[{",".join(names)}]') as proc:
        wait_until(lambda: g.spin_a_little() or latest or not proc.alive(), TIMEOUT_S,
                   'a report of the recorder')
        assert proc.alive(), proc.stderr()
        assert proc.stop(signal.SIGTERM) == 0, proc.stderr()
    message, values = latest[-1]
    assert 'waiting for publishers on 300 topics' in message and '… 297 more]' in message, message
    assert len(message) <= contract.MAX_REASON_CHARS + 40, message
    listed = [k for k in values if k.startswith(f'{NAMESPACE}/silent_topic_')]
    assert len(listed) == MAX_TOPIC_VALUES and values['topics_not_listed'] == str(300 - MAX_TOPIC_VALUES)


@pytest.mark.parametrize('param,value', [('executor', 'threads'), ('compression', 'gzip'),
                                         ('chunk_size_kib', '0')])
def test_bad_start_parameter_exits_2_naming_it(graph, tmp_path: Path, param: str,
                                               value: str) -> None:
    _, env = graph
    proc = NodeProcess([sys.executable, '-m', 'snake_msgs_py.recorder.node', '--ros-args',
                        '-p', f'output:={tmp_path / "bag"}', '-p', f'{param}:={value}'],
                       env, name='recorder', workdir=tmp_path)
    wait_until(lambda: not proc.alive(), TIMEOUT_S, 'the recorder to exit')
    assert proc.stop() == EXIT_BAD_CONFIGURATION
    assert f'bad configuration: parameter {param}' in proc.stderr()
    assert not (tmp_path / 'bag').exists()


def _free_mib(path: Path) -> float:
    import shutil
    return shutil.disk_usage(path).free / (1024 * 1024)


def test_free_space_on_diagnostics_and_an_early_warning_in_minutes(graph, tmp_path: Path) -> None:
    # 500 MiB above the reserve at a few KiB/s is far less than 10000 minutes: WARN, named.
    g, env = graph
    reserve = max(1.0, _free_mib(tmp_path) - 500.0)
    states = g.node.create_publisher(JointState, contract.JOINT_STATES, qos.STATES)
    with _recorder(env, tmp_path / 'bag', tmp_path, '-p', 'compression:=none',
                   '-p', 'flush_period_s:=0.1', '-p', 'diagnostics_period_s:=0.2',
                   '-p', 'disk_warn_minutes:=10000.0', '-p', f'disk_reserve_mib:={reserve}') as proc:
        def warned() -> bool:
            states.publish(messages.joint_state(Time(sec=1), contract.JOINT_NAMES, [0.0] * 4))
            g.spin_a_little()
            return g.summary[0] == b'\x01' and 'disk filling' in g.summary[1] or not proc.alive()
        wait_until(warned, TIMEOUT_S, 'WARN: disk filling')
        assert proc.alive(), proc.stderr()
        assert 'min of recording left' in g.summary[1] and 'disk_warn_minutes' in g.summary[1]
        assert float(g.counts['disk_free_mib']) > reserve and float(g.counts['bag_rate_kib_s']) > 0
        assert float(g.counts['disk_minutes_left']) < 10000.0
        assert proc.stop(signal.SIGINT) == 0
        assert proc.stderr().count('disk filling') == 1   # logged once per episode
    BagReader(tmp_path / 'bag')   # finished


def test_below_the_reserve_it_stops_with_the_bag_finalised(graph, tmp_path: Path) -> None:
    g, env = graph
    reserve = _free_mib(tmp_path) + 1000.0   # already below it: stop at the first look
    states = g.node.create_publisher(JointState, contract.JOINT_STATES, qos.STATES)
    with _recorder(env, tmp_path / 'bag', tmp_path, '-p', f'disk_reserve_mib:={reserve}') as proc:
        def stopped() -> bool:
            states.publish(messages.joint_state(Time(sec=1), contract.JOINT_NAMES, [0.0] * 4))
            return not proc.alive()
        wait_until(stopped, TIMEOUT_S, 'the recorder to stop below the reserve')
        code = proc.stop()
    assert code == EXIT_WRITE_FAILED, proc.stderr()
    assert 'disk nearly full' in proc.stderr() and 'bag finished' in proc.stderr()
    reader = BagReader(tmp_path / 'bag')   # finalised: opens without allow_truncated
    assert not reader.truncated and (tmp_path / 'bag' / 'metadata.yaml').is_file()
