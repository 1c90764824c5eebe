"""The graph through the real ROS 2 tools: ros2 launch, the ros2 CLI, tf and the robot model.

The tools come from the tools venv (tools_venv.py: the ROS wheels plus ../shared/vendor, the
stack installed into it), as on a robot with ROS 2 Jazzy from apt; the graph is started with
``ros2 launch snake_bringup snake.launch.py`` from there, so its kinematics has tf2_msgs and
publishes tf. This test process (the product's .venv) watches the same isolated ROS domain
with a GraphProbe and reads the bags with independent readers (mcap_ros2, rosbags).
Without ../shared/vendor these tests skip and say why.
"""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry

import tools_venv as tools
from snake_msgs_py import contract, qos
from snake_msgs_py.testing import GraphProbe, NodeProcess, isolated_env, wait_until

NS = '/snake'
NODES = {f'{NS}/{name}' for name in ('servo_driver', 'kinematics', 'gait_planner', 'recorder')}
CLI_TIMEOUT_S = 120
# ros2 service call: how long a reply may take before the call goes out again, and how often.
SERVICE_REPLY_S = 30
SERVICE_CALL_TRIES = 3
# The launch process's own node (launch_ros) is listed by ros2 node list too.
LAUNCH_NODE_PREFIX = '/launch_ros_'
TWIST_FORWARD = '{linear: {x: 0.02}}'
# On a loaded machine (other suites beside this one) joint_states can stall for over a
# second; the planner's defaults would hold the gait then, as they should on a robot.
PATIENT_PLANNER = """/**/gait_planner:
  ros__parameters:
    feedback_max_age_s: 10.0
    min_timeout_s: 10.0
"""


