"""End to end on the Dynamixel bus: scripts/run.sh --board dynamixel runs the graph on dxl_sim,
leaves a readable bag and report, and the simulator's truth shows every move in one packet."""

from __future__ import annotations

import csv
import math
import subprocess
from pathlib import Path

import pytest

from bag_contents import EXPECTED_TOPICS, NS, TABLE_1_DEG, decoded, topic_counts_rosbags


@pytest.fixture(scope='module')
def dxl_run(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path, Path]:
    """scripts/run.sh --board dynamixel --cycles 1 (report on), in an isolated ROS graph."""
    from snake_msgs_py.testing import isolated_env
    repo = Path(__file__).resolve().parents[1]
    base = tmp_path_factory.mktemp('dxl_run')
    bag, arrivals = base / 'dxl_cycle', base / 'arrivals.csv'
    proc = subprocess.run(
        ['bash', str(repo / 'scripts' / 'run.sh'), '--board', 'dynamixel', '--cycles', '1',
         '--bag', str(bag), '--arrivals', str(arrivals)],
        env=isolated_env(), capture_output=True, text=True, timeout=300)
    return proc, bag, arrivals


def test_run_completes_with_a_bag_and_a_report(dxl_run):
    proc, bag, _ = dxl_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'Run complete: 1 cycles' in proc.stdout and 'dxl_sim' in proc.stdout
    counts = topic_counts_rosbags(bag)
    for topic, msgtype in EXPECTED_TOPICS.items():
        assert counts.get(topic, ('', 0))[1] > 0, f'{topic} missing or empty: {sorted(counts)}'
    assert 'Report: ' in proc.stdout
    report = Path(proc.stdout.split('Report: ')[1].split()[0])
    assert 'cycles complete | 1' in report.read_text()


def test_joint_states_carry_position_velocity_and_effort(dxl_run):
    _proc, bag, _ = dxl_run
    states = decoded(bag, f'{NS}/joint_states')
    assert all(len(m.velocity) == 4 and len(m.effort) == 4 for m in states)
    assert any(abs(v) > 0.1 for m in states for v in m.velocity), 'no joint ever moved'
    last = [math.degrees(p) for p in states[-1].position]
    assert last == pytest.approx(TABLE_1_DEG[-1], abs=2.0)


def test_every_move_starts_in_one_sync_write_and_arrives_together(dxl_run):
    _proc, _bag, arrivals = dxl_run
    with open(arrivals, newline='') as f:
        rows = [r for r in csv.DictReader(f) if r['goal_position'] != r['start_position']]
    by_command: dict[str, list[dict]] = {}
    for r in rows:
        by_command.setdefault(r['command_time_ns'], []).append(r)
    # Every move of a cycle is one Sync Write (one command time for all its servos), with one
    # time-based profile velocity, whether or not the next row came before it arrived.
    moves = [m for m in by_command.values() if len(m) >= 2]
    assert len(moves) >= 5, f'{len(moves)} multi-joint moves in {arrivals}'
    for m in moves:
        assert {r['time_based'] for r in m} == {'1'}
        assert len({r['profile_velocity'] for r in m}) == 1
    # Those whose servos all arrived (on a busy machine the next row can come a little early
    # and redirect a servo: that move has no arrival to compare) arrived together.
    arrived = [m for m in moves if all(r['superseded'] == '0' for r in m)]
    assert arrived, f'no multi-joint move arrived in {arrivals}'
    for m in arrived:
        spread_ns = max(int(r['arrival_time_ns']) for r in m) - min(int(r['arrival_time_ns']) for r in m)
        assert spread_ns <= 1_000_000, m
