"""The review's arrivals against the simulators' ground truth, on both boards, on a loaded machine.

scripts/run.sh drives one cycle of the Table 1 gait on board_sim (SC16A, 9600 and 115200
baud) or dxl_sim (Dynamixel, 57600 baud and 1 Mbps), started here with ``--arrivals`` (when
each servo truly reached its target) and ``--events`` (when it read each chunk of bytes).
Two CPU-bound processes run beside the graph the whole time. Every move after the start pose
that has a truth must be timed by the review within TOLERANCE_S of it, per moving joint and
for the move's spread, with a stated 1σ of at most MAX_SIGMA_S. A starved driver is not
excused: it writes late, which servo_commands records and the replay follows.

What the bag cannot know is the pseudo-terminal's delivery: the kernel hands written bytes to
the simulator from a worker thread, which CPU-bound processes can hold up by 5-20 ms, and the
simulated board then acts that much later than any real line would let it. A move whose
bytes the simulator read more than DELIVERY_LATE_S after the driver's write is counted
(``late_delivery``) and left out of the comparison, because its truth is not the board's;
at least MIN_CHECKED_MOVES moves must remain.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Iterator

import pytest

from snake_msgs_py.bag import BagReader
from snake_msgs_py.review import analysis, cli, results
from snake_msgs_py import contract
from snake_msgs_py.testing import isolated_env, wait_until
from snake_servo_driver import dxl_packet, dxl_table, protocol
from snake_servo_driver.board_sim import read_arrivals, read_events

REPO = Path(__file__).resolve().parents[1]
TOLERANCE_S = 0.001
MAX_SIGMA_S = 0.002
# Moves 1..6 of the cycle with a truth to compare against (of 6; see the test).
MIN_CHECKED_MOVES = 4
CPU_HOGS = 2
HOG_NICE = 19
DELIVERY_LATE_S = 0.0005
# A move's frames (its burst and follow-ups) are written within this after its first acts.
LINE_LOOKBACK_S = 0.3
CONFIGS = [('sc16a', 9600), ('sc16a', 115200), ('dynamixel', 57600), ('dynamixel', 1000000)]


def _hogs() -> list[subprocess.Popen[bytes]]:
    """CPU-bound processes, the load the figures must hold under: they take every idle cycle
    of both cores. At nice HOG_NICE: at nice 0 they hold up the kernel worker that hands the
    pseudo-terminal's bytes to the simulator (1-27 ms seen), which no real line does."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                             preexec_fn=lambda: os.nice(HOG_NICE)) for _ in range(CPU_HOGS)]


def _start_sim(board: str, baud: int, work: Path, env: dict[str, str]) -> tuple[subprocess.Popen[str], str]:
    """The board's simulator with its arrivals and events files; (process, its device path)."""
    sim = 'board_sim' if board == 'sc16a' else 'dxl_sim'
    argv = [str(Path(sys.executable).parent / sim), '--baud', str(baud),
            '--arrivals', str(work / 'arrivals.csv'), '--events', str(work / 'events.jsonl')]
    if board == 'dynamixel':
        argv += ['--ids', '1,2,3,4']
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()   # its first line, or '' if it died
    assert line.startswith('/'), f'{sim} failed: {line!r} {proc.stderr.read() if proc.stderr else ""}'
    return proc, line


def _run(work: Path, board: str, baud: int) -> tuple[Path, list[dict], list[dict]]:
    env = isolated_env()
    bag = work / f'{board}_{baud}'
    hogs = _hogs()
    sim, port = _start_sim(board, baud, work, env)
    try:
        proc = subprocess.run(
            ['bash', str(REPO / 'scripts' / 'run.sh'), '--board', board, '--baud', str(baud),
             '--cycles', '1', '--bag', str(bag), '--port', port, '--no-report'],
            env=env, capture_output=True, text=True, timeout=300)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
        sim.send_signal(signal.SIGINT)
        sim.communicate(timeout=30)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return bag, read_arrivals(work / 'arrivals.csv'), read_events(work / 'events.jsonl')


@pytest.fixture(scope='module', params=CONFIGS, ids=[f'{b}-{r}' for b, r in CONFIGS])
def loaded_run(request: pytest.FixtureRequest,
               tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, int, Path, list[dict]]]:
    """One cycle of Table 1 through run.sh beside two CPU hogs; the bag and the truth."""
    board, baud = request.param
    bag, rows, events = _run(tmp_path_factory.mktemp('arrivals'), board, baud)
    yield board, baud, bag, rows, events


