"""The simulated graph driven through cmd_vel only: turns as the steering map predicts, holds, refusals.

board_sim, servo_driver, kinematics and gait_planner (control:=cmd_vel) run as processes;
this test publishes Twist on cmd_vel (straight, left, right, silence, backwards) and reads
joint_targets, joint_states, odom and /diagnostics. Headings are compared at equal body
shapes: at the closing row of one steered gait (its row 1 pose), so the result does not
depend on which link odom's frame follows.
"""

from __future__ import annotations

import bisect
import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from graph import Graph
from snake_gait.drive import plan_twist
from snake_gait.gaits import DEFAULT_GAIT, load_gait
from snake_gait.steering import steering_map_for
from snake_msgs_py import contract, qos
from snake_msgs_py.testing import GraphProbe, isolated_env, wait_until

NS = '/drive'
# The steering goal: each turn within 15 % of the map's prediction.
TOLERANCE = 0.15
# Cycles measured per segment, between two cycle ends of the same steered gait. One cycle
# varies by about ±1° around the map's 16.5° in this graph (closed-loop timing, the model's
# gripping state) and once in six runs was 22 % off; two cycles average that out.
MEASURED_CYCLES = 2
# Share of the curvature range commanded in the turns.
CURVATURE_SHARE = 0.5
# Longest gap (s) between two odom stamps a joint_states stamp's yaw is interpolated across.
ODOM_GAP_S = 0.15


def _key(stamp) -> tuple[int, int]:
    return stamp.sec, stamp.nanosec


def _yaw(odom: Odometry) -> float:
    q = odom.pose.pose.orientation
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Driver:
    """The probe's side: publishes the current command at 20 Hz and records what comes back."""

    def __init__(self, probe: GraphProbe) -> None:
        self.probe = probe
        self.command: tuple[float, float] | None = None
        self.targets: list[tuple[float, tuple[float, ...]]] = []
        self.states: list[tuple[float, tuple[int, int], tuple[float, ...]]] = []
        self.odom: dict[tuple[int, int], float] = {}
        self.odom_xy: list[tuple[float, float]] = []
        self.diag: list[dict] = []
        node = probe.node
        self._pub = node.create_publisher(Twist, f'{NS}/{contract.CMD_VEL}', qos.for_topic(contract.CMD_VEL))
        node.create_subscription(JointState, f'{NS}/{contract.JOINT_TARGETS}', self._on_target,
                                 qos.for_topic(contract.JOINT_TARGETS))
        node.create_subscription(JointState, f'{NS}/{contract.JOINT_STATES}', self._on_state,
                                 qos.for_topic(contract.JOINT_STATES))
        node.create_subscription(Odometry, f'{NS}/{contract.ODOM}', self._on_odom,
                                 qos.for_topic(contract.ODOM))
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diag,
                                 qos.DIAGNOSTICS)
        node.create_timer(0.05, self._publish)

    def _publish(self) -> None:
        with self.probe.lock:
            command = self.command
        if command is not None:
            msg = Twist()
            msg.linear.x, msg.angular.z = command
            self._pub.publish(msg)

    def _on_target(self, msg) -> None:
        with self.probe.lock:
            self.targets.append((time.monotonic(), tuple(math.degrees(p) for p in msg.position)))

    def _on_state(self, msg) -> None:
        with self.probe.lock:
            self.states.append((time.monotonic(), _key(msg.header.stamp),
                                tuple(math.degrees(p) for p in msg.position)))

    def _on_odom(self, msg) -> None:
        with self.probe.lock:
            self.odom[_key(msg.header.stamp)] = _yaw(msg)
            self.odom_xy.append((msg.pose.pose.position.x, msg.pose.pose.position.y))

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name == f'{NS}/gait_planner: gait planner':
                values = {kv.key: kv.value for kv in status.values}
                values['_message'] = status.message
                with self.probe.lock:
                    self.diag.append(values)

    def snapshot(self):
        with self.probe.lock:
            return list(self.targets), list(self.states), dict(self.odom)

    def set(self, command: tuple[float, float] | None) -> None:
        with self.probe.lock:
            self.command = command

    def diag_count(self) -> int:
        with self.probe.lock:
            return len(self.diag)

    def last_diag(self) -> dict:
        with self.probe.lock:
            return dict(self.diag[-1]) if self.diag else {}


