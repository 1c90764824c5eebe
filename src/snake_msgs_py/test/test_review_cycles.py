"""Per-cycle figures and estimated arrivals on synthetic gait runs with known answers.

The runs follow the planner's pattern (start pose, then per cycle rows 2..n+1 with row n+1
equal to row 1), servos move at the commanded (synchronised) speed after a per-joint command
latency, joint_states sample them at 28 Hz with a 0.2° position step, and the body travels at
a constant speed while turning at a constant rate, its links placed so that their mean is the
travelling point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseArray
from rclpy.serialization import serialize_message

from snake_msgs_py import contract, messages
from snake_msgs_py.bag import BagReader, BagWriter
from snake_msgs_py.review import analysis, arrival, cli

T0 = 1_765_100_000_000_000_000
# A made-up 4-row gait; the closing row repeats the first, as the planner publishes it.
ROWS_DEG = [[-30, 30, -30, 30], [0, 20, -10, 15], [30, -30, 30, -30], [0, -15, 10, -20],
            [-30, 30, -30, 30]]
MAX_SPEED_DEG_S = 60.0
LATENCY_S = [0.000, 0.0021, 0.0042, 0.0063]  # frames leave one after another
STEP_DEG = 0.2
STATE_PERIOD_S = 1 / 28
POSE_PERIOD_S = 1 / 30
PUBLISH_DELAY_S = 0.015  # the planner sees the arrival and publishes the next row
LINKS = 5


@dataclass
class Run:
    """What the synthetic run did: targets (t, row), true arrivals per move, body motion."""

    targets: list[tuple[float, list[float], list[float]]]
    arrivals: list[list[float | None]]
    end_s: float
    speed_m_s: float
    turn_rad_s: float

    def centroid(self, t: float) -> np.ndarray:
        """Where the body's centroid is at t (m)."""
        w, v = self.turn_rad_s, self.speed_m_s
        if abs(w) < 1e-12:
            return np.array([v * t, 0.0])
        return np.array([v / w * math.sin(w * t), v / w * (1 - math.cos(w * t))])

    def true_spread(self, k: int) -> float:
        """Spread of move k from the true arrivals (s)."""
        values = [a for a in self.arrivals[k] if a is not None]
        return max(values) - min(values)


def _stamp(t: float) -> Time:
    ns = T0 + round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def plan(cycles: int, extra_rows: int = 0) -> list[list[float]]:
    """The targets the planner publishes: start pose, rows 2..n+1 per cycle, then extra rows."""
    rows = [ROWS_DEG[0]]
    for _ in range(cycles):
        rows += ROWS_DEG[1:]
    rows += ROWS_DEG[1:1 + extra_rows]
    return rows


