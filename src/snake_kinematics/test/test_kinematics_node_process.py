"""The kinematics node as a real process in an isolated graph: joint_states in, body_poses out."""

from __future__ import annotations

import math
import shutil
import sys
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from snake_msgs_py import contract, diagnostics, messages, qos, testing

NS = '/kin_test'
L = 0.1


def kinematics_argv(*params: str) -> list[str]:
    exe = shutil.which('kinematics')
    head = [exe] if exe else [sys.executable, '-m', 'snake_kinematics.node']
    argv = head + ['--ros-args', '-r', f'__ns:={NS}']
    for p in params:
        argv += ['-p', p]
    return argv


@pytest.fixture
def graph(monkeypatch):
    env = testing.isolated_env()
    monkeypatch.setenv('ROS_DOMAIN_ID', env['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('kinematics_test_peer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield env, node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def listen(node, msg_type, topic: str) -> list:
    """Every message of a contract topic in NS, in arrival order (the list fills as the probe spins)."""
    out: list = []
    node.create_subscription(msg_type, f'{NS}/{topic}', out.append, qos.for_topic(topic))
    return out


def states_publisher(node):
    """A publisher of joint_states in NS."""
    return node.create_publisher(JointState, f'{NS}/{contract.JOINT_STATES}',
                                 qos.for_topic(contract.JOINT_STATES))


def feed_until(node, executor, proc, pub, positions, condition, what: str, timeout_s: float = 60.0):
    """Publish joint_states at ``positions`` and spin until ``condition()`` holds (node alive); its value."""
    def step():
        pub.publish(joint_msg(node, positions))
        executor.spin_once(timeout_sec=0.05)
        assert proc.alive(), proc.stderr()
        return condition()
    return testing.wait_until(step, timeout_s, what)


def joint_msg(node, positions, names=contract.JOINT_NAMES) -> JointState:
    return messages.joint_state(node.get_clock().now().to_msg(), names, positions)


def test_body_poses_from_joint_states(graph):
    env, node, executor = graph
    received = listen(node, PoseArray, contract.BODY_POSES)
    pub = states_publisher(node)
    theta = contract.deg_to_rad([-45, 45, -45, 45])
    with testing.NodeProcess(kinematics_argv(f'l:={L}'), env) as proc:
        feed_until(node, executor, proc, pub, theta, lambda: received,
                   'body_poses from the kinematics process')
    msg = received[-1]
    assert msg.header.frame_id == contract.ODOM_FRAME
    assert len(msg.poses) == 5
    first = msg.poses[0]
    assert (first.position.x, first.position.y, first.orientation.w) == (0.0, 0.0, 1.0)
    s = math.sqrt(0.5)
    p2 = msg.poses[1]
    assert p2.position.x == pytest.approx(-L - s * L)
    assert p2.position.y == pytest.approx(s * L)
    # Link 2 heading −45°: quaternion z = sin(−22.5°).
    assert p2.orientation.z == pytest.approx(math.sin(math.radians(-22.5)))
    assert msg.poses[2].position.x == pytest.approx(-2 * L - 2 * s * L)


@pytest.mark.parametrize('kind', ['events', 'python'])
def test_a_remapped_joint_states_topic_is_followed(graph, kind):
    env, node, executor = graph
    received = listen(node, PoseArray, contract.BODY_POSES)
    pub = node.create_publisher(JointState, f'{NS}/measured', qos.for_topic(contract.JOINT_STATES))
    argv = kinematics_argv(f'executor:={kind}') + ['-r', f'{contract.JOINT_STATES}:=measured']
    with testing.NodeProcess(argv, env) as proc:
        feed_until(node, executor, proc, pub, [0.2, 0.0, 0.0, 0.0], lambda: received,
                   'body_poses from the remapped joint_states')
    yaw2 = 2 * math.atan2(received[-1].poses[1].orientation.z, received[-1].poses[1].orientation.w)
    assert yaw2 == pytest.approx(0.2)


@pytest.mark.parametrize('override, named', [
    ('friction_forward:=-1.0', 'parameter friction_forward'),
    ('executor:=threads', "parameter executor is 'threads'"),
])
def test_a_bad_start_parameter_exits_2_naming_it(graph, override, named):
    env, _, _ = graph
    with testing.NodeProcess(kinematics_argv(override), env) as proc:
        code = proc.proc.wait(timeout=60.0)
    assert code == 2, proc.stderr()
    assert named in proc.stderr()
    assert 'Traceback' not in proc.stderr()


def kinematics_values(reports: list[DiagnosticArray]) -> list[dict[str, str]]:
    """The key/value pairs of every kinematics status received, oldest first."""
    return [{kv.key: kv.value for kv in st.values}
            for arr in reports for st in arr.status if st.hardware_id == 'snake_kinematics']


def test_a_burst_is_processed_newest_first_not_message_by_message(graph):
    # The depth-1 subscription and the 20 Hz process limit: a burst far faster than the limit
    # is not processed message by message, and the last message is what the body shows.
    env, node, executor = graph
    reports: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, reports.append, qos.DIAGNOSTICS)
    poses = listen(node, PoseArray, contract.BODY_POSES)
    pub = states_publisher(node)
    burst = 300
    argv = kinematics_argv('process_rate_hz:=20.0', 'diagnostics_period_s:=0.2')
    with testing.NodeProcess(argv, env) as proc:
        def first_counted():
            values = kinematics_values(reports)
            return values and int(values[-1]['received']) > 0
        feed_until(node, executor, proc, pub, [0.0] * 4, first_counted, 'the first joint_states counted')

        def report_after_quiet():
            executor.spin_once(timeout_sec=0.05)
            return kinematics_values(reports)
        # Two reports (≥ 0.2 s) after the last publish: everything sent so far has been taken.
        for _ in range(2):
            reports.clear()
            start = testing.wait_until(report_after_quiet, 10.0, 'a quiet report')[-1]
        reports.clear()
        for k in range(burst):
            pub.publish(joint_msg(node, [0.001 * k, 0.0, 0.0, 0.0]))
        last_sent = 0.001 * (burst - 1)

        def shows_the_last():
            executor.spin_once(timeout_sec=0.05)
            if not poses:
                return False
            q = poses[-1].poses
            yaw = [2 * math.atan2(p.orientation.z, p.orientation.w) for p in q[:2]]
            values = kinematics_values(reports)
            return abs(yaw[1] - yaw[0] - last_sent) < 1e-9 and values and values[-1]
        last = testing.wait_until(shows_the_last, 30.0, 'body_poses of the last joint_states')
    received = int(last['received']) - int(start['received'])
    processed = received - (int(last['superseded']) - int(start['superseded']))
    assert 0 < received <= burst
    # At 20 Hz the node processed a few of them: the rest were superseded in the node or
    # replaced in the one-deep reader.
    assert 0 < processed <= 0.5 * burst


def test_invalid_joint_states_are_reported_and_ignored(graph):
    env, node, executor = graph
    reports: list[DiagnosticArray] = []
    received = listen(node, PoseArray, contract.BODY_POSES)
    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, reports.append,
                             qos.DIAGNOSTICS)
    pub = states_publisher(node)
    bad = [
        joint_msg(node, [0.0, math.nan, 0.0, 0.0]),
        joint_msg(node, [0.0, 0.0, 0.0], names=contract.JOINT_NAMES[:3]),
        joint_msg(node, [0.0, 0.0, 0.0, 2.0]),
    ]

    def rejected_count() -> int:
        best = 0
        for arr in reports:
            for st in arr.status:
                if st.hardware_id == 'snake_kinematics':
                    values = {kv.key: kv.value for kv in st.values}
                    best = max(best, int(values.get('rejected', '0')))
        return best

    with testing.NodeProcess(kinematics_argv(), env) as proc:
        def all_rejected():
            for m in bad:
                pub.publish(m)
            executor.spin_once(timeout_sec=0.05)
            assert proc.alive(), proc.stderr()
            return rejected_count() >= 3
        testing.wait_until(all_rejected, 60.0, 'diagnostics counting rejected joint_states')
        assert not received, 'an invalid joint_states produced body_poses'

        feed_until(node, executor, proc, pub, [0.1, 0.0, 0.0, 0.0], lambda: received,
                   'body_poses after the rejected messages', timeout_s=30.0)
        assert proc.alive()
    assert 'ignoring joint_states' in proc.stderr() + proc.stdout()
    levels = [st.level for arr in reports for st in arr.status if st.hardware_id == 'snake_kinematics']
    assert diagnostics.WARN in levels


