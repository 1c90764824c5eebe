"""gait_planner in closed loop against a fake servo echo: steps on feedback, faults and holds, services."""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from snake_msgs_py import contract, qos
from snake_msgs_py.testing import NodeProcess, wait_until

from snake_gait.tables import KHAN_TABLE_1_DEG

import gait_graph  # src/snake_gait/test on pytest's pythonpath
from gait_graph import graph  # noqa: F401 (the fixture)



ERROR = int.from_bytes(DiagnosticStatus.ERROR, 'little')
WARN = int.from_bytes(DiagnosticStatus.WARN, 'little')



def planner(graph, *params):
    argv = [gait_graph.executable('gait_planner'), '--ros-args']
    for p in params:
        argv += ['-p', p]
    return NodeProcess(argv, graph.env)


def rows_deg(msgs):
    return [tuple(round(math.degrees(p), 6) for p in m.position) for m in msgs]


def test_closed_loop_cycle_follows_the_servo_and_exits_0(graph):
    servo = gait_graph.FakeServo(graph, (0.0, 0.0, 0.0, 0.0))
    # closed_loop is the default; generous timeouts: this test is about order, not faults.
    proc = planner(graph, 'cycles:=1', 'exit_when_done:=true', 'timeout_factor:=20.0',
                   'min_timeout_s:=10.0')
    code = gait_graph.exit_code(proc, 90.0, 'gait_planner to finish in closed loop')
    log = proc.stderr() + proc.stdout()
    assert code == 0, log
    assert 'Traceback' not in log and 'closed_loop stepping' in log
    assert 'gait done: 1 cycles, 7 rows' in log
    # Row 1 waits for the first joint_states, so every row goes out exactly once.
    assert rows_deg(servo.targets) == [tuple(float(v) for v in r) for r in KHAN_TABLE_1_DEG]
    # The first move is synchronised from the measured pose (all zeros): 45° at 95 °/s each.
    assert [math.degrees(v) for v in servo.targets[0].velocity] == pytest.approx([95.0] * 4)


def test_without_joint_states_it_waits_with_a_warning_not_a_fault(graph):
    targets = gait_graph.Collector(graph, *_targets())
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    proc = planner(graph, 'min_timeout_s:=0.2', 'timeout_factor:=1.0',
                   'diagnostics_period_s:=0.2')
    try:
        def warned_many():
            states = [gait_graph.gait_status(m) for m in diags.items()]
            waits = [s for s in states if s and s['_message'] == 'no joint_states yet']
            return len(waits) >= 10 and waits
        waits = wait_until(warned_many, 60.0, 'ten "no joint_states yet" reports')
        assert all(s['_level'] == WARN and s['state'] == 'running' for s in waits)
        states = [gait_graph.gait_status(m) for m in diags.items()]
        assert not any(s and s['state'] == 'faulted' for s in states)
        # Closed loop sends no row blind: row 1 waits for a measured pose.
        assert targets.items() == []
    finally:
        assert proc.stop() == 0, proc.stderr()
    assert proc.stderr().count('no joint_states yet') == 1, proc.stderr()


def _targets():
    from sensor_msgs.msg import JointState
    return JointState, contract.JOINT_TARGETS, qos.for_topic(contract.JOINT_TARGETS)


def test_stuck_servo_faults_on_diagnostics_holds_then_start_resumes(graph):
    servo = gait_graph.FakeServo(graph, KHAN_TABLE_1_DEG[0])
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    proc = planner(graph, 'timeout_factor:=2.0', 'min_timeout_s:=1.0')
    try:
        def sent(n):
            return lambda: len(rows_deg(servo.targets)) >= n
        wait_until(sent(3), 60.0, 'rows 1-3 sent')
        with graph.lock:
            servo.frozen = True
            frozen_at = len(servo.targets)

        def faulted():
            for m in reversed(diags.items()):
                s = gait_graph.gait_status(m)
                if s:
                    return s if s['state'] == 'faulted' else None
            return None
        status = wait_until(faulted, 60.0, 'a fault on /diagnostics')
        assert status['_level'] == ERROR and 'not reached' in status['fault']
        assert proc.alive()
        # Held: nothing more is sent while faulted.
        assert len(servo.targets) == frozen_at
        with graph.lock:
            servo.frozen = False
        reply = gait_graph.call_trigger(graph, contract.GAIT_START)
        assert reply.success, reply.message
        wait_until(sent(frozen_at + 2), 60.0, 'the gait to go on after gait/start')
        # gait/stop during a move: a hold target at the measured pose, then nothing more.
        wait_until(lambda: len(servo.targets) >= frozen_at + 3, 60.0, 'a move under way')
        with graph.lock:
            servo.frozen = True
        reply = gait_graph.call_trigger(graph, contract.GAIT_STOP)
        assert reply.success and 'measured pose' in reply.message, reply.message
        with graph.lock:
            hold, pose = servo.targets[-1], list(servo.pose_rad)
            held_at = len(servo.targets)
        # One echo tick (20 ms at up to 95 °/s) may separate the pose the planner last saw.
        assert list(hold.position) == pytest.approx(pose, abs=math.radians(2.5))
        with graph.lock:
            servo.frozen = False
        reply = gait_graph.call_trigger(graph, contract.GAIT_START)
        assert reply.success
        wait_until(lambda: len(servo.targets) >= held_at + 2, 60.0, 'the gait to resume')
    finally:
        assert proc.stop() == 0, proc.stderr()


