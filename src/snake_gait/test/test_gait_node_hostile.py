"""gait_planner fed hostile joint_states, servo_config and cmd_vel: rejected, reported, still driving, exits on SIGTERM."""

import math
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import NodeProcess, wait_until

from snake_gait.tables import KHAN_TABLE_1_DEG

import gait_graph  # src/snake_gait/test on pytest's pythonpath
from gait_graph import graph  # noqa: F401 (the fixture)


NAMES = list(contract.JOINT_NAMES)


def _hostile_states():
    """Messages, and serialised bytes that are not a valid JointState (published raw)."""
    from rclpy.serialization import serialize_message
    valid = serialize_message(JointState(name=NAMES, position=[0.0] * 4))
    no_nul = bytearray(valid)
    no_nul[valid.index(NAMES[0].encode()) + len(NAMES[0])] = ord('X')   # the first name runs on
    return [
        ('bytes cut short', valid[:40]),
        ('a name without its NUL', bytes(no_nul)),
        ('1e5 duplicate names', JointState(name=['joint_1'] * 100_000, position=[0.0] * 100_000)),
        ('1e5 unique names', JointState(name=[f'joint_{i}' for i in range(100_000)],
                                        position=[0.0] * 100_000)),
        ('1e6-element arrays', JointState(name=NAMES, position=[0.0] * 1_000_000,
                                          velocity=[1.0] * 1_000_000)),
        ('a 1 MB name', JointState(name=['x' * 1_000_000] + NAMES[1:], position=[0.0] * 4)),
        ('a NaN position', JointState(name=NAMES, position=[math.nan, 0.0, 0.0, 0.0])),
    ]


# servo_config texts another publisher might send, and what the planner's reason says.
_HOSTILE_SERVO_CONFIGS = [
    ('[' * 60_000, 'nested too deep'),            # within the size cap, past json's recursion
    ('x' * 1_000_000, 'expected at most'),
    ('{"first_command_wire_s": 1e308}', 'expected 0..'),
]


def _latest_status(diags):
    """The planner's newest status values the collector has (None before the first)."""
    for msg in reversed(diags.items()):
        s = gait_graph.gait_status(msg)
        if s is not None:
            return s
    return None


def _twist(x=0.0, z=0.0, frame='') -> TwistStamped:
    msg = TwistStamped()
    msg.header.frame_id = frame
    msg.twist.linear.x = x
    msg.twist.angular.z = z
    return msg


def _hostile_twists():
    return [
        ('a 1 MB frame_id', _twist(0.01, 0.0, 'f' * 1_000_000)),
        ('NaN linear.x', _twist(math.nan)),
        ('inf angular.z', _twist(0.01, math.inf)),
        ('linear.x 1e300', _twist(1e300)),
        ('angular.z -1e9', _twist(0.01, -1e9)),
    ]