def test_world_motion_odom_and_markers(graph):
    env, node, executor = graph
    poses = listen(node, PoseArray, contract.BODY_POSES)
    odoms = listen(node, Odometry, contract.ODOM)
    marker_arrays = listen(node, MarkerArray, contract.MARKERS)
    pub = states_publisher(node)
    row1 = contract.deg_to_rad([-45, 45, -45, 45])
    row2 = contract.deg_to_rad([-3, 19, -30, 38])
    with testing.NodeProcess(kinematics_argv(f'l:={L}'), env) as proc:
        feed_until(node, executor, proc, pub, row1, lambda: poses, 'body_poses for the start row')
        for k in range(1, 22):
            f = k / 21
            pub.publish(joint_msg(node, [a + f * (b - a) for a, b in zip(row1, row2)]))
            executor.spin_once(timeout_sec=0.02)

        def at_row2():
            executor.spin_once(timeout_sec=0.05)
            if not poses:
                return False
            last = poses[-1]
            yaw = [2 * math.atan2(p.orientation.z, p.orientation.w) for p in last.poses]
            at_target = all(abs((yaw[i + 1] - yaw[i]) - row2[i]) < 1e-6 for i in range(4))
            # The markers and odom of that same state (rate-limited outputs are flushed).
            return (at_target and odoms and marker_arrays
                    and marker_arrays[-1].markers[0].header.stamp == last.header.stamp
                    and odoms[-1].header.stamp == last.header.stamp)
        testing.wait_until(at_row2, 60.0, 'body_poses at row 2')
        assert proc.alive()
    last = poses[-1]
    # The body moved in odom: link 1 turned about its gripping tip (≈ 24°, clockwise).
    x1, y1 = last.poses[0].position.x, last.poses[0].position.y
    assert math.hypot(x1, y1) > 0.1 * L
    yaw1 = 2 * math.atan2(last.poses[0].orientation.z, last.poses[0].orientation.w)
    assert math.degrees(yaw1) == pytest.approx(-24.5, abs=3.0)
    odom = odoms[-1]
    assert odom.header.frame_id == contract.ODOM_FRAME
    assert odom.child_frame_id == contract.BASE_FRAME
    same = [p for p in poses if p.header.stamp == odom.header.stamp]
    assert same, 'odom carries the stamp of a body_poses message'
    # base_link is the virtual chassis of that body: the mean of the links, x to the head.
    links = same[-1].poses
    assert odom.pose.pose.position.x == pytest.approx(sum(p.position.x for p in links) / 5)
    assert odom.pose.pose.position.y == pytest.approx(sum(p.position.y for p in links) / 5)
    yaw = 2 * math.atan2(odom.pose.pose.orientation.z, odom.pose.pose.orientation.w)
    head = (links[0].position.x - links[-1].position.x, links[0].position.y - links[-1].position.y)
    assert math.cos(yaw) * head[0] + math.sin(yaw) * head[1] > 0.9 * math.hypot(*head)
    # Real covariances: x, y and yaw grew with the distance moved, z/roll/pitch unobserved.
    cov = list(odom.pose.covariance)
    assert cov[0] > 0.0 and cov[7] > 0.0 and cov[35] > 0.0
    assert min(cov[14], cov[21], cov[28]) >= 1e3
    assert min(odom.twist.covariance[i] for i in (0, 7, 35)) > 0.0
    assert cov[0] > odoms[0].pose.covariance[0]
    ma = marker_arrays[-1]
    by_ns = {m.ns: m for m in ma.markers}
    assert set(by_ns) - {'path'} == {'crosses', 'scale_tips', 'gripping_tips'}
    # The path goes out when it changed (RViz keeps the last one): the newest one sent.
    by_ns['path'] = [m for arr in marker_arrays for m in arr.markers if m.ns == 'path'][-1]
    assert len(by_ns['crosses'].points) == 5 * 4
    grips = by_ns['gripping_tips'].points
    assert len(grips) + len(by_ns['scale_tips'].points) == 6
    assert len(grips) >= 1
    assert len(by_ns['path'].points) >= 2


