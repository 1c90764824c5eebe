"""End to end in the simulated graph: board_sim + servo_driver feed joint_states, closed loop.

Needs the servo driver package (snake_servo_driver.board_sim and .node); skipped where that
package is not present (e.g. on the gait branch alone).
"""

import importlib.util
import math
import sys

import pytest
from sensor_msgs.msg import JointState

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import NodeProcess, wait_until

from snake_gait.tables import KHAN_TABLE_1_DEG

import gait_graph  # src/snake_gait/test on pytest's pythonpath
from gait_graph import graph  # noqa: F401 (the fixture)



def _have(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


pytestmark = pytest.mark.skipif(
    not (_have('snake_servo_driver.board_sim') and _have('snake_servo_driver.node')),
    reason='snake_servo_driver (board_sim, servo_driver) is not available')


def _python(module: str) -> list[str]:
    return [sys.executable, '-c', f'import sys; from {module} import main; sys.exit(main())']



def test_one_closed_loop_cycle_on_board_sim_and_servo_driver(graph):
    got = []
    targets = graph.node.create_subscription(
        JointState, contract.JOINT_TARGETS, lambda m: got.append(m),
        qos.for_topic(contract.JOINT_TARGETS))
    states = []
    graph.node.create_subscription(JointState, contract.JOINT_STATES,
                                   lambda m: states.append(m), qos.for_topic(contract.JOINT_STATES))
    board = NodeProcess(_python('snake_servo_driver.board_sim'), graph.env, name='board_sim')
    driver = planner = None
    try:
        port = wait_until(lambda: board.stdout().split('\n')[0].strip()
                          if '\n' in board.stdout() else None, 30.0, 'the board_sim pty path')
        driver = NodeProcess(_python('snake_servo_driver.node') + ['--ros-args', '-p', f'port:={port}'],
                             graph.env, name='servo_driver')
        planner = NodeProcess(
            [gait_graph.executable('gait_planner'), '--ros-args', '-p', 'cycles:=1',
             '-p', 'exit_when_done:=true', '-p', 'timeout_factor:=20.0',
             '-p', 'min_timeout_s:=10.0', '-p', 'autostart:=false'],
            graph.env, name='gait_planner')
        # The driver alone may satisfy the planner's wait for a subscriber: start the gait
        # only once this probe hears the planner too, so no row goes by unseen.
        wait_until(lambda: targets.get_publisher_count() > 0, 60.0, 'the planner publisher')
        reply = gait_graph.call_trigger(graph, contract.GAIT_START)
        assert reply.success, reply.message
        wait_until(lambda: not planner.alive(), 120.0, 'one closed-loop cycle on board_sim')
        code = planner.stop()
        log = planner.stderr()
        assert code == 0, log
        assert 'gait done: 1 cycles, 7 rows' in log and 'Traceback' not in log
    finally:
        for proc in (planner, driver, board):
            if proc is not None:
                proc.stop()
    with graph.lock:
        rows = [tuple(round(math.degrees(p), 6) for p in m.position) for m in got]
        measured = list(states)
    assert rows == [tuple(map(float, r)) for r in KHAN_TABLE_1_DEG]
    # The servos really got to the closing row: a measured pose within the tolerance (2°).
    final = KHAN_TABLE_1_DEG[-1]
    assert any(all(abs(math.degrees(p) - f) <= 2.0 for p, f in zip(m.position, final))
               for m in measured[-20:])
