"""End to end in the simulated graph: board_sim + servo_driver feed joint_states, closed loop.

Needs the servo driver package (snake_servo_driver.sim.sc16a_sim and .node); skipped where that
package is not present (e.g. on the gait branch alone).
"""

import importlib.util
import math
import signal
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
    not (_have('snake_servo_driver.sim.sc16a_sim') and _have('snake_servo_driver.node')),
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
    board = NodeProcess(_python('snake_servo_driver.sim.sc16a_sim'), graph.env, name='board_sim')
    driver = planner = None
    try:
        port = wait_until(lambda: board.stdout().split('\n')[0].strip()
                          if '\n' in board.stdout() else None, 30.0, 'the board_sim pty path')
        driver = NodeProcess(_python('snake_servo_driver.node') + ['--ros-args', '-p', f'port:={port}'],
                             graph.env, name='servo_driver')
        planner = NodeProcess(
            [gait_graph.executable('gait_planner'), '--ros-args', '-p', 'cycles:=1',
             '-p', 'exit_when_done:=true', '-p', 'timeout_factor:=20.0',
             '-p', 'min_timeout_s:=10.0', '-p', 'autostart:=false',
             # The driver and this probe: the first row waits until both are matched.
             '-p', 'min_subscribers:=2'],
            graph.env, name='gait_planner')
        # The planner's first row waits until its publisher has matched the driver and this
        # probe (a row published before a volatile subscriber matched never reaches it, and
        # the probe hearing the planner does not mean the planner has matched the probe);
        # the gait starts once this probe hears the planner.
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


def _graph(graph, board_args, driver_params):
    """board_sim, servo_driver and a running closed-loop planner: (board, driver, planner)."""
    board = NodeProcess(_python('snake_servo_driver.sim.sc16a_sim') + list(board_args), graph.env,
                        name='board_sim')
    port = wait_until(lambda: board.stdout().split('\n')[0].strip()
                      if '\n' in board.stdout() else None, 30.0, 'the board_sim pty path')
    driver = NodeProcess(_python('snake_servo_driver.node') + [
        '--ros-args', '-p', f'port:={port}', '-p', 'diagnostics_period_s:=0.2'] + list(driver_params),
        graph.env, name='servo_driver')
    planner = NodeProcess([gait_graph.executable('gait_planner'), '--ros-args',
                           '-p', 'min_timeout_s:=3.0'], graph.env, name='gait_planner')
    return board, driver, planner


def test_a_limit_that_rejects_every_row_is_named_in_the_planners_fault(graph):
    # The driver refuses row 1 (±45°) under a 10° limit: the planner's fault says so, not
    # only which joint is off.
    procs = _graph(graph, [], ['-p', 'joint_limit_deg:=10.0'])
    board, driver, planner = procs
    try:
        wait_until(lambda: 'faulted' in planner.stderr() or 'not reached' in planner.stderr(), 120.0,
                   'the planner to fault')
        line = next(ln for ln in planner.stderr().splitlines() if 'not reached' in ln)
        assert 'servo_driver reports' in line and '(10.00°)' in line, line
        wait_until(lambda: 'in a row rejected' in driver.stderr() or 'target rejected' in driver.stderr(),
                   30.0, 'the driver to log the rejection')
    finally:
        for proc in reversed(procs):
            proc.stop()


def test_a_silent_servo_is_named_by_the_driver_log_and_the_planner(graph):
    # Channel 2 answers until SIGUSR2 (a --fault-after far ahead keeps it answering until then).
    targets = gait_graph.Collector(graph, JointState, contract.JOINT_TARGETS,
                                   qos.for_topic(contract.JOINT_TARGETS))
    procs = _graph(graph, ['--silent', '2', '--fault-after', '100000'], [])
    board, driver, planner = procs
    try:
        wait_until(lambda: 'every joint answered' in driver.stderr(), 60.0, 'the start-up check')
        # Silence the servo once the gait moves on measured feedback (a second row means the
        # planner saw the first arrive): feedback that never came is 'no joint_states yet',
        # not feedback lost.
        wait_until(lambda: len(targets.items()) >= 2, 60.0, 'the gait past its first row')
        board.proc.send_signal(signal.SIGUSR2)   # channel 2 goes silent
        wait_until(lambda: 'joint_2 (channel 2)' in driver.stderr(), 60.0,
                   'the driver to log the silent joint')
        assert driver.stderr().count('joint_2 (channel 2)') == 1   # once per episode
        wait_until(lambda: 'servo_driver reports' in planner.stderr(), 60.0,
                   'the planner to name the driver\'s cause')
        line = next(ln for ln in planner.stderr().splitlines() if 'servo_driver reports' in ln)
        assert 'joint_2 (channel 2)' in line, line
    finally:
        for proc in reversed(procs):
            proc.stop()
