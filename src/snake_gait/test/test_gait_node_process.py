"""gait_planner as a real process in an isolated graph: rows in Table 1 order, clean exit 0."""

import math

import pytest
from sensor_msgs.msg import JointState

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import NodeProcess, wait_until

from snake_gait.tables import KHAN_TABLE_1_DEG, speed_table_deg_s

import gait_graph  # src/snake_gait/test on pytest's pythonpath
from gait_graph import graph  # noqa: F401 (the fixture)



def test_one_timed_cycle_arrives_in_table_1_order_and_exits_0(graph):
    got = gait_graph.Collector(graph, JointState, contract.JOINT_TARGETS,
                               qos.for_topic(contract.JOINT_TARGETS))
    argv = [gait_graph.executable('gait_planner'), '--ros-args',
            '-p', 'cycles:=1', '-p', 'exit_when_done:=true', '-p', 'stepping:=timed']
    proc = NodeProcess(argv, graph.env)
    code = gait_graph.exit_code(proc, 60.0, 'gait_planner to finish one cycle and exit')
    err = proc.stderr() + proc.stdout()
    assert code == 0, err
    assert 'Traceback' not in err
    assert 'gait done: 1 cycles, 7 rows' in err
    msgs = got.items()
    assert len(msgs) == 7, [list(m.position) for m in msgs]
    for msg, row in zip(msgs, KHAN_TABLE_1_DEG):
        assert list(msg.name) == list(contract.joint_names(4))
        assert [math.degrees(p) for p in msg.position] == pytest.approx(row)
        assert all(v >= 0.0 for v in msg.velocity)
    # Rows 2..7 carry the Table 5 speeds (rad/s).
    for msg, speeds in zip(msgs[1:], speed_table_deg_s(KHAN_TABLE_1_DEG)):
        assert [math.degrees(v) for v in msg.velocity] == pytest.approx(speeds)


def test_six_joint_gait_file_runs_with_six_joint_names(graph, tmp_path):
    rows = [[(-1) ** (i + k) * 30 for i in range(6)] for k in range(2)] + [[0] * 6]
    path = tmp_path / 'six.yaml'
    path.write_text('name: six\nrows:\n' + ''.join(f'  - {r}\n' for r in rows))
    got = gait_graph.Collector(graph, JointState, contract.JOINT_TARGETS,
                               qos.for_topic(contract.JOINT_TARGETS))
    argv = [gait_graph.executable('gait_planner'), '--ros-args', '-p', f'gait:={path}',
            '-p', 'cycles:=1', '-p', 'exit_when_done:=true', '-p', 'stepping:=timed']
    proc = NodeProcess(argv, graph.env)
    code = gait_graph.exit_code(proc, 60.0, 'the six-joint gait to finish')
    log = proc.stderr()
    assert code == 0, log
    assert 'gait done: 1 cycles, 4 rows' in log
    msgs = got.items()
    assert [list(m.name) for m in msgs] == [list(contract.joint_names(6))] * 4
    assert [[round(math.degrees(p)) for p in m.position] for m in msgs] == rows + [rows[0]]


def test_bad_gait_at_start_exits_2_naming_file_row_and_column(graph, tmp_path):
    path = tmp_path / 'bad.csv'
    path.write_text('0,0,0,0\n10,20,30,60\n')
    argv = [gait_graph.executable('gait_planner'), '--ros-args', '-p', f'gait:={path}']
    proc = NodeProcess(argv, graph.env)
    code = gait_graph.exit_code(proc, 60.0, 'gait_planner to refuse the gait')
    assert code == 2
    assert f'{path}: row 2 (line 2), column 4: 60°' in proc.stderr()
    assert 'Traceback' not in proc.stderr()


@pytest.mark.parametrize('param, named', [
    ('stepping:=sideways', "stepping 'sideways'"),
    ('control:=joystick', "control 'joystick'"),
    ('max_speed_deg_s:=0.5', 'max_speed_deg_s out of range'),
])
def test_bad_start_up_parameter_exits_2_naming_it(graph, param, named):
    argv = [gait_graph.executable('gait_planner'), '--ros-args', '-p', param]
    proc = NodeProcess(argv, graph.env)
    code = gait_graph.exit_code(proc, 60.0, 'gait_planner to refuse its parameters')
    err = proc.stderr()
    assert code == 2, err
    assert named in err and 'Traceback' not in err


def test_first_row_waits_for_min_subscribers(graph):
    from diagnostic_msgs.msg import DiagnosticArray
    first = gait_graph.Collector(graph, *_targets_topic())
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    argv = [gait_graph.executable('gait_planner'), '--ros-args', '-p', 'stepping:=timed',
            '-p', 'min_subscribers:=2', '-p', 'diagnostics_period_s:=0.2']
    proc = NodeProcess(argv, graph.env)
    try:
        def waiting():
            for m in diags.items():
                s = gait_graph.gait_status(m)
                if s and s['_message'].startswith('waiting for 2 joint_targets subscriber(s)'):
                    return s
            return None
        wait_until(waiting, 60.0, 'the planner to report it waits for two subscribers')
        assert first.items() == []
        second = gait_graph.Collector(graph, *_targets_topic())
        wait_until(lambda: len(second.items()) >= 2, 60.0, 'rows once a second subscriber exists')
        assert [round(math.degrees(p)) for p in first.items()[0].position] == [-45, 45, -45, 45]
    finally:
        assert proc.stop() == 0, proc.stderr()


def _targets_topic():
    return JointState, contract.JOINT_TARGETS, qos.for_topic(contract.JOINT_TARGETS)