def test_outputs_keep_their_rate_limits_and_the_last_state_goes_out(graph):
    env, node, executor = graph
    poses = listen(node, PoseArray, contract.BODY_POSES)
    marker_arrays = listen(node, MarkerArray, contract.MARKERS)
    pub = states_publisher(node)
    # Markers at most 4 Hz, body_poses at most 20 Hz, joint_states as fast as we can send.
    argv = kinematics_argv('max_markers_rate_hz:=4.0', 'max_output_rate_hz:=20.0')
    with testing.NodeProcess(argv, env) as proc:
        feed_until(node, executor, proc, pub, [0.0] * 4, lambda: poses and marker_arrays,
                   'the first body_poses and markers')
        poses.clear()
        marker_arrays.clear()
        began = time.monotonic()
        k = 0
        while time.monotonic() - began < 1.5:
            k += 1
            pub.publish(joint_msg(node, [0.2 * math.sin(0.01 * k), 0.0, 0.0, 0.0]))
            executor.spin_once(timeout_sec=0.001)
        last_sent = 0.2 * math.sin(0.01 * k)

        def last_state_out():
            executor.spin_once(timeout_sec=0.05)
            if not (poses and marker_arrays):
                return False
            yaw = [2 * math.atan2(p.orientation.z, p.orientation.w) for p in poses[-1].poses[:2]]
            return (marker_arrays[-1].markers[0].header.stamp == poses[-1].header.stamp
                    and abs(yaw[1] - yaw[0] - last_sent) < 1e-9)
        testing.wait_until(last_state_out, 30.0, 'body_poses and markers of the last joint_states')
        elapsed = time.monotonic() - began
    assert k > 200, 'the stream was not faster than the limits'
    # Upper bounds only (a slow machine sends fewer): the rate gates held (their slots allow
    # one message more than the period over a run, and the flush of the last state).
    assert len(marker_arrays) <= 4.0 * elapsed + 2
    assert len(poses) <= 20.0 * elapsed + 2
    assert len(poses) >= 3