def _servo_of(bag: Path) -> dict[str, int]:
    """Joint name -> its channel (SC16A) or ID (Dynamixel), from the bag's servo_config."""
    reader = BagReader(bag)
    topic = analysis.topic_for(reader, 'servo_config')
    assert topic, 'the bag has no servo_config'
    texts = [str(msg.data) for _, msg in reader.decoded([topic])]
    assert len(texts) == 1, texts
    config = json.loads(texts[0])
    key = 'channel' if config['board'] == 'sc16a' else 'id'
    return {j['name']: int(j[key]) for j in config['joints']}


def _moves_servos(data: bytes) -> bool:
    """True if written bytes hold a position frame (SC16A) or a move-block Sync Write."""
    if any(isinstance(item, protocol.PositionFrame) for _, item in protocol.commands_in(data)):
        return True
    return any(p.instruction == dxl_packet.INST_SYNC_WRITE and p.params[:2] == bytes(
        (dxl_table.MOVE_BLOCK_ADDRESS & 0xFF, dxl_table.MOVE_BLOCK_ADDRESS >> 8))
        for _, p in dxl_packet.packets_in(data))


def _writes(bag: Path) -> list[tuple[int, int, bytes]]:
    """Every write of the driver: (before ns, after ns, bytes), from servo_commands' labels."""
    reader = BagReader(bag)
    topic = analysis.topic_for(reader, 'servo_commands')
    out = []
    for _, msg in reader.decoded([topic]):
        data, offset = bytes(msg.data), 0
        for dim in msg.layout.dim:
            before, _, after = dim.label[len(contract.WRITE_LABEL_PREFIX):].partition(',')
            out.append((int(before), int(after), data[offset:offset + dim.size]))
            offset += dim.size
    return out


def _delivery_late_ns(writes: list[tuple[int, int, bytes]], events: list[dict],
                      byte_ns: float) -> list[tuple[int, int]]:
    """(write ns, how much later the simulator's line began those bytes than the driver's
    write allowed, ns) per write that moves servos (0 for the others): each line back to back
    at the baud rate, one from the writes, one from the simulator's reads (its events log)."""
    offset = next(e['epoch_offset_ns'] for e in events if e['kind'] == 'clock')
    stream = bytearray()
    read_at: list[int] = []
    for e in events:
        if e['kind'] == 'rx':
            chunk = bytes.fromhex(e['hex'])
            stream += chunk
            read_at += [round(e['t'] * 1e9) + offset] * len(chunk)
    out = []
    pos = 0
    line_free = sim_free = -math.inf
    for before, after, data in writes:
        found = stream.find(data, pos)
        if found < 0:
            continue
        pos = found + len(data)
        expected = max(before, line_free)
        line_free = expected + len(data) * byte_ns
        actual = max(read_at[found], sim_free)
        sim_free = actual + len(data) * byte_ns
        out.append((before, round(actual - expected)) if _moves_servos(data) else (before, 0))
    assert len(out) >= len(writes) * 0.9, f'matched {len(out)} of {len(writes)} writes'
    return out


def _truth(summary: results.RunSummary, rows: list[dict], servo_of: dict[str, int],
           origin_ns: int) -> dict[int, dict[str, float]]:
    """Per move (index): the simulator's arrival of each moving joint (s since the bag's start),
    for the moves where none was superseded before it arrived."""
    column = 'channel' if 'channel' in rows[0] else 'id'
    out = {}
    for k, move in enumerate(summary.moves):
        if not move.moving:
            continue
        start = origin_ns + round(move.t * 1e9)
        end = (origin_ns + round(summary.moves[k + 1].t * 1e9) if k + 1 < len(summary.moves)
               else math.inf)
        arrivals = {}
        for j in move.moving:
            name = summary.joint_names[j]
            done = [r for r in rows if r[column] == servo_of[name]
                    and start <= r['command_time_ns'] < end]
            if not done or done[-1]['superseded']:
                break
            arrivals[name] = (done[-1]['arrival_time_ns'] - origin_ns) / 1e9
        else:
            out[k] = arrivals
    return out


