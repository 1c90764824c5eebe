"""End to end: scripts/run.sh runs the real node processes and leaves a readable bag."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest

from bag_contents import EXPECTED_TOPICS, NS, TABLE_1_DEG, decoded, recorded, topic_counts_rosbags

@pytest.fixture(scope='module')
def one_cycle_run(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    """scripts/run.sh --cycles 1 into a fresh bag, in an isolated ROS graph."""
    from snake_msgs_py.testing import isolated_env
    repo = Path(__file__).resolve().parents[1]
    bag = tmp_path_factory.mktemp('run') / 'one_cycle'
    proc = subprocess.run(
        ['bash', str(repo / 'scripts' / 'run.sh'), '--cycles', '1', '--bag', str(bag),
         '--no-report'],
        env=isolated_env(), capture_output=True, text=True, timeout=240)
    return proc, bag


def test_run_completes_and_summarises(one_cycle_run):
    proc, bag = one_cycle_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'Run complete: 1 cycles' in proc.stdout
    assert str(bag) in proc.stdout
    assert (bag / 'metadata.yaml').is_file()
    assert (bag / f'{bag.name}_0.mcap').is_file()


def test_bag_holds_every_topic_of_the_graph(one_cycle_run):
    _proc, bag = one_cycle_run
    counts = topic_counts_rosbags(bag)
    for topic, msgtype in EXPECTED_TOPICS.items():
        assert topic in counts, f'{topic} missing from the bag: {sorted(counts)}'
        assert counts[topic][0] == msgtype
        assert counts[topic][1] > 0, f'{topic} has no messages'


def test_joint_targets_walk_through_table_1_in_order(one_cycle_run):
    _proc, bag = one_cycle_run
    targets = decoded(bag, f'{NS}/joint_targets')
    rows = [tuple(round(math.degrees(p), 6) for p in msg.position) for msg in targets]
    assert [list(m.name) for m in targets] == [['joint_1', 'joint_2', 'joint_3', 'joint_4']] * len(targets)
    assert rows == [tuple(float(v) for v in row) for row in TABLE_1_DEG]
    for msg in targets:
        assert len(msg.velocity) == 4 and all(v >= 0 for v in msg.velocity)


def test_servo_commands_are_sc16a_frames(one_cycle_run):
    _proc, bag = one_cycle_run
    commands = decoded(bag, f'{NS}/servo_commands')
    assert commands
    for msg in commands:
        data = bytes(msg.data)
        assert data, 'empty servo command'
        # Only a frame's first byte has bit 6 set (docs/design.md#sc16a-protocol).
        assert data[0] & 0x40


def test_measured_states_reach_the_last_row(one_cycle_run):
    _proc, bag = one_cycle_run
    states = decoded(bag, f'{NS}/joint_states')
    last = [math.degrees(p) for p in states[-1].position]
    assert last == pytest.approx(TABLE_1_DEG[-1], abs=2.0)


def test_each_measured_state_refreshes_every_joint(one_cycle_run):
    # A message per poll round, not per reply: while the joints move they all change from
    # one joint_states to the next (per-reply messages would move one joint at a time).
    _proc, bag = one_cycle_run
    states = [list(m.position) for m in decoded(bag, f'{NS}/joint_states')]
    changed = [sum(abs(a - b) > 1e-9 for a, b in zip(s0, s1)) for s0, s1 in zip(states, states[1:])]
    moving = [n for n in changed if n > 0]
    assert len(moving) > 20, f'only {len(moving)} joint_states changed during the gait'
    several = sum(n >= 2 for n in moving) / len(moving)
    assert several > 0.5, f'only {several:.0%} of joint_states moved more than one joint'