def test_bad_runtime_parameters_are_rejected_with_a_reason(graph):
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    env, node, executor = graph
    client = node.create_client(SetParameters, f'{NS}/kinematics/set_parameters')

    def param(name: str, value: float) -> ParameterMsg:
        return ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                            double_value=value))

    def call(*params: ParameterMsg):
        return testing.call_service(client, SetParameters.Request(parameters=list(params)),
                                    'set_parameters reply', spin=lambda: executor.spin_once(timeout_sec=0.05)).results

    with testing.NodeProcess(kinematics_argv(), env) as proc:
        testing.wait_until(lambda: (executor.spin_once(timeout_sec=0.05), client.service_is_ready())[1],
                           60.0, 'the set_parameters service')
        bad = call(param('friction_forward', -1.0))
        assert not bad[0].successful
        assert bad[0].reason
        zero_l = call(param('l', 0.0))
        assert not zero_l[0].successful
        negative_drift = call(param('odom_variance_per_m', -0.001))
        assert not negative_drift[0].successful
        assert 'odom_variance_per_m' in negative_drift[0].reason
        assert all(r.successful for r in call(param('odom_variance_per_m', 0.01),
                                              param('twist_window_s', 0.0)))
        good = call(param('friction_forward', 0.2), param('l', 0.08))
        assert all(r.successful for r in good)
        assert proc.alive()


