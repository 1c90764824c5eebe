"""snake_bag on a synthetic run with known numbers: info, export, plot, report, bad bags."""

from __future__ import annotations

import csv
import io
import json
import math
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray
from rclpy.serialization import serialize_message
from std_msgs.msg import UInt8MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from snake_msgs_py import contract, messages
from snake_msgs_py.bag import BagReader, BagWriter
from snake_msgs_py.errors import BagError
from snake_msgs_py.review import analysis, cli

NS = '/snake_x'
T0 = 1_765_000_000_000_000_000
ROWS_DEG = [[30, 0, -30, 0], [0, 30, 0, -30], [-30, 0, 30, 0], [0, -30, 0, 30]]
CYCLES = 3
ROW_PERIOD_S = 0.5
ARRIVAL_S = [0.20, 0.21, 0.22, 0.23]  # per joint, after each new target: spread 30 ms
STATE_PERIOD_S = 0.005
POSE_PERIOD_S = 0.02
SPEED_M_S = 0.05
AMPLITUDE_M = 0.03
LINKS = 5
END_S = CYCLES * len(ROWS_DEG) * ROW_PERIOD_S


def _stamp(t: float) -> Time:
    ns = T0 + round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _link_xy(t: float, link: int) -> tuple[float, float]:
    phase = 2 * math.pi * t / (len(ROWS_DEG) * ROW_PERIOD_S) - 0.5 * link
    return SPEED_M_S * t - 0.1 * link, AMPLITUDE_M * math.sin(phase)


def write_run(bag: Path) -> None:
    """A run: CYCLES passes through ROWS_DEG, servo-like states, a body travelling along x."""
    rows = [[math.radians(v) for v in row] for row in ROWS_DEG]
    targets = [(k * ROW_PERIOD_S, rows[k % len(rows)]) for k in range(CYCLES * len(rows))]
    with BagWriter(bag, chunk_size=8192) as writer:
        ch = {name: writer.add_topic(f'{NS}/{name}' if not name.startswith('/') else name,
                                     type_name)
              for name, type_name in contract.TOPIC_TYPES.items()}
        events = []
        for t, row in targets:
            events.append((t, 'joint_targets', messages.joint_state(
                _stamp(t), contract.JOINT_NAMES, row, [0.5] * 4)))
            events.append((t + 0.001, 'servo_commands', UInt8MultiArray(data=bytes([0x80, 1]))))
        state = list(rows[-1])
        for n in range(int(round(END_S / STATE_PERIOD_S)) + 1):
            t = n * STATE_PERIOD_S
            k = min(int(t / ROW_PERIOD_S + 1e-9), len(targets) - 1)
            start, row = targets[k]
            previous = targets[k - 1][1] if k > 0 else rows[-1]
            state = [row[j] if t - start >= ARRIVAL_S[j] - 1e-9 else previous[j]
                     for j in range(4)]
            events.append((t, 'joint_states', messages.joint_state(
                _stamp(t), contract.JOINT_NAMES, state)))
        for n in range(int(round(END_S / POSE_PERIOD_S)) + 1):
            t = n * POSE_PERIOD_S
            msg = PoseArray()
            msg.header.stamp, msg.header.frame_id = _stamp(t), contract.ODOM_FRAME
            for link in range(LINKS):
                pose = Pose()
                pose.position.x, pose.position.y = _link_xy(t, link)
                msg.poses.append(pose)
            events.append((t + 0.0001, 'body_poses', msg))
        for t in (0.5, 1.5):
            events.append((t, 'markers', MarkerArray(markers=[Marker(ns='envelope', id=1)])))
            events.append((t, contract.DIAGNOSTICS, DiagnosticArray(status=[DiagnosticStatus(
                name='gait', message='ok', values=[KeyValue(key='rows', value='4')])])))
        events.sort(key=lambda e: e[0])
        for t, name, msg in events:
            writer.write(ch[name], serialize_message(msg), T0 + round(t * 1e9))


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp('review') / 'run'
    write_run(bag)
    return bag


