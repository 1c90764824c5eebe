"""The bring-up's options: run.sh's every option, checked before anything starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from snake_bringup.errors import OptionError
from snake_bringup.options import parse


def test_defaults_are_three_table_cycles_on_the_simulated_sc16a(tmp_path):
    o = parse(['--bag-root', str(tmp_path / 'bags'), '--log-root', str(tmp_path / 'log')], now=0)
    assert (o.cycles, o.board, o.baud, o.namespace, o.port) == (3, 'sc16a', 9600, '/snake', '')
    assert o.simulated and o.report and not o.drive and o.processes == 'robot'
    assert o.bag.parent == tmp_path / 'bags' and o.bag.name.startswith('snake_')
    assert o.log_dir.parent == tmp_path / 'log' and o.log_dir.name.startswith('run_')


def test_dynamixel_defaults_to_57600_baud():
    assert parse(['--board', 'dynamixel']).baud == 57600
    assert parse(['--board', 'dynamixel', '--baud', '1000000']).baud == 1000000


def test_drive_without_cycles_runs_until_ctrl_c_and_demo_counts_per_segment():
    assert parse(['--drive']).cycles == 0
    assert parse(['--drive', '--cycles', '2']).cycles == 2
    demo = parse(['--demo', '--cycles', '2'])
    assert demo.drive and demo.demo and demo.cycles == 0 and demo.demo_cycles == 2


def test_the_robot_nodes_share_a_process_unless_separate_and_one_process_adds_the_recorder():
    assert parse([]).processes == 'robot'
    assert parse(['--separate']).processes == 'separate'
    assert parse(['--one-process']).processes == 'one'
    with pytest.raises(OptionError, match='--separate and --one-process contradict'):
        parse(['--separate', '--one-process'])
    # The executor: the one process's default (events) unless given; each node's own when separate.
    assert parse([]).executor == '' and parse(['--executor', 'python']).executor == 'python'


def test_sim_args_are_split_like_a_shell():
    assert parse(['--sim-args', '--mute --seed 3']).sim_args == ('--mute', '--seed', '3')


@pytest.mark.parametrize('argv, words', [
    (['--cycles', '-1'], '--cycles wants a whole number >= 0'),
    (['--cycles', 'x' * 10**5], '--cycles wants a whole number'),
    (['--board', 'arduino'], '--board wants sc16a or dynamixel'),
    (['--baud', 'fast'], '--baud wants a whole number >= 1'),
    (['--executor', 'threads'], '--executor wants python or events'),
    (['--demo', '--cycles', '0'], 'at least 1'),
    (['--ns', '/9bad'], 'not a valid ROS namespace'),
    (['--ns', 'x' * 1000], '1000 characters'),
    (['--sim-args', '"unclosed'], 'cannot be split'),
    (['--sim-args', 'x' * 5000], '5000 characters'),
    (['--port', '/dev/does-not-exist-here'], 'does not exist'),
])
def test_bad_options_are_named_with_what_is_wanted(argv, words):
    with pytest.raises(OptionError, match=words) as info:
        parse(argv)
    assert len(str(info.value)) < 300   # names the value, never echoes a huge one


def test_an_existing_bag_is_never_overwritten(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(OptionError, match='already exists'):
        parse(['--bag', str(tmp_path / 'taken')])


def test_the_simulator_options_are_refused_with_a_real_board(tmp_path):
    port = tmp_path / 'ttyFAKE'
    port.touch()
    with pytest.raises(OptionError, match='real board'):
        parse(['--port', str(port), '--arrivals', str(tmp_path / 'a.csv')])
    with pytest.raises(OptionError, match='real board'):
        parse(['--port', str(port), '--sim-args', '--mute'])


def test_two_runs_in_one_second_get_two_log_folders(tmp_path):
    first = parse(['--log-root', str(tmp_path)], now=0).log_dir
    first.mkdir(parents=True)
    second = parse(['--log-root', str(tmp_path)], now=0).log_dir
    assert second != first and second.parent == Path(tmp_path)


def test_attach_starts_nothing_so_the_graph_start_options_are_refused():
    assert parse(['--attach']).attach
    for extra in (['--demo'], ['--one-process'], ['--separate'], ['--sim-args', '--mute']):
        with pytest.raises(OptionError, match='--attach starts no process'):
            parse(['--attach', *extra])


def test_no_record_is_for_a_graph_started_elsewhere():
    assert not parse(['--attach', '--no-record']).record
    assert parse([]).record
    with pytest.raises(OptionError, match='--no-record goes with --attach'):
        parse(['--no-record'])
