"""The review's estimated arrival spread against board_sim's ground truth (issue 12, item 1).

scripts/run.sh drives the Table 1 gait at 9600 baud on a board_sim started here with
``--arrivals``, which writes when each simulated servo truly reached its target. The spread
per move that ``snake_bag report`` states must lie within max(2 ms, its stated uncertainty)
of the spread of those true arrivals.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest

from graph import Graph
from snake_msgs_py.bag import BagReader
from snake_msgs_py.review import analysis, cli, results
from snake_msgs_py.testing import isolated_env
from snake_servo_driver.board_sim import read_arrivals

REPO = Path(__file__).resolve().parents[1]
TOLERANCE_S = 0.002
# A servo driver whose timed frames went out later than this was starved of CPU: its own
# timestamps, the only times a bag has, are then off by as much (seen: 46 ms on a loaded
# machine, with arrival errors up to 90 ms). The run is repeated once in that case.
DRIVER_LATE_LIMIT_S = 0.020
ATTEMPTS = 2
# Moves 1..6 of the cycle with a true spread to compare against (of 6; see the test).
MIN_CHECKED_MOVES = 4


def _run_once(work: Path) -> tuple[Path, list[dict]]:
    env = isolated_env()
    truth = work / 'arrivals.csv'
    bag = work / 'table1'
    with Graph(env, '/snake', work) as graph:
        port = graph.start_board_sim('--baud', '9600', '--arrivals', str(truth))
        proc = subprocess.run(
            ['bash', str(REPO / 'scripts' / 'run.sh'), '--cycles', '1', '--bag', str(bag),
             '--port', port, '--baud', '9600', '--no-report'],
            env=env, capture_output=True, text=True, timeout=240)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return bag, read_arrivals(truth)


@pytest.fixture(scope='module')
def table1_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """One cycle of Table 1 through run.sh at 9600 baud; the bag and board_sim's arrivals."""
    lateness = []
    for _ in range(ATTEMPTS):
        bag, rows = _run_once(tmp_path_factory.mktemp('arrivals'))
        late = analysis.summarise(BagReader(bag)).driver_late_max_s
        assert math.isfinite(late), 'the driver reported no followup_late_max_ms'
        if late <= DRIVER_LATE_LIMIT_S:
            return bag, rows
        lateness.append(round(late * 1e3, 1))
    pytest.skip(f'the servo driver was starved in every run (timed frames up to {lateness} ms'
                f' late, limit {DRIVER_LATE_LIMIT_S * 1e3:.0f} ms): its timestamps cannot'
                ' resolve a 2 ms spread')


def _true_spreads(summary: results.RunSummary, rows: list[dict]) -> dict[int, float]:
    """Per move (index), the spread of board_sim's arrivals of its moving joints (s)."""
    origin = BagReader(summary.bag).start_ns
    channel_of = {name: int(name.rsplit('_', 1)[1]) for name in summary.joint_names}
    spreads = {}
    for k, move in enumerate(summary.moves):
        if not move.moving:
            continue
        start = origin + round(move.t * 1e9)
        end = (origin + round(summary.moves[k + 1].t * 1e9) if k + 1 < len(summary.moves)
               else math.inf)
        arrivals = []
        for j in move.moving:
            channel = channel_of[summary.joint_names[j]]
            done = [r for r in rows if r['channel'] == channel and not r['superseded']
                    and start <= r['command_time_ns'] < end]
            if not done:
                break
            arrivals.append(done[-1]['arrival_time_ns'] / 1e9)
        else:
            spreads[k] = max(arrivals) - min(arrivals)
    return spreads


def test_reported_spread_matches_board_sim_truth(table1_run, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    bag, rows = table1_run
    assert rows, 'board_sim wrote no arrivals'
    assert cli.main(['report', str(bag), '--out', str(tmp_path / 'report')]) == 0
    capsys.readouterr()
    numbers = json.loads((tmp_path / 'report' / 'summary.json').read_text())
    reported = {m['move']: m for m in numbers['arrival_spread_per_move']}
    summary = analysis.summarise(BagReader(bag))
    truth = _true_spreads(summary, rows)
    # Every move after the start pose (whose start the bag cannot see) that has a truth is
    # checked. A move has none when one of its joints was superseded before it arrived: in
    # closed loop the planner sends the next row once every joint is within 2°, so a slow
    # joint's last frame can be replaced on its way (board_sim marks it superseded).
    checked = [k for k in truth if k > 0]
    assert len(checked) >= MIN_CHECKED_MOVES, (sorted(truth), sorted(reported))
    misses = []
    for k in checked:
        assert k in reported, f'move {k} has no reported spread'
        got = reported[k]['spread_ms'] / 1e3
        sigma = (reported[k]['sigma_ms'] or 0.0) / 1e3
        if abs(got - truth[k]) > max(TOLERANCE_S, sigma):
            misses.append((k, round(got * 1e3, 2), round(truth[k] * 1e3, 2),
                           round(sigma * 1e3, 2)))
    assert not misses, f'(move, reported ms, true ms, sigma ms): {misses}'
    assert 'constant-speed fit' in numbers['arrival_method']


def test_per_cycle_figures_and_compare_on_the_run_sh_bag(table1_run, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    bag, _ = table1_run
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
                                'tracking error', 'joint_states lost'))]
    assert len(rows) == 5 and all(float(r[-1]) == 0.0 for r in rows), rows
    assert (tmp_path / 'cmp' / 'compare.png').exists()