def test_odom_twist_is_in_the_body_frame_and_forward_along_the_gait(graph):
    # Table 1 rows 1 → 4 crawl the body forward (towards the head) in the world model: odom
    # must move base_link along its own x and report it as linear.x > 0.
    env, node, executor = graph
    odoms = listen(node, Odometry, contract.ODOM)
    pub = states_publisher(node)
    rows = [contract.deg_to_rad(r) for r in ([-45, 45, -45, 45], [-3, 19, -30, 38],
                                             [35, -25, 13, 3], [45, -45, 45, -45])]
    with testing.NodeProcess(kinematics_argv(f'l:={L}'), env) as proc:
        feed_until(node, executor, proc, pub, rows[0], lambda: odoms, 'odom for the start row')
        start = odoms[-1]
        for a, b in zip(rows[:-1], rows[1:]):
            for k in range(1, 31):
                pub.publish(joint_msg(node, [p + k / 30 * (q - p) for p, q in zip(a, b)]))
                executor.spin_once(timeout_sec=0.01)

        def at_rest():
            # Joint_states held at row 4 until the twist window has seen no motion.
            executor.spin_once(timeout_sec=0.05)
            return (odoms and odoms[-1].header.stamp != start.header.stamp
                    and odoms[-1].twist.twist.linear.x == 0.0)
        feed_until(node, executor, proc, pub, rows[-1], at_rest, 'odom at rest at row 4')
        assert proc.alive()
    run = [o for o in odoms if _stamp_s(o) > _stamp_s(start)]
    yaw0 = _yaw(start)
    end = run[-1].pose.pose.position
    dx, dy = end.x - start.pose.pose.position.x, end.y - start.pose.pose.position.y
    assert math.cos(yaw0) * dx + math.sin(yaw0) * dy > 0.5 * L
    vx = [o.twist.twist.linear.x for o in run if o.twist.twist.linear.x != 0.0]
    assert len(vx) >= 10
    assert sum(vx) / len(vx) > 0.0
    assert sum(v > 0.0 for v in vx) > 0.8 * len(vx)
    # The twist is in base_link: turned by base_link's yaw and integrated, it gives the path
    # odom's pose took (base_link heads about −22° here, so a twist in odom would miss by that).
    ix = iy = 0.0
    for before, after in zip([start] + run, run):
        dt = _stamp_s(after) - _stamp_s(before)
        t, yaw = after.twist.twist, _yaw(after)
        ix += dt * (math.cos(yaw) * t.linear.x - math.sin(yaw) * t.linear.y)
        iy += dt * (math.sin(yaw) * t.linear.x + math.cos(yaw) * t.linear.y)
    assert math.hypot(ix - dx, iy - dy) < 0.15 * math.hypot(dx, dy)
    assert run[-1].pose.covariance[0] > start.pose.covariance[0]