def test_hostile_inputs_rejected_while_diagnostics_flow_and_driving_goes_on(graph):
    servo = gait_graph.FakeServo(graph, KHAN_TABLE_1_DEG[0])
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    node = graph.node
    states = node.create_publisher(JointState, contract.JOINT_STATES,
                                   qos.for_topic(contract.JOINT_STATES))
    cmd = node.create_publisher(TwistStamped, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    config = node.create_publisher(String, contract.SERVO_CONFIG, qos.for_topic(contract.SERVO_CONFIG))
    proc = NodeProcess([gait_graph.executable('gait_planner'), '--ros-args',
                        '-p', 'control:=cmd_vel', '-p', 'cmd_vel_stamped:=true',
                        '-p', 'diagnostics_period_s:=0.1'], graph.env, name='gait_planner')

    def status():
        return _latest_status(diags)

    try:
        wait_until(lambda: status() is not None and cmd.get_subscription_count() > 0
                   and states.get_subscription_count() > 0, 60, 'the planner up')
        # The planner takes the newest joint_states, so the fake servo is silent meanwhile: a
        # 16 MB message takes longer to arrive than its 20 ms period, and a busy machine
        # stretches that, so its next report would supersede the hostile one every time.
        # The planner waits for cmd_vel (no move, no feedback timeout), so nothing else changes.
        servo.silent = True
        for what, msg in _hostile_states():
            before = int(status()['rejected_joint_states'])
            n = len(diags.items())
            # Sent again until counted (a copy can still supersede one in flight).
            s = wait_until(lambda: (states.publish(msg), (v := status()) and int(
                v['rejected_joint_states']) > before and v)[1], 60, f'the planner to reject {what}',
                interval_s=0.5)
            assert 0 < len(s['last_error']) <= 300, (what, len(s['last_error']))
            wait_until(lambda: len(diags.items()) > n + 3, 30, f'/diagnostics after {what}')
        servo.silent = False
        for text, why in _HOSTILE_SERVO_CONFIGS:
            config.publish(String(data=text))
            s = wait_until(lambda: (v := status()) and why in v['last_error'] and v, 60,
                           f'the planner to refuse a servo_config ({why})')
            assert s['last_error'].startswith('servo_config not used'), s['last_error']
            assert len(s['last_error']) <= 300, len(s['last_error'])
        for what, msg in _hostile_twists():
            before = int(status()['cmd_vel_rejected'])
            # Best effort: send again until it is counted.
            s = wait_until(lambda: (cmd.publish(msg), (v := status()) and int(
                v['cmd_vel_rejected']) > before and v)[1], 60, f'the planner to reject {what}',
                interval_s=0.1)
            assert 0 < len(s['cmd_vel_last_reject']) <= 300, (what, s['cmd_vel_last_reject'])
            assert s['cmd_vel_state'] == 'waiting' and s['rows_published'] == '0', (what, s)
        assert max(len(line) for line in proc.stderr().splitlines()) <= 400
        # Still in service: a valid command drives the gait.
        n = len(servo.targets)
        wait_until(lambda: (cmd.publish(_twist(0.02)), len(servo.targets) > n + 2)[1], 60,
                   'rows driven by a valid cmd_vel', interval_s=0.05)
        assert status()['cmd_vel_state'] == 'driving'
        # A burst of everything, and SIGTERM in the middle of it: out within 2 s.
        for (_, bad_state), (_, bad_twist) in zip(_hostile_states() * 2, _hostile_twists() * 2):
            states.publish(bad_state)
            cmd.publish(bad_twist)
        code = proc.stop(signal.SIGTERM, timeout_s=2.0)
        assert code == 0, proc.stderr()[-2000:]
        err = proc.stderr()
        assert 'Traceback' not in err, err[err.find('Traceback') - 200:][:3000]
    finally:
        proc.stop()


# A TwistStamped publisher on the Twist topic, in a process of its own (one participant,
# one type per topic name).
_STAMPED_PUBLISHER = '''
import rclpy
from geometry_msgs.msg import TwistStamped
from snake_msgs_py import contract, qos
rclpy.init()
node = rclpy.create_node('stamped_teleop')
pub = node.create_publisher(TwistStamped, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
node.create_timer(0.1, lambda: pub.publish(TwistStamped()))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''


def test_cmd_vel_flood_is_coalesced_and_a_second_publisher_or_a_type_clash_is_a_warning(graph):
    import sys
    import time
    from geometry_msgs.msg import Twist
    from snake_gait.node import CMD_VEL_MIN_PERIOD_S
    gait_graph.FakeServo(graph, KHAN_TABLE_1_DEG[0])
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    node = graph.node
    cmd = node.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    proc = NodeProcess([gait_graph.executable('gait_planner'), '--ros-args',
                        '-p', 'control:=cmd_vel', '-p', 'diagnostics_period_s:=0.1'],
                       graph.env, name='gait_planner')

    def status():
        return _latest_status(diags)

    twist = Twist()
    twist.linear.x = 0.02

    def warned(words):
        """Keep commanding until the planner's WARN names ``words``; its status."""
        return wait_until(lambda: (cmd.publish(twist), (v := status()) and v['_level'] == 1
                                   and words in v['_message'] and v)[1], 60, f'WARN: {words}',
                          interval_s=0.1)

    stamped = None
    try:
        wait_until(lambda: status() is not None and cmd.get_subscription_count() > 0, 60, 'the planner up')
        wait_until(lambda: (cmd.publish(twist), status()['cmd_vel_state'] == 'driving')[1], 60,
                   'driving', interval_s=0.05)
        # A flood: applied at most once per CMD_VEL_MIN_PERIOD_S, whatever the rate.
        before = int(status()['cmd_vel_commands'])
        t0 = time.monotonic()
        for _ in range(5000):
            cmd.publish(twist)
        n = len(diags.items())
        wait_until(lambda: len(diags.items()) > n + 2, 30, '/diagnostics after the flood')
        applied = int(status()['cmd_vel_commands']) - before
        assert 0 < applied <= (time.monotonic() - t0) / CMD_VEL_MIN_PERIOD_S + 2, applied
        # Another node's TwistStamped on the Twist topic: never arrives, named with its type.
        stamped = NodeProcess([sys.executable, '-c', _STAMPED_PUBLISHER], graph.env, name='stamped_teleop')
        message = warned('type clash')['_message']
        assert 'geometry_msgs/msg/TwistStamped' in message and 'geometry_msgs/msg/Twist,' in message
        assert '2 publisher(s)' in message
        stamped.stop()
        # A second Twist publisher: its commands interleave with ours.
        other = node.create_publisher(Twist, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
        warned('2 publishers of geometry_msgs/msg/Twist')
        node.destroy_publisher(other)
        assert 'type clash' in proc.stderr()   # logged too, once
        assert proc.stderr().count('type clash') == 1
    finally:
        if stamped is not None:
            stamped.stop()
        proc.stop()


def test_floods_of_its_inputs_are_taken_once_per_slot_and_the_planner_keeps_driving(graph):
    import time
    from diagnostic_msgs.msg import DiagnosticStatus
    from snake_msgs_py.intake import max_takes_per_slot
    from snake_gait.node import (DIAGNOSTICS_MIN_PERIOD_S, JOINT_STATES_MIN_PERIOD_S,
                                 SERVO_CONFIG_MIN_PERIOD_S)
    servo = gait_graph.FakeServo(graph, KHAN_TABLE_1_DEG[0])
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    node = graph.node
    cmd = node.create_publisher(TwistStamped, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    pubs = {topic: node.create_publisher(kind, topic, qos.for_topic(topic)) for topic, kind in (
        (contract.SERVO_CONFIG, String), (contract.DIAGNOSTICS, DiagnosticArray),
        (contract.JOINT_STATES, JointState))}
    proc = NodeProcess([gait_graph.executable('gait_planner'), '--ros-args',
                        '-p', 'control:=cmd_vel', '-p', 'cmd_vel_stamped:=true',
                        '-p', 'diagnostics_period_s:=0.1'], graph.env, name='gait_planner')

    def status():
        return _latest_status(diags)

    def drives(what):
        n = len(servo.targets)
        wait_until(lambda: (cmd.publish(_twist(0.02)), len(servo.targets) > n + 2)[1], 60,
                   f'rows driven {what}', interval_s=0.05)

    # What another node might send, as fast as it can: (topic, message, the planner's slot
    # period for it, messages a slot hands over).
    floods = [
        (contract.SERVO_CONFIG, String(data='[' * 60_000), SERVO_CONFIG_MIN_PERIOD_S, 1),
        (contract.DIAGNOSTICS, DiagnosticArray(status=[DiagnosticStatus(name='other: node')]),
         DIAGNOSTICS_MIN_PERIOD_S, contract.QOS_DIAGNOSTICS.depth),
        (contract.JOINT_STATES, JointState(name=['a', 'b', 'c', 'd'], position=[0.0] * 4),
         JOINT_STATES_MIN_PERIOD_S, 1),
    ]
    try:
        wait_until(lambda: status() is not None and cmd.get_subscription_count() > 0, 60, 'the planner up')
        drives('before the floods')
        for topic, msg, period_s, keep in floods:
            key = f'{topic.rsplit("/", 1)[-1]}_taken'
            before = int(status()[key])
            t0 = time.monotonic()
            for _ in range(3000):
                pubs[topic].publish(msg)
            # The planner's own report (the collector also gets a /diagnostics flood).
            s = wait_until(lambda: (v := status()) and int(v[key]) > before and v, 60,
                           f'the planner taking the {topic} flood')
            taken = int(s[key]) - before
            # A slot takes a few batches of at most ``keep``: the count is bounded by the
            # time the flood took, not by the 3000 messages.
            slots = (time.monotonic() - t0) / period_s + 2
            assert 0 < taken <= max_takes_per_slot(keep) * slots and taken < 3000, (topic, taken, slots)
            assert proc.alive(), proc.stderr()[-2000:]
        assert 'nested too deep' in proc.stderr()
        assert int(status()['rejected_joint_states']) > 0
        # The valid feedback comes back and the planner drives again (after gait/start if
        # the joint_states flood outlasted the feedback timeout: the planner holds then).
        if wait_until(lambda: status(), 30, 'a status')['state'] == 'held':
            assert gait_graph.call_trigger(graph, contract.GAIT_START).success
        drives('after the floods')
        code = proc.stop(signal.SIGTERM, timeout_s=2.0)
        assert code == 0, proc.stderr()[-2000:]
        assert 'Traceback' not in proc.stderr()
    finally:
        proc.stop()
