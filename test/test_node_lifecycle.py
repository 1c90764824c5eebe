"""Every executable exits 0 on SIGINT and SIGTERM within 2 s, without traceback or children."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest

from graph import Graph
from snake_msgs_py.testing import GraphProbe, isolated_env, wait_until

# The bound for a clean stop; a node that needs longer blocks a robot's shutdown.
STOP_BOUND_S = 2.0


def assert_clean_exit(proc, sig: int) -> None:
    """Signal ``proc``, then check its exit code, bound, output and process group."""
    proc.proc.send_signal(sig)
    try:
        code = proc.proc.wait(STOP_BOUND_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{proc.name} still running {STOP_BOUND_S} s after {signal.Signals(sig).name}')
    assert code == 0, f'{proc.name} exited {code} on {signal.Signals(sig).name}:\n{proc.stderr()}'
    output = proc.stdout() + proc.stderr()
    assert 'Traceback' not in output, output
    with pytest.raises(ProcessLookupError):
        os.killpg(proc.proc.pid, 0)  # nothing left in the node's process group


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('name', ['gait_planner', 'kinematics', 'servo_driver', 'recorder'])
def test_ros_node_stops_cleanly(name, sig, tmp_path):
    env = isolated_env()
    params = {
        'servo_driver': [f'port:={tmp_path}/no-such-port'],
        'recorder': [f'output:={tmp_path}/bag'],
    }.get(name, [])
    with GraphProbe(env) as probe, Graph(env, '/life', tmp_path) as graph:
        proc = graph.start(name, *params)
        wait_until(lambda: f'/life/{name}' in probe.node_names() or not proc.alive(), 60,
                   f'{name} in the graph')
        assert proc.alive(), proc.stderr()
        assert_clean_exit(proc, sig)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_board_sim_stops_cleanly(sig, tmp_path):
    with Graph(isolated_env(), '/life', tmp_path) as graph:
        port = graph.start_board_sim()
        assert os.path.exists(port)
        assert_clean_exit(graph.processes['board_sim'], sig)