def test_step_service_and_parameter_validation(graph, tmp_path):
    servo = gait_graph.FakeServo(graph, KHAN_TABLE_1_DEG[0])
    diags = gait_graph.Collector(graph, DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
    proc = planner(graph, 'autostart:=false', 'timeout_factor:=20.0', 'min_timeout_s:=10.0')
    try:
        reply = gait_graph.call_trigger(graph, contract.GAIT_STEP)
        assert reply.success, reply.message
        wait_until(lambda: len(servo.targets) >= 1, 30.0, 'row 1 after gait/step')

        def held(row):
            def check():
                last = [gait_graph.gait_status(m) for m in diags.items()]
                last = [s for s in last if s]
                return last and last[-1]['state'] == 'held' and last[-1]['row'] == str(row)
            return check
        wait_until(held(1), 30.0, 'held at row 1 after one step')
        reply = gait_graph.call_trigger(graph, contract.GAIT_STEP)
        assert reply.success
        wait_until(lambda: rows_deg(servo.targets)[-1] == tuple(map(float, KHAN_TABLE_1_DEG[1])),
                   30.0, 'row 2 after the second gait/step')
        wait_until(held(2), 30.0, 'held at row 2 after the second step')
        results = gait_graph.set_parameters(graph, 'gait_planner', max_speed_deg_s=120.0)
        assert not results[0].successful
        results = gait_graph.set_parameters(graph, 'gait_planner', stepping='blind')
        assert not results[0].successful and 'stepping' in results[0].reason
        results = gait_graph.set_parameters(graph, 'gait_planner', gait='no_such_gait')
        assert not results[0].successful and 'no_such_gait' in results[0].reason
        six = tmp_path / 'six.csv'
        six.write_text('0,0,0,0,0,0\n10,10,10,10,10,10\n')
        results = gait_graph.set_parameters(graph, 'gait_planner', gait=str(six))
        assert not results[0].successful and '6 joints' in results[0].reason
        results = gait_graph.set_parameters(graph, 'gait_planner', max_speed_deg_s=47.5)
        assert results[0].successful
        reply = gait_graph.call_trigger(graph, contract.GAIT_STEP)
        assert reply.success
        wait_until(lambda: len({r for r in rows_deg(servo.targets)}) >= 3, 30.0, 'row 3')
        last = servo.targets[-1]
        assert max(math.degrees(v) for v in last.velocity) == pytest.approx(47.5)
    finally:
        assert proc.stop() == 0, proc.stderr()


def test_switch_to_serpenoid_at_the_cycle_boundary_without_restart(graph):
    servo = gait_graph.FakeServo(graph, KHAN_TABLE_1_DEG[0])
    proc = planner(graph, 'cycles:=3', 'exit_when_done:=true', 'serpenoid_frequency_hz:=0.0',
                   'serpenoid_rows:=6', 'timeout_factor:=20.0', 'min_timeout_s:=10.0')
    try:
        wait_until(lambda: len(servo.targets) >= 3, 60.0, 'the khan gait under way')
        results = gait_graph.set_parameters(graph, 'gait_planner', gait='serpenoid')
        assert results[0].successful, results[0].reason
        bad = gait_graph.set_parameters(graph, 'gait_planner', serpenoid_offset_deg=20.0)
        assert not bad[0].successful and 'joint limit' in bad[0].reason
        wait_until(lambda: not proc.alive(), 90.0, 'three cycles then exit')
    finally:
        code = proc.stop()
    log = proc.stderr()
    assert code == 0, log
    got = rows_deg(servo.targets)
    khan = [tuple(map(float, r)) for r in KHAN_TABLE_1_DEG]
    # The khan cycle runs to its end (row 7), then the serpenoid starts: no mid-cycle switch.
    end = max(i for i, r in enumerate(got) if r == khan[-1] and i >= 6)
    assert got[:end + 1][-6:] == khan[1:]
    from snake_gait.serpenoid import SerpenoidParams, serpenoid_gait
    serp = serpenoid_gait(SerpenoidParams(frequency_hz=0.0, rows_per_cycle=6))
    tail = got[end + 1:]
    expect = [tuple(round(v, 6) for v in serp.pose_of_row(r)) for r in range(1, 8)]
    assert len(tail) == 13
    assert [v for r in tail[:7] for v in r] == pytest.approx([v for r in expect for v in r],
                                                            abs=1e-6)
    assert 'gait done: 3 cycles' in log