def _same(a, b, tol=1e-6) -> bool:
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def cycle_ends(targets, start_pose) -> list[int]:
    """Indices of the targets to start_pose (a cycle end of that gait) that were followed by another.

    The very first target is left out: it takes the body from wherever it lay to the gait's
    start pose, it ends no cycle, and the kinematics may still be settling on its first
    joint_states then (in clean-clone runs no odom came near its samples).
    """
    return [i for i, (_t, pose) in enumerate(targets[:-1]) if i > 0 and _same(pose, start_pose)]


def heading_at(driver: Driver, index: int, start_pose) -> float:
    """Odom yaw (rad) where the body had the shape start_pose while target ``index`` was reached.

    joint_states come every ~40 ms, a few degrees apart at full speed: the shape closest to
    start_pose lies on the segment between two consecutive samples, and the yaw is taken
    at the same fraction of that segment.
    """
    targets, states, odom = driver.snapshot()
    t0, t1 = targets[index][0], targets[index + 1][0] + 0.2
    # The kinematics keeps only the newest joint_states, so not every sample has an odom of
    # its own stamp: the yaw of the others is interpolated between the odom stamps around
    # them (at most ODOM_GAP_S apart).
    stamps = sorted((sec + 1e-9 * nsec, yaw) for (sec, nsec), yaw in odom.items())
    times = [t for t, _ in stamps]
    yaws = unwrap_all([y for _, y in stamps])

    def yaw_of(key: tuple[int, int]) -> float | None:
        t = key[0] + 1e-9 * key[1]
        k = bisect.bisect_left(times, t)
        if k < len(times) and times[k] == t:
            return yaws[k]
        if 0 < k < len(times) and times[k] - times[k - 1] <= ODOM_GAP_S:
            f = (t - times[k - 1]) / (times[k] - times[k - 1])
            return yaws[k - 1] + f * (yaws[k] - yaws[k - 1])
        return None

    window = [(s, yaw) for s in states if t0 <= s[0] <= t1
              for yaw in [yaw_of(s[1])] if yaw is not None]
    assert len(window) >= 2, 'no joint_states with odom around them while the cycle ended'
    best = None
    for (a, ya), (b, yb) in zip(window, window[1:]):
        d = [q - p for p, q in zip(a[2], b[2])]
        e = [g - p for p, g in zip(a[2], start_pose)]
        dd = sum(x * x for x in d)
        lam = min(max(sum(x * y for x, y in zip(d, e)) / dd, 0.0), 1.0) if dd else 0.0
        miss = sum((p + lam * x - g) ** 2 for p, x, g in zip(a[2], d, start_pose))
        if best is None or miss < best[0]:
            best = (miss, ya + lam * (yb - ya))
    return best[1]


def drive_segment(driver: Driver, command, gait, cycles: int, timeout_s: float) -> tuple[int, int]:
    """Command until ``cycles`` full cycles of ``gait`` were driven; (first, last) cycle-end indices."""
    driver.set(command)
    start_pose = gait.poses_deg[0]
    ends = wait_until(lambda: (lambda e: e if len(e) > cycles else None)(
        cycle_ends(driver.snapshot()[0], start_pose)), timeout_s,
        f'{cycles + 1} cycle ends of the gait steered for {command}')
    first = ends[0]
    last = ends[cycles]
    return first, last


def unwrap_all(yaws: list[float]) -> list[float]:
    """The yaws (rad) made continuous: each within π of the one before."""
    out: list[float] = []
    for y in yaws:
        out.append(y if not out else out[-1] + unwrap(out[-1], y))
    return out


def unwrap(a: float, b: float) -> float:
    """b - a wrapped into (-π, π]."""
    return math.atan2(math.sin(b - a), math.cos(b - a))


@pytest.fixture
def graph(tmp_path):
    env = isolated_env()
    with GraphProbe(env, 'drive_probe') as probe, Graph(env, NS, tmp_path) as g:
        port = g.start_board_sim()
        g.start('servo_driver', f'port:={port}')
        g.start('kinematics')
        g.start('gait_planner', 'control:=cmd_vel', 'cmd_vel_timeout_s:=1.0')
        yield probe, g


