"""Tests of the shared test support: deadlines, processes, the graph probe."""

import signal
import subprocess
import sys

import pytest

from snake_msgs_py.testing import GraphProbe, NodeProcess, isolated_env, wait_until


def test_wait_until_returns_the_value_and_times_out_with_the_reason():
    calls = []
    assert wait_until(lambda: calls.append(1) or len(calls) >= 3 and 'ready', 5, 'three calls') == 'ready'
    with pytest.raises(TimeoutError, match='the impossible'):
        wait_until(lambda: False, 0.05, 'the impossible')


def test_isolated_env_never_hands_out_a_claimed_domain():
    domains = {int(isolated_env()['ROS_DOMAIN_ID']) for _ in range(20)}
    assert len(domains) == 20
    assert all(1 <= d <= 200 for d in domains)
    # Another process cannot take a domain this one holds.
    taken = sorted(domains)[0]
    code = ('import fcntl,os,sys; fd=os.open(sys.argv[1], os.O_RDWR)\n'
            'try: fcntl.flock(fd, fcntl.LOCK_EX|fcntl.LOCK_NB); print("free")\n'
            'except BlockingIOError: print("held")')
    from snake_msgs_py import testing
    out = subprocess.run([sys.executable, '-c', code, str(testing._DOMAIN_LOCK_DIR / f'{taken}.lock')],
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == 'held'


def test_a_tests_domains_go_back_when_it_ends_and_an_outliving_fixtures_stay():
    from snake_msgs_py import testing

    with testing.fixture_setup(outlives_test=True):     # as a module fixture's set-up
        kept = int(isolated_env()['ROS_DOMAIN_ID'])
    own = int(isolated_env()['ROS_DOMAIN_ID'])
    assert {kept, own} <= set(testing._DOMAIN_LOCKS)
    assert testing.release_test_domains() >= 1
    assert own not in testing._DOMAIN_LOCKS and kept in testing._DOMAIN_LOCKS
    # Another process can take the released one now, not the kept one.
    probe = ('import fcntl, os, sys\n'
             'fd = os.open(sys.argv[1], os.O_RDWR)\n'
             'try:\n    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB); print("free")\n'
             'except BlockingIOError:\n    print("held")\n')
    lock = testing._DOMAIN_LOCK_DIR
    states = [subprocess.run([sys.executable, '-c', probe, str(lock / f'{d}.lock')],
                             capture_output=True, text=True, timeout=60).stdout.strip()
              for d in (own, kept)]
    assert states == ['free', 'held']


def test_isolated_env_sets_domain_and_localhost():
    env = isolated_env(42)
    assert env['ROS_DOMAIN_ID'] == '42'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_node_process_captures_output_and_exit_code():
    code = 'import time; print("up", flush=True); time.sleep(30)'
    proc = NodeProcess([sys.executable, '-c', code], isolated_env(), name='sleeper')
    wait_until(lambda: 'up' in proc.stdout(), 10, 'the child to print')
    assert proc.alive()
    assert proc.stop(signal.SIGTERM) == -signal.SIGTERM


def test_graph_probe_sees_a_publisher_in_another_process():
    from std_msgs.msg import String

    from snake_msgs_py import qos
    env = isolated_env()
    code = ('import rclpy,time; from std_msgs.msg import String; rclpy.init(); '
            'n=rclpy.create_node("talker_x"); p=n.create_publisher(String,"chatter",10); '
            't=n.create_timer(0.05, lambda: p.publish(String(data="hi"))); rclpy.spin(n)')
    with GraphProbe(env) as probe, NodeProcess([sys.executable, '-c', code], env, 'talker') as talker:
        got = probe.collect(String, 'chatter', qos.COMMANDS)
        wait_until(lambda: '/talker_x' in probe.node_names(), 30, 'talker_x in the graph')
        wait_until(lambda: got, 30, 'a message from talker_x')
        assert got[0].data == 'hi'
        assert talker.alive()