def test_numbers_of_the_synthetic_run(run_bag: Path) -> None:
    s = analysis.summarise(BagReader(run_bag))
    assert s.joint_names == list(contract.JOINT_NAMES)
    assert len(s.moves) == CYCLES * len(ROWS_DEG)
    assert (s.cycles, s.complete_cycles, s.rows_per_cycle) == (CYCLES, CYCLES - 1, 4)
    assert s.cycle_times_s == pytest.approx([len(ROWS_DEG) * ROW_PERIOD_S] * (CYCLES - 1))
    assert s.missed_moves == 0
    assert s.spreads_s == pytest.approx([ARRIVAL_S[-1] - ARRIVAL_S[0]] * len(s.moves), abs=1e-6)
    cycle_m = SPEED_M_S * len(ROWS_DEG) * ROW_PERIOD_S
    assert s.displacement_per_cycle_m == pytest.approx([cycle_m] * (CYCLES - 1), rel=1e-3)
    assert s.total_displacement_m == pytest.approx(SPEED_M_S * END_S, rel=1e-3)
    assert s.envelope.width_m == pytest.approx(2 * AMPLITUDE_M, rel=0.02)
    assert s.envelope.direction == pytest.approx([1.0, 0.0], abs=1e-6)


def test_info_shows_rates(run_bag: Path, capsys: pytest.CaptureFixture) -> None:
    assert cli.main(['info', str(run_bag)]) == 0
    out = capsys.readouterr().out
    line = [x for x in out.splitlines() if f'{NS}/joint_states' in x][0]
    assert 'sensor_msgs/msg/JointState' in line and f'{int(END_S / STATE_PERIOD_S) + 1}' in line
    assert float(line.split()[-2]) == pytest.approx(1 / STATE_PERIOD_S, rel=0.01)
    assert cli.main(['info', '--json', str(run_bag)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info['topics'][f'{NS}/joint_targets']['messages'] == CYCLES * len(ROWS_DEG)
    assert info['duration_s'] == pytest.approx(END_S, abs=1e-3)  # last pose at +0.1 ms


def test_export_writes_one_csv_per_topic(run_bag: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'csv'
    assert cli.main(['export', str(run_bag), '--out', str(out)]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert files == sorted(['snake_x_joint_targets.csv', 'snake_x_joint_states.csv',
                            'snake_x_servo_commands.csv', 'snake_x_body_poses.csv',
                            'snake_x_markers.csv', 'diagnostics.csv'])
    with open(out / 'snake_x_joint_states.csv') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == int(END_S / STATE_PERIOD_S) + 1
    assert float(rows[0]['position_joint_1']) == pytest.approx(math.radians(ROWS_DEG[-1][0]))
    with open(out / 'snake_x_servo_commands.csv') as stream:
        assert list(csv.DictReader(stream))[0]['hex'] == '80 01'
    with open(out / 'diagnostics.csv') as stream:
        assert list(csv.DictReader(stream))[0]['values'] == 'rows=4'
    assert str(out / 'diagnostics.csv') in capsys.readouterr().out


def test_plot_makes_the_four_figures(run_bag: Path, tmp_path: Path,
                                      capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'plots'
    assert cli.main(['plot', str(run_bag), '--out', str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == ['arrival_spread.png', 'body_path.png',
                                                     'cycles.png', 'joints.png']
    for p in printed:
        data = Path(p).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000


@pytest.mark.parametrize('fmt', ['md', 'html'])
def test_report_page_and_numbers(run_bag: Path, tmp_path: Path, fmt: str,
                                 capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / f'report_{fmt}'
    assert cli.main(['report', str(run_bag), '--out', str(out), '--format', fmt]) == 0
    page = Path(capsys.readouterr().out.strip())
    assert page == out / f'report.{fmt}' and page.exists()
    text = page.read_text()
    assert re.search(r'cycles complete(?:</td><td>| \| )2\b', text), text
    assert 'joints.png' in text and 'body_path.png' in text
    assert '30.0 ms' in text
    numbers = json.loads((out / 'summary.json').read_text())
    assert numbers['cycles_started'] == CYCLES
    assert numbers['arrival_spread_ms']['max'] == pytest.approx(30.0, abs=1e-3)
    assert numbers['lateral_envelope_m'] == pytest.approx(2 * AMPLITUDE_M, rel=0.02)


def test_report_default_directory_is_beside_the_bag(run_bag: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    bag = tmp_path / 'copy'
    shutil.copytree(run_bag, bag)
    assert cli.main(['report', str(bag)]) == 0
    assert Path(capsys.readouterr().out.strip()) == tmp_path / 'copy_report' / 'report.md'
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']


@pytest.mark.parametrize('command', ['info', 'export', 'plot', 'report'])
@pytest.mark.parametrize('problem', ['missing', 'empty', 'not_mcap'])
def test_bad_bags_give_one_line_and_exit_2(run_bag: Path, tmp_path: Path, command: str,
                                           problem: str, capsys: pytest.CaptureFixture) -> None:
    bag = tmp_path / 'bad'
    if problem != 'missing':
        bag.mkdir()
        (bag / 'bad_0.mcap').write_bytes(b'\x89MC' if problem == 'empty'
                                         else b'PK\x03\x04 this is a zip file, not MCAP')
    assert cli.main([command, str(bag), '--out', str(tmp_path / 'o')]
                    if command != 'info' else [command, str(bag)]) == cli.EXIT_BAG_ERROR
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    expected = {'missing': 'does not exist', 'empty': 'nothing to read or recover',
                'not_mcap': 'not an MCAP file'}[problem]
    assert expected in err[0] and str(bag) in err[0]


def _cut_mid_chunk(source: Path, target: Path, chunk: int) -> int:
    """Copy a finished bag's file cut in the middle of its chunk ``chunk``; messages before it."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    data = (source / f'{source.name}_0.mcap').read_bytes()
    with open(source / f'{source.name}_0.mcap', 'rb') as stream:
        index = sorted(make_reader(stream).get_summary().chunk_indexes,
                       key=lambda c: c.chunk_start_offset)
    assert len(index) > chunk + 1, 'the bag needs more chunks for this test'
    cut = index[chunk].chunk_start_offset + index[chunk].chunk_length // 2
    target.mkdir()
    (target / f'{target.name}_0.mcap').write_bytes(data[:cut])  # no footer, no metadata.yaml
    chunks = [r for r in StreamReader(io.BytesIO(data), emit_chunks=True).records
              if isinstance(r, Chunk)][:chunk]
    return sum(isinstance(r, Message) for c in chunks for r in breakup_chunk(c))


def test_every_verb_reads_a_bag_cut_mid_chunk_and_names_the_recover_command(
        run_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    killed = tmp_path / 'killed run'  # a space: the printed command must quote it
    expected = _cut_mid_chunk(run_bag, killed, chunk=3)
    assert 0 < expected < BagReader(run_bag).message_count
    command = f"snake_bag recover '{killed}' --out '{tmp_path / 'killed run_recovered'}'"
    assert cli.main(['info', str(killed)]) == 0
    captured = capsys.readouterr()
    assert 'TRUNCATED' in captured.out and f'messages:  {expected}\n' in captured.out
    assert f'recover:   {command}' in captured.out
    assert command in captured.err and f'read {expected} messages' in captured.err
    for verb in ('export', 'plot', 'report'):
        assert cli.main([verb, str(killed), '--out', str(tmp_path / verb)]) == 0, verb
        assert command in capsys.readouterr().err, verb
    assert cli.main(['info', '--json', str(killed)]) == 0
    assert json.loads(capsys.readouterr().out)['recover_command'] == command
    # The printed command, run as printed, makes a finished bag with every readable message.
    argv = shlex.split(command)
    assert argv[0] == 'snake_bag' and cli.main(argv[1:]) == 0
    fixed = BagReader(tmp_path / 'killed run_recovered')
    assert fixed.finished and fixed.message_count == expected
    original = list(BagReader(run_bag).messages())[:expected]
    assert [(m.topic, m.log_time_ns, m.data) for m in fixed.messages()] == [
        (m.topic, m.log_time_ns, m.data) for m in original]
    # The library's refusal names the same command, now to a new folder: the first copy exists.
    again = command.replace("killed run_recovered'", "killed run_recovered_2'")
    with pytest.raises(BagError, match=re.escape(again)):
        BagReader(killed)


def test_recover_a_killed_bag(run_bag: Path, tmp_path: Path,
                              capsys: pytest.CaptureFixture) -> None:
    from rosbags.highlevel import AnyReader

    killed = tmp_path / 'killed'
    killed.mkdir()
    data = (run_bag / 'run_0.mcap').read_bytes()
    (killed / 'killed_0.mcap').write_bytes(data[:len(data) // 2])  # no summary, no yaml
    partial = BagReader(killed, allow_truncated=True)
    assert 0 < partial.message_count < BagReader(run_bag).message_count
    assert cli.main(['recover', str(killed)]) == 0
    assert str(tmp_path / 'killed_recovered') in capsys.readouterr().out
    fixed = BagReader(tmp_path / 'killed_recovered')
    assert fixed.finished and fixed.message_count == partial.message_count
    with AnyReader([tmp_path / 'killed_recovered']) as reader:
        assert sum(c.msgcount for c in reader.connections) == partial.message_count
    original = [m for m in BagReader(run_bag).messages()][:partial.message_count]
    assert [(m.topic, m.log_time_ns, m.data) for m in fixed.messages()] == [
        (m.topic, m.log_time_ns, m.data) for m in original]
    assert cli.main(['recover', str(killed)]) == cli.EXIT_BAG_ERROR  # never overwrites