class Tools:
    """Runs the tools venv's ros2 on one isolated ROS domain."""

    def __init__(self, venv: Path, env: dict[str, str]) -> None:
        self.venv = venv
        self.env = tools.tools_env(venv, env)

    def argv(self, *args: str) -> list[str]:
        return [str(self.venv / 'bin' / 'ros2'), *args]

    def run(self, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        """``ros2 args...`` to completion (within CLI_TIMEOUT_S); its result."""
        proc = subprocess.run(self.argv(*args), env=self.env, capture_output=True, text=True,
                              timeout=CLI_TIMEOUT_S, stdin=subprocess.DEVNULL)
        if check:
            assert proc.returncode == 0, f'ros2 {" ".join(args)}: {proc.stdout}\n{proc.stderr}'
        return proc

    def call(self, service: str, srv_type: str, request: str) -> str:
        """``ros2 service call``'s output; asked again when its reply was lost.

        A server that has just been discovered can answer before its reply writer has
        matched the CLI's reader (DDS discovery is per endpoint, and the CLI sends once): the
        CLI then waits for ever after 'making request'. That is the CLI's race, not the
        service's, so a call whose reply does not come within SERVICE_REPLY_S goes out again.
        """
        argv = self.argv('service', 'call', service, srv_type, request)
        for _ in range(SERVICE_CALL_TRIES - 1):
            try:
                done = subprocess.run(argv, env=self.env, capture_output=True, text=True,
                                      timeout=SERVICE_REPLY_S, stdin=subprocess.DEVNULL)
            except subprocess.TimeoutExpired as err:
                if b'making request' not in (err.stdout or b''):
                    raise
                continue
            assert done.returncode == 0, f'ros2 service call {service}: {done.stdout}\n{done.stderr}'
            return done.stdout
        return self.run('service', 'call', service, srv_type, request).stdout

    def start(self, name: str, *args: str, workdir: Path) -> NodeProcess:
        """``ros2 args...`` in the background (stopped by the caller)."""
        return NodeProcess(self.argv(*args), self.env, name=name, workdir=workdir)


def _launch_output(proc: NodeProcess) -> str:
    return proc.stdout() + proc.stderr()


@pytest.fixture(scope='module')
def graph(tools_venv, tmp_path_factory):
    """``ros2 launch snake_bringup snake.launch.py control:=cmd_vel`` running, its driver active."""
    env = isolated_env()
    cli = Tools(tools_venv, env)
    work = tmp_path_factory.mktemp('launch_cli')
    params = work / 'patient.yaml'
    params.write_text(PATIENT_PLANNER)
    launch = cli.start('launch', 'launch', 'snake_bringup', 'snake.launch.py', 'control:=cmd_vel',
                       f'bag:={work / "bag"}', f'params_file:={params}', workdir=work)
    try:
        # A hidden node (leading underscore): ros2 node list does not show it.
        with GraphProbe(env, name='_tools_test_probe') as probe:
            wait_until(lambda: NODES <= probe.node_names() or not launch.alive(), 120,
                       'the launched nodes')
            assert launch.alive(), _launch_output(launch)[-3000:]
            wait_until(lambda: 'active: target frames allowed' in _launch_output(launch)
                       or not launch.alive(), 120, 'servo_driver to be active')
            assert launch.alive(), _launch_output(launch)[-3000:]
            yield cli, launch, probe
    finally:
        code = launch.stop(signal.SIGINT, timeout_s=60)
        cli.run('daemon', 'stop', check=False)
        assert code == 0, _launch_output(launch)[-3000:]


def _holds(launch: NodeProcess) -> int:
    """How often the launched planner has said it holds the gait (phase held or faulted)."""
    return sum(line.count('[snake.gait_planner]: held: ') + line.count('[snake.gait_planner]: faulted: ')
               for line in _launch_output(launch).splitlines())


def _odom_x(probe: GraphProbe) -> list[Odometry]:
    return probe.collect(Odometry, f'{NS}/{contract.ODOM}', qos.for_topic(contract.ODOM))


def _listed(cli: Tools, *args: str, until) -> set[str]:
    """What ``ros2 <args>`` lists once ``until(listed)`` holds (discovery takes its time)."""
    def listing():
        names = set(cli.run(*args).stdout.split())
        return names if until(names) else None
    return wait_until(listing, CLI_TIMEOUT_S, f'ros2 {" ".join(args)}', interval_s=0.5)


def test_node_list_is_exactly_our_nodes(graph):
    cli, _, _ = graph
    names = _listed(cli, 'node', 'list', until=lambda n: NODES <= n)
    assert {n for n in names if not n.startswith(LAUNCH_NODE_PREFIX)} == NODES, names


def test_topic_echo_once_of_every_topic(graph, tmp_path):
    """ros2 topic echo --once of every contract topic and of tf and robot_description."""
    cli, _, _ = graph
    types = {**contract.TOPIC_TYPES, **contract.CONVENTION_TOPIC_TYPES}
    del types[contract.TF_STATIC]   # nothing of ours is static
    topics = {(t if t.startswith('/') else f'{NS}/{t}'): t for t in types}
    # cmd_vel (and so joint_targets) only carry what someone drives.
    driver = cli.start('pub', 'topic', 'pub', '-r', '5', f'{NS}/cmd_vel',
                       'geometry_msgs/msg/Twist', TWIST_FORWARD, workdir=tmp_path)
    try:
        # With the type given, echo need not wait for discovery to name it; a latched topic
        # needs a transient-local reader to get what was sent before it joined.
        echoes = {t: subprocess.Popen(cli.argv('topic', 'echo', '--once', *_qos_args(short), t,
                                               types[short]), env=cli.env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                      stdin=subprocess.DEVNULL)
                  for t, short in topics.items()}
        results = {t: p.communicate(timeout=CLI_TIMEOUT_S) for t, p in echoes.items()}
    finally:
        driver.stop()
    for topic, (out, err) in results.items():
        assert echoes[topic].returncode == 0 and out.strip(), f'{topic}: {out}\n{err}'
    assert 'name:\n- joint_1' in results[f'{NS}/joint_states'][0]
    assert 'child_frame_id: base_link' in results[f'{NS}/odom'][0]
    assert 'Generated by snake_kinematics.robot_model' in results[f'{NS}/robot_description'][0]


def _qos_args(topic: str) -> list[str]:
    """ros2 topic echo's QoS options for a topic of ours (the contract's durability and reliability)."""
    spec = {**contract.TOPIC_QOS, **contract.CONVENTION_TOPIC_QOS}[topic]
    return ['--qos-durability', 'transient_local' if spec.transient_local else 'volatile',
            '--qos-reliability', 'reliable' if spec.reliable else 'best_effort']


def _echo_tf(cli: Tools, ns: str) -> str:
    return cli.run('topic', 'echo', '--once', f'{ns}/tf', contract.CONVENTION_TOPIC_TYPES[contract.TF]).stdout


def test_tf_echo_shows_odom_to_base_link(graph):
    cli, _, _ = graph
    out = _echo_tf(cli, NS)
    first = out.split('- header:')[1]   # the first transform of the message
    assert 'frame_id: odom' in first and 'child_frame_id: base_link' in first, out
    for child in ('link_1', 'hinge_1', 'link_5'):
        assert f'child_frame_id: {child}' in out, out
    info = _publisher_info(cli, f'{NS}/tf')
    assert 'Node name: kinematics' in info and f'Node namespace: {NS}' in info, info
    assert 'Durability: VOLATILE' in info and 'Reliability: RELIABLE' in info, info
    static = _publisher_info(cli, f'{NS}/robot_description')
    assert 'Durability: TRANSIENT_LOCAL' in static, static


def _publisher_info(cli: Tools, topic: str) -> str:
    """ros2 topic info --verbose of ``topic`` once it lists a publisher."""
    def info():
        # The CLI's daemon may not have discovered the topic yet ('Unknown topic', exit 1),
        # or its publisher's node (an endpoint is discovered before its node's name, which
        # reads _NODE_NAME_UNKNOWN_ meanwhile), though a subscriber of this test already got
        # its messages: ask again.
        done = cli.run('topic', 'info', '--verbose', topic, check=False)
        out = done.stdout
        known = 'Publisher count: 0' not in out and '_NODE_NAMESPACE_UNKNOWN_' not in out
        return out if done.returncode == 0 and known else None
    return wait_until(info, CLI_TIMEOUT_S, f'a publisher of {topic}', interval_s=0.5)


def test_topic_hz_of_joint_states(graph, tmp_path):
    cli, _, _ = graph
    hz = cli.start('hz', 'topic', 'hz', '--window', '20', f'{NS}/joint_states', workdir=tmp_path)
    try:
        line = wait_until(lambda: next((ln for ln in hz.stdout().splitlines()
                                        if ln.startswith('average rate:')), None)
                          or (not hz.alive() and 'exited'), CLI_TIMEOUT_S, 'ros2 topic hz to report')
    finally:
        hz.stop()
    assert line != 'exited', hz.stderr()
    assert float(line.split(':')[1]) > 0.0, line


def test_topic_pub_cmd_vel_moves_the_body(graph, tmp_path):
    cli, _, probe = graph
    odom = _odom_x(probe)
    wait_until(lambda: odom, 60, 'odom')
    start = odom[-1].pose.pose.position.x
    driver = cli.start('pub', 'topic', 'pub', '-r', '5', f'{NS}/cmd_vel',
                       'geometry_msgs/msg/Twist', TWIST_FORWARD, workdir=tmp_path)
    try:
        # Forward in odom: the gait's travel is about 2 l (0.1 m) per cycle.
        wait_until(lambda: odom[-1].pose.pose.position.x > start + 0.01, 120,
                   'odom to move forward under cmd_vel')
    finally:
        driver.stop()


def test_param_get_and_set(graph):
    cli, _, _ = graph
    node = f'{NS}/gait_planner'
    assert 'Double value is: 95.0' in cli.run('param', 'get', node, 'max_speed_deg_s').stdout
    assert 'Set parameter successful' in cli.run('param', 'set', node, 'max_speed_deg_s', '60.0').stdout
    assert 'Double value is: 60.0' in cli.run('param', 'get', node, 'max_speed_deg_s').stdout
    # A refused value keeps the old one, and says why.
    driver = f'{NS}/servo_driver'
    refused = cli.run('param', 'set', driver, 'poll_rate_hz', '0.0', check=False)
    assert 'Setting parameter failed' in refused.stdout + refused.stderr, refused
    # Out of the range its descriptor declares (5-100 rounds/s), which rclpy itself enforces.
    assert 'out of range' in refused.stdout + refused.stderr and 'Min: 5.0' in refused.stderr, refused
    assert 'Double value is: 30.0' in cli.run('param', 'get', driver, 'poll_rate_hz').stdout
    cli.run('param', 'set', node, 'max_speed_deg_s', '95.0')


def test_service_call_of_every_service(graph):
    cli, _, _ = graph
    calls = {contract.GAIT_STOP: ('std_srvs/srv/Trigger', '{}'),
             contract.GAIT_STEP: ('std_srvs/srv/Trigger', '{}'),
             contract.GAIT_START: ('std_srvs/srv/Trigger', '{}'),
             contract.SERVO_REBOOT: ('std_srvs/srv/Trigger', '{}'),
             contract.SERVO_ENABLE: ('std_srvs/srv/SetBool', '{data: true}')}
    for name, (srv_type, request) in calls.items():
        out = cli.call(f'{NS}/{name}', srv_type, request)
        assert 'response:' in out and 'success=' in out, (name, out)
    enabled = cli.call(f'{NS}/{contract.SERVO_ENABLE}', 'std_srvs/srv/SetBool', '{data: true}')
    assert 'success=True' in enabled, enabled


def test_lifecycle_deactivate_holds_the_gait_and_activate_resumes(graph, tmp_path):
    cli, launch, probe = graph
    driver = f'{NS}/servo_driver'
    assert cli.run('lifecycle', 'get', driver).stdout.startswith('active [3]')
    odom = _odom_x(probe)
    pub = cli.start('pub', 'topic', 'pub', '-r', '5', f'{NS}/cmd_vel', 'geometry_msgs/msg/Twist',
                    TWIST_FORWARD, workdir=tmp_path)
    try:
        wait_until(lambda: len(odom) > 1, 60, 'odom')
        start = odom[-1].pose.pose.position.x
        wait_until(lambda: odom[-1].pose.pose.position.x > start + 0.005, 120, 'the body to move')
        held_before = _holds(launch)
        assert 'Transitioning successful' in cli.run('lifecycle', 'set', driver, 'deactivate').stdout
        assert cli.run('lifecycle', 'get', driver).stdout.startswith('inactive [2]')
        # No joint_states while inactive: the planner holds (held on lost feedback, or
        # faulted on the move's timeout, whichever comes first; both hold until gait/start).
        wait_until(lambda: _holds(launch) > held_before, 120, 'the planner to hold')
        assert 'Transitioning successful' in cli.run('lifecycle', 'set', driver, 'activate').stdout
        assert cli.run('lifecycle', 'get', driver).stdout.startswith('active [3]')
        cli.call(f'{NS}/{contract.GAIT_START}', 'std_srvs/srv/Trigger', '{}')
        moved_from = odom[-1].pose.pose.position.x
        wait_until(lambda: odom[-1].pose.pose.position.x > moved_from + 0.005, 120,
                   'the body to move again once active')
    finally:
        pub.stop()
