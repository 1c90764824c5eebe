"""The review's arrivals against the simulators' ground truth, on both boards, on a loaded machine.

scripts/run.sh drives one cycle of the Table 1 gait on board_sim (SC16A, 9600 and 115200
baud) or dxl_sim (Dynamixel, 57600 baud and 1 Mbps), started here with ``--arrivals`` (when
each servo truly reached its target) and ``--events`` (when it read each chunk of bytes).
Two CPU-bound processes run beside the graph the whole time. Every move after the start pose
that has a truth must be timed by the review within TOLERANCE_S of it, per moving joint and
for the move's spread, with a stated 1σ of at most MAX_SIGMA_S. A starved driver is not
excused: it writes late, which servo_commands records and the replay follows.

What the bag cannot know is the pseudo-terminal's delivery: the kernel hands written bytes to
the simulator from a worker thread, which CPU-bound processes can hold up by milliseconds,
and the simulated board then acts that much later than any real line would let it. The test
measures that delay per write (the simulator's read times, from its events log, against the
bag's write times on a line at the baud rate): a joint's arrival must be within TOLERANCE_S
of the truth beyond the delay of the writes that decided it (a review error the delay does
not explain fails). The delays are printed; on a quiet machine they are ~0 and the bound is
TOLERANCE_S itself.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pytest

from snake_msgs_py.bag import BagReader
from snake_msgs_py.review import analysis, cli, results
from snake_msgs_py import contract
from snake_msgs_py.testing import isolated_env, wait_until
from snake_servo_driver.dynamixel import packet as dxl_packet
from snake_servo_driver.dynamixel import table as dxl_table
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sim.pty import read_arrivals, read_events

REPO = Path(__file__).resolve().parents[1]
TOLERANCE_S = 0.001
MAX_SIGMA_S = 0.002
# Moves delivered on time to compare against, over all runs of a configuration.
MIN_CHECKED_MOVES = 3
ATTEMPTS = 4
RESYNC_BYTES = 64
CPU_HOGS = 2
DELIVERY_LATE_S = 0.0005
# Both boards at both rates. SC16A at 115200 baud and Dynamixel at 1 Mbps were left out while
# the planner sent each row a fixed 6 ms before the predicted end: with the faster line the
# frames landed before the joints arrived and superseded them. The lead is now the line's own
# first-command time (servo_config) plus a small latency allowance.
CONFIGS = [('sc16a', 9600), ('sc16a', 115200), ('dynamixel', 57600), ('dynamixel', 1_000_000)]


def _hogs() -> list[subprocess.Popen[bytes]]:
    """CPU-bound processes, the load the figures must hold under: they take every idle cycle
    of both cores."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(CPU_HOGS)]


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


@dataclass
class Checked:
    """One run and what it gives: its bag, the moves compared and those left out."""

    bag: Path
    summary: results.RunSummary
    figures: list[tuple]          # (move, spread ms, true spread ms, worst error ms, delay ms, σ ms, method)
    misses: list[tuple]           # the figures of the moves that missed the goal
    late_delivery: list[tuple]    # (move, joint, ms): the simulator got its bytes late


@pytest.fixture(scope='module', params=CONFIGS, ids=[f'{b}-{r}' for b, r in CONFIGS])
def loaded_runs(request: pytest.FixtureRequest,
                tmp_path_factory: pytest.TempPathFactory) -> tuple[str, int, list[Checked]]:
    """Cycles of Table 1 through run.sh beside two CPU hogs, until MIN_CHECKED_MOVES moves
    had a truth (none of their joints superseded; at most ATTEMPTS runs); each run checked."""
    board, baud = request.param
    runs: list[Checked] = []
    for _ in range(ATTEMPTS):
        bag, rows, events = _run(tmp_path_factory.mktemp('arrivals'), board, baud)
        runs.append(_check(board, baud, bag, rows, events))
        if sum(len(r.figures) for r in runs) >= MIN_CHECKED_MOVES:
            break
    return board, baud, runs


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