def write_gait_run(bag: Path, rows_deg: list[list[float]], *, speed_m_s: float = 0.02,
                   turn_deg_per_s: float = 0.0, tail_s: float = 1.0) -> Run:
    """Write a run of ``rows_deg`` targets in closed loop; returns what truly happened."""
    state = [0.0, 0.0, 0.0, 0.0]
    t = 0.0
    targets, arrivals, segments = [], [], []
    for row in rows_deg:
        delta = [r - s for r, s in zip(row, state)]
        biggest = max(abs(d) for d in delta)
        duration = max(biggest / MAX_SPEED_DEG_S, 0.05)
        speeds = [abs(d) / duration for d in delta]
        targets.append((t, list(row), speeds))
        arrive = [t + LATENCY_S[j] + abs(delta[j]) / speeds[j] if speeds[j] > 0 else None
                  for j in range(4)]
        arrivals.append(arrive)
        segments.append((t, list(state), list(row), speeds))
        state = list(row)
        t = max(a for a in arrive if a is not None) + PUBLISH_DELAY_S
    end_s = t + tail_s
    run = Run(targets, arrivals, end_s, speed_m_s, math.radians(turn_deg_per_s))

    def joint_angle(time_s: float) -> list[float]:
        k = max(i for i, seg in enumerate(segments) if seg[0] <= time_s)
        start_t, start, goal, speeds = segments[k]
        out = []
        for j in range(4):
            moved = max(0.0, time_s - start_t - LATENCY_S[j]) * speeds[j]
            value = start[j] + math.copysign(min(moved, abs(goal[j] - start[j])),
                                             goal[j] - start[j])
            out.append(round(value / STEP_DEG) * STEP_DEG)  # the servo's position step
        return out

    events = []
    for time_s, row, speeds in targets:
        events.append((time_s, 'joint_targets', messages.joint_state(
            _stamp(time_s), contract.JOINT_NAMES, [math.radians(v) for v in row],
            [math.radians(v) for v in speeds])))
    for n in range(int(end_s / STATE_PERIOD_S) + 1):
        time_s = 0.003 + n * STATE_PERIOD_S  # not aligned with the targets
        events.append((time_s, 'joint_states', messages.joint_state(
            _stamp(time_s), contract.JOINT_NAMES, [math.radians(v) for v in joint_angle(time_s)])))
    for n in range(int(end_s / POSE_PERIOD_S) + 1):
        time_s = n * POSE_PERIOD_S
        centre, yaw = run.centroid(time_s), run.turn_rad_s * time_s
        c, s = math.cos(yaw), math.sin(yaw)
        msg = PoseArray()
        msg.header.stamp, msg.header.frame_id = _stamp(time_s), contract.ODOM_FRAME
        for link in range(LINKS):
            # Symmetric along the body, phases evenly spread: the links' mean is the centre.
            along = 0.1 * (2 - link)
            across = 0.03 * math.sin(2 * math.pi * (time_s + link / LINKS))
            pose = Pose()
            pose.position.x = centre[0] + c * along - s * across
            pose.position.y = centre[1] + s * along + c * across
            pose.orientation.z, pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            msg.poses.append(pose)
        events.append((time_s, 'body_poses', msg))
    events.sort(key=lambda e: e[0])
    with BagWriter(bag, chunk_size=16384) as writer:
        channels = {name: writer.add_topic(f'/snake/{name}', contract.TOPIC_TYPES[name])
                    for name in ('joint_targets', 'joint_states', 'body_poses')}
        for time_s, name, msg in events:
            writer.write(channels[name], serialize_message(msg), T0 + round(time_s * 1e9))
    return run


def _true_cycles(run: Run, cycles: int) -> list[tuple[float, float]]:
    """(start, end) of each complete cycle from the plan: row 2 published .. closing arrival."""
    n = len(ROWS_DEG) - 1
    out = []
    for c in range(cycles):
        start = run.targets[1 + c * n][0]
        closing = c * n + n
        end = (run.targets[closing + 1][0] if closing + 1 < len(run.targets)
               else max(a for a in run.arrivals[closing] if a is not None))
        out.append((start, end))
    return out


@pytest.mark.parametrize('cycles', [1, 2, 3])
def test_every_cycle_of_a_short_run_is_measured(tmp_path: Path, cycles: int) -> None:
    run = write_gait_run(tmp_path / 'run', plan(cycles), turn_deg_per_s=4.0)
    s = analysis.summarise(BagReader(tmp_path / 'run'))
    assert (s.cycles, s.complete_cycles, s.partial_cycle) == (cycles, cycles, None)
    assert s.rows_per_cycle == len(ROWS_DEG) - 1
    truth = _true_cycles(run, cycles)
    for cycle, (start, end) in zip(s.cycle_list, truth):
        assert cycle.start_s == pytest.approx(start, abs=1e-6)
        assert cycle.end_s == pytest.approx(end, abs=0.005)  # the last: estimated arrival
        chord = float(np.linalg.norm(run.centroid(end) - run.centroid(start)))
        assert cycle.displacement_m == pytest.approx(chord, rel=0.01)
        assert cycle.displacement_m > 0.01  # never zero for a moving body
        assert math.degrees(cycle.turn_rad) == pytest.approx(4.0 * (end - start), abs=0.2)
        assert cycle.speed_m_s == pytest.approx(chord / (end - start), rel=0.01)
        # The chord of a circular arc points along the mean of its start and end headings.
        assert math.degrees(cycle.heading_rad) == pytest.approx(2.0 * (start + end), abs=0.2)
    assert s.cycle_times_s == pytest.approx([e - b for b, e in truth], abs=0.005)