def _stamp_s(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _yaw(odom: Odometry) -> float:
    q = odom.pose.pose.orientation
    return 2 * math.atan2(q.z, q.w)


def _hostile_joint_states(node) -> dict[str, JointState]:
    """The probe's hostile inputs: each far too big to be a joint vector."""
    import array

    stamp = node.get_clock().now().to_msg()
    zeros4 = [0.0] * 4
    big = array.array('d', bytes(8 * 10 ** 6))          # 10⁶ float64 zeros
    out = {
        'duplicate names': messages.joint_state(stamp, ['joint_1'] * 10 ** 5, [0.0] * 10 ** 5),
        'unique names': messages.joint_state(stamp, [f'j{i}' for i in range(10 ** 5)], [0.0] * 10 ** 5),
        '1 MB name': messages.joint_state(stamp, ['n' * 10 ** 6, *contract.JOINT_NAMES[1:]], zeros4),
        '1 MB frame_id': messages.joint_state(stamp, contract.JOINT_NAMES, zeros4, frame_id='f' * 10 ** 6),
    }
    arrays = messages.joint_state(stamp, contract.JOINT_NAMES, [])
    arrays.position = big
    arrays.velocity = big
    out['10⁶-element arrays'] = arrays
    return out


@pytest.mark.parametrize('kind', ['events', 'python'])
def test_hostile_joint_states_are_refused_and_the_node_keeps_flowing(graph, kind):
    import signal
    import subprocess
    import threading

    env, node, executor = graph
    reports: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, reports.append, qos.DIAGNOSTICS)
    odoms = listen(node, Odometry, contract.ODOM)
    pub = states_publisher(node)
    hostile = _hostile_joint_states(node)
    argv = kinematics_argv('diagnostics_period_s:=0.2', f'executor:={kind}')
    with testing.NodeProcess(argv, env) as proc:
        feed_until(node, executor, proc, pub, [0.0] * 4, lambda: odoms, 'odom before the flood')

        def last_values():
            values = kinematics_values(reports)
            return values[-1] if values else {}

        # Each kind on its own: counted as a reject, with a short reason (the node checks
        # the serialised size first thing, before deserialising).
        for what, msg in hostile.items():
            before = int(last_values().get('rejected', '0'))

            def counted():
                pub.publish(msg)
                executor.spin_once(timeout_sec=0.05)
                assert proc.alive(), proc.stderr()
                values = last_values()
                return int(values.get('rejected', '0')) > before and values
            values = testing.wait_until(counted, 30.0, f'the reject of {what} counted')
            assert values['last_error'].startswith('joint_states of '), what
            assert 'bytes; expected at most' in values['last_error'], what
            assert len(values['last_error']) <= contract.MAX_REASON_CHARS, what

        # A burst of all of them: /diagnostics keeps coming and keeps counting.
        reports.clear()
        sent = 0

        def reports_during_burst():
            nonlocal sent
            for msg in hostile.values():
                pub.publish(msg)
                sent += 1
            executor.spin_once(timeout_sec=0.01)
            assert proc.alive(), proc.stderr()
            values = kinematics_values(reports)
            return len(values) >= 5 and int(values[-1]['rejected']) > int(values[0]['rejected'])
        testing.wait_until(reports_during_burst, 60.0, 'five diagnostics reports during the burst')

        # A valid joint_states afterwards is processed as before.
        odoms.clear()
        feed_until(node, executor, proc, pub, [0.1, 0.0, 0.0, 0.0], lambda: odoms,
                   'odom after the flood', timeout_s=30.0)

        # SIGTERM while another burst is on the wire: the node exits 0 within 2 s.
        stop = threading.Event()

        def flood():
            while not stop.is_set():
                for msg in hostile.values():
                    pub.publish(msg)
        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
        try:
            for _ in range(20):
                executor.spin_once(timeout_sec=0.01)
            assert proc.alive(), proc.stderr()
            proc.proc.send_signal(signal.SIGTERM)
            try:
                code = proc.proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired as err:
                raise AssertionError(f'kinematics still running 2 s after SIGTERM: {err}') from err
        finally:
            stop.set()
            flooder.join(timeout=10.0)
    assert code == 0, proc.stderr()
    assert sent > 0


def test_robot_description_and_frames_without_tf2_msgs(graph):
    """Without tf2_msgs (the ROS wheels): the URDF on robot_description, said once that no tf goes out, odom framed by the parameters."""
    from std_msgs.msg import String

    env, node, executor = graph
    descriptions = listen(node, String, contract.ROBOT_DESCRIPTION)
    odom = listen(node, Odometry, contract.ODOM)
    pub = states_publisher(node)
    theta = contract.deg_to_rad([10, -10, 10, -10])
    argv = kinematics_argv(f'l:={L}', 'odom_frame:=world_odom', 'base_frame:=snake_base')
    with testing.NodeProcess(argv, env) as proc:
        # Transient local: the description sent at start reaches this late subscriber.
        feed_until(node, executor, proc, pub, theta, lambda: descriptions and odom,
                   'robot_description and odom from the kinematics process')
        log = proc.stderr()
    from snake_kinematics import body, robot_model
    assert descriptions[-1].data == robot_model.urdf(body.CrossGeometry(L))
    assert (odom[-1].header.frame_id, odom[-1].child_frame_id) == ('world_odom', 'snake_base')
    try:
        import tf2_msgs.msg  # noqa: F401
    except ImportError:
        assert log.count('no tf published') == 1, log
    else:
        assert 'no tf published' not in log, log


def test_a_frame_named_like_a_link_is_bad_configuration(graph):
    env, _, _ = graph
    with testing.NodeProcess(kinematics_argv('base_frame:=link_2'), env) as proc:
        testing.wait_until(lambda: not proc.alive(), 60, 'the kinematics to exit')
        assert proc.stop() == 2
    assert "base_frame = 'link_2'" in proc.stderr(), proc.stderr()
