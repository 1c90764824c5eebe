"""Nodes on two hosts: two network namespaces joined by a veth pair, DDS discovery between them.

Host A runs gait_planner, kinematics and the recorder; host B runs servo_driver and board_sim.
The bag recorded on host A must hold what a one-host run records. Needs root and iproute2;
elsewhere the test is skipped with the reason.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess

import pytest

from bag_contents import EXPECTED_TOPICS, TABLE_1_DEG, decoded, topic_counts_rosbags
from graph import Graph
from snake_msgs_py.testing import isolated_env, wait_until


def ip(*args: str) -> None:
    """Run one `ip` command; fail with its message."""
    proc = subprocess.run(['ip', *args], capture_output=True, text=True)
    assert proc.returncode == 0, f'ip {" ".join(args)}: {proc.stderr.strip()}'


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be made here, or None."""
    if shutil.which('ip') is None:
        return 'iproute2 (`ip`) is not installed'
    if os.geteuid() != 0:
        return 'network namespaces need root'
    probe = f'snkprobe{os.getpid()}'
    made = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f'cannot create a network namespace: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', probe], capture_output=True)
    return None


@pytest.fixture
def two_hosts():
    """Namespaces (host_a, host_b) on a 10.211.x veth link of their own; removed afterwards."""
    reason = netns_unavailable()
    if reason:
        print(f'SKIPPED multi-host test: {reason}')
        pytest.skip(reason)
    tag = os.getpid() % 10000
    a, b = f'snka{tag}', f'snkb{tag}'
    va, vb = f'snkva{tag}', f'snkvb{tag}'
    ip('netns', 'add', a)
    ip('netns', 'add', b)
    try:
        ip('link', 'add', va, 'type', 'veth', 'peer', 'name', vb)
        ip('link', 'set', va, 'netns', a)
        ip('link', 'set', vb, 'netns', b)
        ip('-n', a, 'addr', 'add', '10.211.0.1/24', 'dev', va)
        ip('-n', b, 'addr', 'add', '10.211.0.2/24', 'dev', vb)
        for ns, dev in ((a, va), (b, vb)):
            ip('-n', ns, 'link', 'set', 'lo', 'up')
            ip('-n', ns, 'link', 'set', dev, 'up')
        yield a, b
    finally:
        subprocess.run(['ip', 'netns', 'del', a], capture_output=True)
        subprocess.run(['ip', 'netns', 'del', b], capture_output=True)


def test_graph_split_over_two_hosts_records_the_same_bag(two_hosts, tmp_path):
    host_a, host_b = two_hosts
    env = isolated_env()
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'  # discovery must cross the veth link
    on_a, on_b = ['ip', 'netns', 'exec', host_a], ['ip', 'netns', 'exec', host_b]
    bag = tmp_path / 'two_hosts'
    with Graph(env, '/snake', tmp_path / 'logs') as graph:
        graph.start('recorder', f'output:={bag}', prefix=on_a)
        port = graph.start_board_sim(prefix=on_b)
        graph.start('servo_driver', f'port:={port}', prefix=on_b)
        graph.start('kinematics', prefix=on_a)
        # Discovery across the link takes longer than on one host: the first row waits for
        # both joint_targets subscribers (servo_driver on B, recorder on A), as run.sh does.
        planner = graph.start('gait_planner', 'cycles:=1', 'exit_when_done:=true',
                              'min_subscribers:=2', prefix=on_a)
        wait_until(lambda: not planner.alive(), 180, 'the gait to finish across hosts')
        assert planner.stop() == 0, graph.logs()
        codes = graph.stop_all()
        assert codes['recorder'] == 0, graph.logs()

    counts = topic_counts_rosbags(bag)
    for topic, msgtype in EXPECTED_TOPICS.items():
        assert counts.get(topic, ('', 0))[1] > 0, f'{topic} not recorded across hosts: {counts}'
        assert counts[topic][0] == msgtype
    rows = [tuple(round(math.degrees(p), 6) for p in m.position)
            for m in decoded(bag, '/snake/joint_targets')]
    assert rows == [tuple(float(v) for v in r) for r in TABLE_1_DEG]
    # Measured states crossed from host B: the servos really followed the gait.
    last = [math.degrees(p) for p in decoded(bag, '/snake/joint_states')[-1].position]
    assert last == pytest.approx(TABLE_1_DEG[-1], abs=2.0)