def test_a_partial_last_cycle_is_reported_as_partial(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    run = write_gait_run(tmp_path / 'run', plan(2, extra_rows=2), tail_s=0.5)
    s = analysis.summarise(BagReader(tmp_path / 'run'))
    assert (s.cycles, s.complete_cycles) == (3, 2)
    partial = s.partial_cycle
    assert partial is not None and not partial.complete and partial.rows == 2
    assert partial.displacement_m > 0.01
    assert len(s.displacement_per_cycle_m) == 2 and min(s.displacement_per_cycle_m) > 0.01
    truth = _true_cycles(run, 2)
    assert s.displacement_per_cycle_m == pytest.approx(
        [run.speed_m_s * (e - b) for b, e in truth], rel=0.01)
    out = tmp_path / 'report'
    assert cli.main(['report', str(tmp_path / 'run'), '--out', str(out)]) == 0
    text = (out / 'report.md').read_text()
    assert '| 3 | PARTIAL | 2 |' in text and 'cycle 3: 2 rows' in text
    assert (out / 'cycles.png').exists()


def test_a_run_without_a_complete_cycle_has_no_per_cycle_figures(tmp_path: Path) -> None:
    write_gait_run(tmp_path / 'run', plan(0, extra_rows=2))
    s = analysis.summarise(BagReader(tmp_path / 'run'))
    assert (s.cycles, s.complete_cycles) == (1, 0)
    assert s.displacement_per_cycle_m == [] and s.cycle_times_s == []


def test_estimated_arrivals_match_the_truth_within_their_uncertainty(tmp_path: Path) -> None:
    run = write_gait_run(tmp_path / 'run', plan(3))
    s = analysis.summarise(BagReader(tmp_path / 'run'))
    assert len(s.moves) == len(run.targets) and s.missed_moves == 0
    checked = 0
    for move in s.moves[1:]:  # the first move starts before any joint_states
        truth = [run.arrivals[move.index][j] for j in move.moving]
        for arrival, true in zip(move.arrivals, truth):
            assert abs(arrival.t - true) <= max(0.002, 3 * arrival.sigma), (move.index, arrival)
        assert abs(move.spread_s - run.true_spread(move.index)) <= max(
            0.002, 3 * move.spread_sigma_s), move.index
        checked += 1
    assert checked == len(run.targets) - 1
    # The old threshold rule (first sample within 2°) was off by tens of ms at 28 Hz.
    assert max(s.spreads_s) < 0.015


def test_estimate_arrival_cases() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    speed = math.radians(50.0)
    true = 0.4237
    position = np.minimum(speed * t, speed * true)  # 0 → target at constant speed
    fitted = arrival.estimate_arrival(t, position, speed * true, speed, 0.0)
    assert fitted.method == 'line fit' and abs(fitted.t - true) < 1e-3
    assert fitted.sigma < 2e-3
    # One sample on the way: its distance left over the commanded speed.
    one = np.where(t < 0.41, 0.0, np.minimum(speed * (t - 0.40), speed * (true - 0.40)))
    single = arrival.estimate_arrival(t, one, speed * (true - 0.40), speed, 0.0)
    assert single.method == 'speed fit' and abs(single.t - true) < 1e-3
    jump = np.where(t < true, 0.0, speed * true)  # no sample on the way
    bracket = arrival.estimate_arrival(t, jump, speed * true, speed, 0.0)
    assert bracket.method == 'bracket' and bracket.t == pytest.approx(0.425)
    assert bracket.sigma == pytest.approx(0.01 / math.sqrt(12))
    never = arrival.estimate_arrival(t, np.zeros_like(t), 1.0, speed, 0.0)
    assert math.isnan(never.t)
    # A late sample (a starved process) is outvoted, not followed.
    late = t.copy()
    late[30] += 0.02
    robust = arrival.estimate_arrival(late, position, speed * true, speed, 0.0)
    assert abs(robust.t - true) < 1e-3


def test_compare_two_runs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    write_gait_run(tmp_path / 'slow', plan(2), speed_m_s=0.02)
    write_gait_run(tmp_path / 'fast', plan(2), speed_m_s=0.03, turn_deg_per_s=5.0)
    out = tmp_path / 'cmp'
    assert cli.main(['compare', str(tmp_path / 'slow'), str(tmp_path / 'fast'),
                     '--out', str(out)]) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith('body speed per cycle'))
    a, b, diff = (float(v) for v in line.split()[-3:])
    # B turns, so its chord per cycle is a little shorter than its arc.
    assert (a, b, diff) == (pytest.approx(0.02, rel=0.01), pytest.approx(0.03, rel=0.01),
                            pytest.approx(b - a, abs=1e-4)), line
    turn = next(x for x in text.splitlines() if x.startswith('turn per cycle'))
    assert float(turn.split()[-2]) == pytest.approx(5.0 * 2.75, abs=0.5)  # 5°/s, 2.75 s
    assert 'arrival spread (ms)' in text and 'joint_states lost' in text
    assert 'tracking error after arrival' in text
    assert (out / 'compare.png').read_bytes()[:4] == b'\x89PNG'
    numbers = __import__('json').loads((out / 'compare.json').read_text())
    assert numbers['A']['cycles_complete'] == numbers['B']['cycles_complete'] == 2