def test_every_timed_move_is_within_1_ms_of_the_simulators_truth(
        loaded_run, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    board, baud, bag, rows, events = loaded_run
    assert rows, 'the simulator wrote no arrivals'
    reader = BagReader(bag)
    summary = analysis.summarise(reader)
    assert summary.board == board, summary.arrival_method
    truth = _truth(summary, rows, _servo_of(bag), reader.start_ns)
    delivery = _delivery_late_ns(_writes(bag), events, 10 / baud * 1e9)
    # Every move after the start pose (whose start the bag cannot see) with a truth is
    # checked. A move has none when one of its joints was superseded before it arrived: in
    # closed loop the planner sends the next row once every joint is within 2°.
    late_delivery = []
    checked = []
    for k in sorted(truth):
        if k == 0:
            continue
        move = summary.moves[k]
        # The writes of the move: from its target on, until its last frame acted.
        first = reader.start_ns + round(move.t * 1e9)
        acted = move.board_t if math.isfinite(move.board_t) else move.t
        last = reader.start_ns + round((acted + LINE_LOOKBACK_S) * 1e9)
        worst = max((late for t, late in delivery if first <= t <= last), default=0)
        if worst > DELIVERY_LATE_S * 1e9:
            late_delivery.append((k, round(worst / 1e6, 2)))
        else:
            checked.append(k)
    print(f'{board} {baud} baud: moves left out for late delivery (move, ms): {late_delivery}',
          file=sys.stderr)
    assert len(checked) >= MIN_CHECKED_MOVES, (board, baud, sorted(truth), late_delivery)
    misses, figures = [], []
    for k in checked:
        move = summary.moves[k]
        got = {summary.joint_names[j]: a for j, a in zip(move.moving, move.arrivals)}
        true = truth[k]
        errors = [abs(got[n].t - true[n]) for n in true]
        sigmas = [got[n].sigma for n in true]
        true_spread = max(true.values()) - min(true.values())
        figures.append((k, round(move.spread_s * 1e3, 3), round(true_spread * 1e3, 3),
                        round(max(errors) * 1e3, 3), round(move.spread_sigma_s * 1e3, 3),
                        move.method))
        if not (max(errors) <= TOLERANCE_S and abs(move.spread_s - true_spread) <= TOLERANCE_S
                and max(sigmas) <= MAX_SIGMA_S and move.spread_sigma_s <= MAX_SIGMA_S):
            misses.append(figures[-1])
    # (move, reported spread ms, true spread ms, worst joint error ms, spread sigma ms, method)
    print(f'{board} {baud} baud: {figures}', file=sys.stderr)
    assert not misses, f'{board} at {baud} baud: {misses} of {figures}'
    assert cli.main(['report', str(bag), '--out', str(tmp_path / 'report')]) == 0
    capsys.readouterr()
    numbers = json.loads((tmp_path / 'report' / 'summary.json').read_text())
    assert numbers['board'] == board and numbers['arrival_method'].startswith('board ramp')
    per_move = {m['move']: m for m in numbers['arrival_spread_per_move']}
    assert all(per_move[k]['method'] == 'board ramp' for k in checked), per_move
    assert numbers['target_to_board_ms']['max'] > 0.0


def test_per_cycle_figures_and_compare_on_the_run_sh_bag(loaded_run, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    _, _, bag, _, _ = loaded_run
    summary = analysis.summarise(BagReader(bag))
    # run.sh --cycles 1: start pose, rows 2..7 of Table 1, row 7 = row 1 closing the cycle.
    assert (summary.cycles, summary.complete_cycles, summary.partial_cycle) == (1, 1, None)
    assert summary.rows_per_cycle == 6
    cycle = summary.cycle_list[0]
    assert cycle.displacement_m > 0.01 and cycle.speed_m_s > 0.0
    assert math.isfinite(cycle.turn_rad) and math.isfinite(summary.heading_rad)
    # The same run twice: every number of the comparison is there and differs by zero.
    assert cli.main(['compare', str(bag), str(bag), '--out', str(tmp_path / 'cmp')]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()
            if line.startswith(('cycle time', 'body speed', 'arrival spread (ms)',
                                'target to board', 'tracking error', 'joint_states lost'))]
    assert len(rows) == 6 and all(float(r[-1]) == 0.0 for r in rows), rows
    assert (tmp_path / 'cmp' / 'compare.png').exists()
