"""The graph's processes: started with logs, stopped in a fixed order, deaths noticed."""

from __future__ import annotations

import sys

import pytest

from snake_bringup.errors import StartError
from snake_bringup.graph import STOP_ORDER, Graph, ros_args


def test_ros_args_put_the_node_in_the_namespace():
    assert ros_args('/snake', ['a:=1']) == ['--ros-args', '-r', '__ns:=/snake', '-p', 'a:=1']


def test_stop_order_is_planner_first_recorder_last(tmp_path):
    g = Graph({}, '/t', tmp_path)
    started = ['recorder', 'board_sim', 'servo_driver', 'kinematics', 'gait_planner', 'drive_demo']
    for key in started:   # stand-ins that wait until stopped
        g.spawn(key, [sys.executable, '-c', 'import time; time.sleep(60)'])
    try:
        assert g.stop_order() == ['drive_demo', 'gait_planner', 'kinematics', 'servo_driver',
                                  'board_sim', 'recorder']
        assert set(STOP_ORDER) >= set(started)
    finally:
        codes = g.stop_all()
    assert set(codes) == set(started)


def test_a_process_that_ends_by_itself_is_reported_unless_expected(tmp_path):
    g = Graph({}, '/t', tmp_path)
    proc = g.spawn('servo_driver', [sys.executable, '-c', 'import sys; print("bye"); sys.exit(3)'])
    proc.proc.wait(30)
    assert g.died() == ('servo_driver', 3)
    assert proc.tail(1) == ['bye']
    g.expect_exit('servo_driver')
    assert g.died() is None
    g.stop_all()


def test_a_simulator_that_dies_at_start_is_named(tmp_path):
    g = Graph({}, '/t', tmp_path, prefix=[sys.executable, '-c', 'import sys; sys.exit(4)'])
    with pytest.raises(StartError, match='board_sim exited with code 4'):
        g.start_simulator('sc16a')
    g.stop_all()