def test_total_turn_and_heading_over_the_complete_cycles(tmp_path: Path) -> None:
    run = write_gait_run(tmp_path / 'run', plan(3), turn_deg_per_s=4.0)
    s = analysis.summarise(BagReader(tmp_path / 'run'))
    start, end = s.cycle_list[0].start_s, s.cycle_list[-1].end_s
    assert math.degrees(s.total_turn_rad) == pytest.approx(4.0 * (end - start), abs=0.3)
    assert math.degrees(s.total_turn_rad) == pytest.approx(
        sum(math.degrees(c.turn_rad) for c in s.cycle_list), abs=1e-6)
    chord = run.centroid(end) - run.centroid(start)
    assert s.heading_rad == pytest.approx(math.atan2(chord[1], chord[0]), abs=0.005)


def test_a_cycle_the_body_poses_do_not_span_gets_no_body_figures(tmp_path: Path) -> None:
    # As when the recorder found the kinematics node after the gait began: the body poses
    # start in the middle of cycle 1. Its displacement must not come out short.
    full = tmp_path / 'full'
    write_gait_run(full, plan(2), turn_deg_per_s=4.0)
    late = tmp_path / 'late'
    reader = BagReader(full)
    first_target_ns = min(m.log_time_ns for m in reader.messages()
                          if m.topic == '/snake/joint_targets')
    cut_ns = first_target_ns + round(1.5 * 1e9)
    with BagWriter(late, chunk_size=16384) as writer:
        channels = {t.name: writer.add_topic(t.name, t.type) for t in reader.topics.values()}
        for m in reader.messages():
            if m.topic.endswith('body_poses') and m.log_time_ns < cut_ns:
                continue
            writer.write(channels[m.topic], m.data, m.log_time_ns)
    whole = analysis.summarise(BagReader(full))
    s = analysis.summarise(BagReader(late))
    first, second = s.cycle_list
    assert first.start_s < 1.5 and not first.body_covered
    assert math.isnan(first.displacement_m) and math.isnan(first.turn_rad)
    assert second.body_covered
    assert second.displacement_m == pytest.approx(whole.cycle_list[1].displacement_m, rel=1e-6)
    assert s.displacement_per_cycle_m[1:] == pytest.approx(whole.displacement_per_cycle_m[1:])
    assert all(math.isfinite(v) for v in s.cycle_times_s)   # the rows still time the cycle
    out = tmp_path / 'report'
    assert cli.main(['report', str(late), '--out', str(out)]) == 0
    assert '| 1 | yes (no body poses over all of it) |' in (out / 'report.md').read_text()