def _servo_command_ends(data: bytes) -> list[tuple[int, int]]:
    """(channel or ID, end offset) of every servo command in written bytes: an SC16A position
    frame, or a Dynamixel move-block Sync Write (every ID in it acts at the packet's end)."""
    out = [(item.channel, end) for end, item in protocol.commands_in(data)
           if isinstance(item, protocol.PositionFrame)]
    for end, p in dxl_packet.packets_in(data):
        if p.instruction == dxl_packet.INST_SYNC_WRITE and p.params[:2] == bytes(
                (dxl_table.MOVE_BLOCK_ADDRESS & 0xFF, dxl_table.MOVE_BLOCK_ADDRESS >> 8)):
            blocks = dxl_packet.sync_write_blocks(p.params)
            out += [(i, end) for i, _ in (blocks[2] if blocks else [])]
    return out


def _all(stream: bytes | bytearray, data: bytes) -> Iterator[int]:
    """Every offset of ``data`` in ``stream``."""
    i = stream.find(data)
    while i >= 0:
        yield i
        i = stream.find(data, i + 1)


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
                      byte_ns: float) -> list[tuple[int, int, dict[int, int]]]:
    """Per write: (write ns, how much later the simulator's line began its bytes than the
    driver's write allowed (ns), and that lateness per servo the write moves). Two lines back
    to back at the baud rate: one from the bag's writes, one from the simulator's reads (its
    events log); the simulated board acts that much later on everything in the write."""
    offset = next(e['epoch_offset_ns'] for e in events if e['kind'] == 'clock')
    stream = bytearray()
    read_at: list[int] = []
    for e in events:
        if e['kind'] == 'rx':
            chunk = bytes.fromhex(e['hex'])
            stream += chunk
            read_at += [round(e['t'] * 1e9) + offset] * len(chunk)
    out: list[tuple[int, int, dict[int, int]]] = []
    pos = 0
    line_free = sim_free = -math.inf
    for before, after, data in writes:
        # Next in the stream, or just after bytes the bag does not hold (written before the
        # recorder matched); never a later copy of the same bytes (poll rounds repeat).
        found = stream.find(data, pos, pos + len(data) + RESYNC_BYTES) if out else -1
        if not out:
            # The first write the bag holds: the simulator read earlier ones before the
            # recorder matched; it is the copy read nearest its write time.
            found = min((i for i in _all(stream, data)), default=-1,
                        key=lambda i: abs(read_at[i] - before))
        if found < 0:
            continue
        pos = found + len(data)
        expected = max(before, line_free)
        line_free = expected + len(data) * byte_ns
        actual = max(read_at[found], sim_free)
        sim_free = actual + len(data) * byte_ns
        late = round(actual - expected)
        out.append((before, late, {servo: late for servo, _ in _servo_command_ends(data)}))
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