def test_driven_by_cmd_vel_turns_as_the_map_predicts_and_holds(graph):
    probe, g = graph
    steering = steering_map_for(load_gait(DEFAULT_GAIT))
    low, high = steering.curvature_range_per_m()
    curvatures = {'straight': 0.0, 'left': CURVATURE_SHARE * high, 'right': CURVATURE_SHARE * low}
    top = min(plan_twist(steering, 1e-3, k * 1e-3).top_speed_m_s for k in curvatures.values())
    speed = 0.9 * top
    plans = {name: plan_twist(steering, speed, k * speed) for name, k in curvatures.items()}
    driver = Driver(probe)
    wait_until(lambda: driver.diag_count() > 0, 60, 'the planner\'s /diagnostics')
    assert driver.last_diag().get('cmd_vel_state') == 'waiting', driver.last_diag()
    # Odom flows (kinematics is up) before the first row, so every cycle end has a heading.
    wait_until(lambda: driver.snapshot()[2], 60, 'odom from kinematics')

    turns = {}
    for name, plan in plans.items():
        cycle_s = plan.gait.cycle_time_s(plan.speed_deg_s)
        first, last = drive_segment(driver, (speed, curvatures[name] * speed), plan.gait,
                                    MEASURED_CYCLES, 60 + 10 * cycle_s * MEASURED_CYCLES)
        pose = plan.gait.poses_deg[0]
        turns[name] = unwrap(heading_at(driver, first, pose), heading_at(driver, last, pose))
    predicted = {name: p.point.turn_per_cycle_rad * MEASURED_CYCLES for name, p in plans.items()}
    report = {n: (round(math.degrees(turns[n]), 2), round(math.degrees(predicted[n]), 2))
              for n in plans}
    assert turns['left'] > 0 and turns['right'] < 0, report
    for name in ('left', 'right'):
        assert abs(turns[name] - predicted[name]) <= TOLERANCE * abs(predicted[name]), report
    # Straight: no more turn than the tolerance of the smaller of the two turns.
    assert abs(turns['straight'] - predicted['straight']) <= TOLERANCE * min(
        abs(predicted['left']), abs(predicted['right'])), report

    # Silence: the planner holds; no more joint_targets.
    driver.set(None)
    wait_until(lambda: driver.last_diag().get('cmd_vel_state') == 'held_timeout', 30,
               'the cmd_vel timeout hold')
    held = len(driver.snapshot()[0])
    reports = driver.diag_count()
    wait_until(lambda: driver.diag_count() >= reports + 3, 30, 'three more diagnostics reports')
    assert len(driver.snapshot()[0]) == held
    xy = driver.odom_xy[-1]

    # Backwards: refused, nothing moves.
    driver.set((-speed, 0.0))
    wait_until(lambda: driver.last_diag().get('cmd_vel_state') == 'refused_reverse', 30,
               'the refusal of a backward cmd_vel')
    assert 'backwards' in driver.last_diag()['_message']
    reports = driver.diag_count()
    wait_until(lambda: driver.diag_count() >= reports + 3, 30, 'three more diagnostics reports')
    assert len(driver.snapshot()[0]) == held
    assert math.dist(driver.odom_xy[-1], xy) < 1e-6
    log = g.processes['gait_planner'].stderr()
    assert log.count('cannot crawl backwards') == 1, log[-3000:]
    assert 'Traceback' not in g.logs()
    print('turns (measured°, predicted°):', report)


def test_run_sh_demo_drives_and_records_cmd_vel(tmp_path):
    import subprocess
    from pathlib import Path

    from bag_contents import decoded, topic_counts_rosbags
    repo = Path(__file__).resolve().parents[1]
    bag = tmp_path / 'demo'
    proc = subprocess.run(
        ['bash', str(repo / 'scripts' / 'run.sh'), '--demo', '--cycles', '1', '--bag', str(bag),
         '--no-report'], env=isolated_env(), capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert 'Run complete: the scripted drive' in out
    counts = topic_counts_rosbags(bag)
    assert counts['/snake/cmd_vel'] == ('geometry_msgs/msg/Twist', counts['/snake/cmd_vel'][1])
    assert counts['/snake/cmd_vel'][1] > 0
    twists = decoded(bag, '/snake/cmd_vel')
    turns = {math.copysign(1, t.angular.z) for t in twists if t.angular.z != 0.0}
    assert turns == {1.0, -1.0} and any(t.linear.x == 0.0 for t in twists)
    # Rows of three steered gaits (straight, left, right) went out.
    steering = steering_map_for(load_gait(DEFAULT_GAIT))
    rows = {tuple(round(math.degrees(p), 6) for p in m.position)
            for m in decoded(bag, '/snake/joint_targets')}
    for t in {(t.linear.x, t.angular.z) for t in twists if t.linear.x > 0}:
        gait = plan_twist(steering, *t).gait
        assert {tuple(round(v, 6) for v in r) for r in gait.poses_deg} & rows, t
