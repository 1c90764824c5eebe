"""The robot-side nodes in one process (snake_container, run.sh --one-process): the gait
runs through the simulated board and the process stops cleanly on SIGTERM within 2 s."""

from __future__ import annotations

import signal
import subprocess

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from bag_contents import recorded
from graph import Graph
from snake_msgs_py import contract, qos
from snake_msgs_py.bag import BagReader
from snake_msgs_py.testing import GraphProbe, isolated_env, wait_until

STOP_BOUND_S = 2.0   # the same bound as every per-node process
NODES = ['snake_msgs_py.recorder.node:Recorder', 'snake_servo_driver.node:ServoDriverNode',
         'snake_kinematics.node:KinematicsNode', 'snake_gait.node:GaitPlannerNode']
ROWS = 3


@pytest.mark.parametrize('executor', ['python', 'events'])
def test_one_process_graph_runs_the_gait_and_stops_on_sigterm(executor, tmp_path):
    env = isolated_env()
    bag = tmp_path / 'bag'
    with GraphProbe(env) as probe, Graph(env, '/one', tmp_path) as graph:
        port = graph.start_board_sim()
        reports = probe.collect(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
        states = probe.collect(JointState, f'/one/{contract.JOINT_STATES}', qos.STATES)
        proc = graph.start('snake_container', f'output:={bag}', f'port:={port}',
                           'cycles:=0', 'min_subscribers:=2', f'executor:={executor}',
                           extra_args=NODES)
        # SIGTERM once the recorder itself reports ROWS rows recorded (it subscribes after DDS
        # discovery, and a row it has not taken yet at SIGTERM is not its to keep).
        topic = f'/one/{contract.JOINT_TARGETS}'
        wait_until(lambda: recorded(reports, topic, '/one') >= ROWS and states or not proc.alive(), 90,
                   f'the recorder to report {ROWS} gait rows, and joint_states from the one process')
        assert proc.alive(), proc.stderr()
        # The graph's node list comes from discovery, which can lag the topics on a busy
        # machine: wait for the four names rather than read the list once.
        expected = {'/one/recorder', '/one/servo_driver', '/one/kinematics', '/one/gait_planner'}
        wait_until(lambda: expected <= probe.node_names(), 30,
                   f'the probe to discover {sorted(expected)}')
        rows = recorded(reports, topic, '/one')
        proc.proc.send_signal(signal.SIGTERM)
        try:
            code = proc.proc.wait(STOP_BOUND_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f'snake_container still running {STOP_BOUND_S} s after SIGTERM')
        assert code == 0, proc.stderr()
        assert 'Traceback' not in proc.stdout() + proc.stderr()
    # Every node was destroyed, so the recorder finished its bag: every row it had recorded is in it.
    assert BagReader(bag).topics[topic].message_count >= rows >= ROWS


def test_nodes_that_disagree_on_the_executor_are_bad_configuration(tmp_path):
    env = isolated_env()
    with Graph(env, '/one', tmp_path) as graph:
        # kinematics told python, the gait planner left at events: no common executor.
        params = tmp_path / 'params.yaml'
        params.write_text('/**/kinematics:\n  ros__parameters:\n    executor: python\n')
        proc = graph.start('snake_container', extra_args=[NODES[2], NODES[3]],
                           ros_extra=['--params-file', str(params)])
        wait_until(lambda: not proc.alive(), 60, 'snake_container to exit')
        assert proc.stop() == 2
        assert 'bad configuration: parameter executor differs' in proc.stderr()