def _check(board: str, baud: int, bag: Path, rows: list[dict], events: list[dict]) -> Checked:
    """The review of one run against its truth, for the moves delivered on time."""
    assert rows, 'the simulator wrote no arrivals'
    reader = BagReader(bag)
    summary = analysis.summarise(reader)
    assert summary.board == board, summary.arrival_method
    truth = _truth(summary, rows, _servo_of(bag), reader.start_ns)
    delivery = _delivery_late_ns(_writes(bag), events, 10 / baud * 1e9)
    # The bag's write times are the truth of when the bytes left the driver: the simulator
    # never has them earlier (a write time recorded late would show here).
    early = [late for _, late, _ in delivery if late < -DELIVERY_LATE_S * 1e9]
    assert not early, f'the simulator read bytes {min(early) / 1e6:.2f} ms before their recorded write'
    servo_of = _servo_of(bag)
    # Every move after the start pose (whose start the bag cannot see) with a truth is
    # checked. A move has none when one of its joints was superseded before it arrived: in
    # closed loop the planner sends the next row once every joint is within 2°.
    late_delivery = []
    misses, figures = [], []
    for k in sorted(truth):
        if k == 0:
            continue
        move = summary.moves[k]
        prev_ns = reader.start_ns + round(summary.moves[k - 1].t * 1e9)
        true = truth[k]
        # The simulated board acts when it reads the bytes, as much later than a real line
        # as the pseudo-terminal handed them over late (the bag cannot know it; the events
        # log shows it). Per joint: the worst delay of the writes that decided its arrival,
        # from the previous move's (where the servo starts) to the last before it arrived.
        delay = {}
        for name, arrival in true.items():
            arrived_ns = reader.start_ns + round(arrival * 1e9)
            delay[name] = max((per_servo[servo_of[name]] for before, _, per_servo in delivery
                               if prev_ns <= before < arrived_ns and servo_of[name] in per_servo),
                              default=0) / 1e9
            if delay[name] > DELIVERY_LATE_S:
                late_delivery.append((k, name, round(delay[name] * 1e3, 2)))
        got = {summary.joint_names[j]: a for j, a in zip(move.moving, move.arrivals)}
        # The planner sends the next row just before the predicted arrival: on a line with
        # the bag's write times the next command can supersede a servo that the simulator,
        # handed that command late, let arrive. The review then rightly says superseded; the
        # simulator's truth is the late hand-over's, so the move has none to compare with.
        # That is so when the delivery was late at all (DELIVERY_LATE_S), and when the joint
        # truly arrived less than its delivery delay after the next move's first frame acted
        # on the line (the bag's time): the simulator had not yet read it.
        superseded = [n for n in true if 'superseded' in got[n].method]
        next_acted = summary.moves[k + 1].board_t if k + 1 < len(summary.moves) else math.nan
        if superseded and (max(delay[n] for n in superseded) > DELIVERY_LATE_S
                           or any(0.0 <= true[n] - next_acted < delay[n] for n in superseded)):
            late_delivery.append((k, 'superseded on the line, not in the simulator', superseded))
            continue
        # Within TOLERANCE_S of the truth, beyond what the simulator's own late delivery moved it.
        excess = [abs(got[n].t - true[n]) - delay[n] for n in true]
        sigmas = [got[n].sigma for n in true]
        true_spread = max(true.values()) - min(true.values())
        spread_excess = abs(move.spread_s - true_spread) - max(delay.values())
        figures.append((k, round(move.spread_s * 1e3, 3), round(true_spread * 1e3, 3),
                        round(max(abs(got[n].t - true[n]) for n in true) * 1e3, 3),
                        round(max(delay.values()) * 1e3, 3),
                        round(move.spread_sigma_s * 1e3, 3), move.method))
        if not (max(excess) <= TOLERANCE_S and spread_excess <= TOLERANCE_S
                and max(sigmas) <= MAX_SIGMA_S and move.spread_sigma_s <= MAX_SIGMA_S):
            misses.append(figures[-1])
    return Checked(bag, summary, figures, misses, late_delivery)


def test_every_timed_move_is_within_1_ms_of_the_simulators_truth(
        loaded_runs, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    board, baud, runs = loaded_runs
    for n, run in enumerate(runs):
        # (move, reported spread ms, true spread ms, worst joint error ms, the simulator's
        # delivery delay ms, spread σ ms, method)
        print(f'{board} {baud} baud, run {n}: {run.figures}; delivered late, truth shifted'
              f' (move, joint, ms): {run.late_delivery}', file=sys.stderr)
    figures = [f for r in runs for f in r.figures]
    assert len(figures) >= MIN_CHECKED_MOVES, (
        f'{board} at {baud} baud: {len(figures)} moves with a truth in {len(runs)} runs')
    misses = [m for r in runs for m in r.misses]
    assert not misses, f'{board} at {baud} baud: {misses} of {figures}'
    for n, run in enumerate(runs):
        assert cli.main(['report', str(run.bag), '--out', str(tmp_path / f'report{n}')]) == 0
        capsys.readouterr()
        numbers = json.loads((tmp_path / f'report{n}' / 'summary.json').read_text())
        assert numbers['board'] == board and numbers['arrival_method'].startswith('board ramp')
        per_move = {m['move']: m for m in numbers['arrival_spread_per_move']}
        assert all(per_move[f[0]]['method'] == 'board ramp' for f in run.figures), per_move
        assert numbers['target_to_board_ms']['max'] > 0.0


def test_per_cycle_figures_and_compare_on_the_run_sh_bag(loaded_runs, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    bag = loaded_runs[2][0].bag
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
