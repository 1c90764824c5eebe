"""cmd_vel control without ROS: twist checks, twist -> steered gait and speed, hold/timeout/refusal."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from snake_gait.drive import (
    MAX_ABS_LINEAR_M_S, MIN_SPEED_DEG_S, Drive, DriveState, check_twist,
    joint_speed_for_cycle_deg_s, plan_twist)
from snake_gait.errors import DriveError
from snake_gait.planner import GaitPlanner, Level, Phase, PlannerConfig, Stepping
from snake_gait.serpenoid import SerpenoidParams, serpenoid_gait
from snake_gait.tables import GaitTable, khan_gait, make_gait

from snake_msgs_py.contract import JOINT_LIMIT_DEG, JOINT_SPEED_LIMIT_DEG_S, MAX_REASON_CHARS


@dataclass(frozen=True)
class FakePoint:
    bias_deg: float
    curvature_per_m: float
    turn_per_cycle_rad: float
    advance_per_cycle_m: float


class FakeMap:
    """The steering API (snake_gait.steering) over a made-up linear map: bias b turns b·0.2 /m."""

    def __init__(self, gait: GaitTable, limit_deg: float = 10.0) -> None:
        self.gait_name = gait.name
        self._gait = gait
        self.points = tuple(self.at_bias(b / 2.0) for b in range(-20, 21))
        self.limit_deg = limit_deg

    def curvature_range_per_m(self) -> tuple[float, float]:
        return -0.2 * self.limit_deg, 0.2 * self.limit_deg

    def at_bias(self, bias_deg: float) -> FakePoint:
        advance = 0.1 - 0.002 * abs(bias_deg)
        return FakePoint(bias_deg, 0.2 * bias_deg, 0.2 * bias_deg * advance, advance)

    def for_curvature(self, curvature_per_m: float) -> tuple[FakePoint, bool]:
        low, high = self.curvature_range_per_m()
        clamped = min(max(curvature_per_m, low), high)
        return self.at_bias(clamped / 0.2), clamped != curvature_per_m

    def steered_gait(self, bias_deg: float) -> GaitTable:
        rows = [[min(max(a + bias_deg, -JOINT_LIMIT_DEG), JOINT_LIMIT_DEG) for a in row]
                for row in self._gait.poses_deg]
        return make_gait(f'{self._gait.name}{bias_deg:+g}', rows,
                         min_move_time_s=self._gait.min_move_time_s)


KHAN = khan_gait()
MAP = FakeMap(KHAN)
TOP_M_S = MAP.at_bias(0.0).advance_per_cycle_m / MAP.steered_gait(0.0).cycle_time_s(95.0)


class Robot:
    """A planner under cmd_vel, its servos following every target at once (closed loop)."""

    def __init__(self, steering=MAP, gait=KHAN, **config) -> None:
        self.planner = GaitPlanner(gait, PlannerConfig(stepping=Stepping.CLOSED_LOOP, **config),
                                   autostart=False)
        self.drive = Drive(self.planner, steering)
        self.now = 0.0
        self.pose = tuple(gait.poses_deg[0])
        self.targets = []

    def _out(self, targets):
        self.targets += targets
        for t in targets:
            assert all(abs(p) <= JOINT_LIMIT_DEG for p in t.positions_deg)
            assert all(0.0 <= v <= JOINT_SPEED_LIMIT_DEG_S for v in t.speeds_deg_s)

    def run(self, seconds: float, twist=None, rate_hz: float = 20.0, dt: float = 0.01,
            arrive: bool = True) -> None:
        """Advance time; send ``twist`` (linear.x, angular.z) at rate_hz; servos arrive at once."""
        end = self.now + seconds
        next_cmd = self.now
        while self.now < end:
            if twist is not None and self.now >= next_cmd:
                self._out(self.drive.command(self.now, (twist[0], 0.0, 0.0), (0.0, 0.0, twist[1])))
                next_cmd += 1.0 / rate_hz
            self._out(self.drive.tick(self.now))
            self.planner.measure(self.now, self.pose)
            out = self.planner.tick(self.now)
            self._out(out)
            if out and arrive:
                self.pose = out[-1].positions_deg
            self.now += dt


def test_check_twist_takes_linear_x_and_angular_z():
    assert check_twist((0.01, 0.0, 0.0), (0.0, 0.0, -0.2)) == (0.01, -0.2)


@pytest.mark.parametrize('linear, angular', [
    ((math.nan, 0, 0), (0, 0, 0)), ((0, 0, 0), (0, 0, math.inf)), ((0, -math.inf, 0), (0, 0, 0)),
    ((1e300, 0, 0), (0, 0, 0)), ((0, 0, 0), (0, 0, -1e9)),
])
def test_check_twist_rejects_non_finite_and_absurd(linear, angular):
    with pytest.raises(DriveError) as err:
        check_twist(linear, angular)
    assert len(str(err.value)) <= MAX_REASON_CHARS and 'expected' in str(err.value)


def test_half_the_top_speed_halves_the_joint_speed():
    plan = plan_twist(MAP, TOP_M_S / 2, 0.0)
    assert plan.speed_deg_s == pytest.approx(JOINT_SPEED_LIMIT_DEG_S / 2)
    assert plan.speed_m_s == pytest.approx(TOP_M_S / 2)
    assert not plan.speed_clamped and not plan.curvature_clamped
    assert plan.top_speed_m_s == pytest.approx(TOP_M_S)


def test_above_the_top_speed_clamps_to_the_joint_limit():
    plan = plan_twist(MAP, 10 * TOP_M_S, 0.0)
    assert plan.speed_deg_s == JOINT_SPEED_LIMIT_DEG_S and plan.speed_m_s == pytest.approx(TOP_M_S)
    assert plan.speed_clamped


def test_a_lower_ceiling_is_never_exceeded():
    plan = plan_twist(MAP, TOP_M_S, 0.0, max_speed_deg_s=60.0)
    assert plan.speed_deg_s == 60.0 and plan.speed_clamped


def test_curvature_is_angular_over_linear_through_the_map():
    low, high = MAP.curvature_range_per_m()
    v = TOP_M_S / 2
    plan = plan_twist(MAP, v, 0.5 * high * v)
    expected, clamped = MAP.for_curvature(0.5 * high)
    assert plan.point == expected and not clamped and not plan.curvature_clamped
    assert plan.gait.poses_deg == MAP.steered_gait(expected.bias_deg).poses_deg
    right = plan_twist(MAP, v, 3 * low * v)
    assert right.curvature_clamped and right.curvature_per_m == pytest.approx(low)
    # The speed is the one of the steered gait: its cycle and its advance.
    assert right.speed_m_s == pytest.approx(
        right.point.advance_per_cycle_m / right.gait.cycle_time_s(right.speed_deg_s))


def test_joint_speed_for_a_gait_with_a_minimum_move_time():
    gait = serpenoid_gait(SerpenoidParams(frequency_hz=0.25))
    fastest = gait.cycle_time_s(JOINT_SPEED_LIMIT_DEG_S)
    for factor in (1.0, 1.5, 4.0):
        v = joint_speed_for_cycle_deg_s(gait, fastest * factor, JOINT_SPEED_LIMIT_DEG_S)
        assert MIN_SPEED_DEG_S <= v <= JOINT_SPEED_LIMIT_DEG_S
        assert gait.cycle_time_s(v) == pytest.approx(fastest * factor, rel=1e-6)
    assert joint_speed_for_cycle_deg_s(gait, 1e9, JOINT_SPEED_LIMIT_DEG_S) == MIN_SPEED_DEG_S


def test_a_forward_command_starts_the_gait_and_the_turn_takes_over_at_a_row_boundary():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    assert robot.drive.state is DriveState.DRIVING and robot.planner.phase is Phase.RUNNING
    straight = MAP.steered_gait(0.0)
    assert robot.targets[0].positions_deg == straight.poses_deg[0]
    seen = len(robot.targets)
    high = MAP.curvature_range_per_m()[1]
    robot.run(6.0, (TOP_M_S, high * TOP_M_S))
    left = MAP.steered_gait(MAP.for_curvature(high)[0].bias_deg)
    after = robot.targets[seen:]
    # The row under way when the turn came is finished; every later row is the left gait's
    # row that follows it.
    first_left = next(i for i, t in enumerate(after) if t.positions_deg in left.poses_deg)
    assert first_left <= 1
    prev = robot.targets[seen + first_left - 1]
    for t in after[first_left:]:
        assert t.positions_deg == left.pose_of_row(t.row)
        assert t.row == (prev.row + 1 if prev.row <= KHAN.rows_per_cycle else 2)
        prev = t


def test_zero_twist_holds_and_a_new_command_resumes_from_the_measured_pose():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    robot.run(0.2, (0.0, 0.0), arrive=False)
    assert robot.drive.state is DriveState.HELD_ZERO and robot.planner.phase is Phase.HELD
    holds = [t for t in robot.targets if t.hold]
    assert len(holds) == 1 and holds[0].from_measured
    n = len(robot.targets)
    robot.run(1.0, (0.0, 0.0))
    assert len(robot.targets) == n
    robot.run(0.1, (TOP_M_S, 0.0))
    resent = robot.targets[n]
    assert resent.from_measured and resent.row == holds[0].row and not resent.hold


def test_silence_for_the_timeout_holds():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    last_cmd = robot.now - 0.05
    robot.run(robot.drive.timeout_s - 0.1, arrive=False)
    assert robot.drive.state is DriveState.DRIVING
    robot.run(0.3, arrive=False)
    assert robot.drive.state is DriveState.HELD_TIMEOUT and robot.planner.phase is Phase.HELD
    status = robot.drive.status(robot.now)
    assert status.level is Level.OK and 'no cmd_vel' in status.message
    assert status.command_age_s > robot.drive.timeout_s
    assert last_cmd < robot.now
    n = len(robot.targets)
    robot.run(2.0)
    assert len(robot.targets) == n
    robot.run(0.1, (TOP_M_S, 0.0))
    assert robot.drive.state is DriveState.DRIVING and robot.targets[n].from_measured


def test_backwards_is_refused_once_per_episode():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    robot.drive.take_events()
    robot.run(1.0, (-TOP_M_S, 0.0), arrive=False)
    events = robot.drive.take_events()
    assert len(events) == 1 and events[0][0] is Level.WARN and 'backwards' in events[0][1]
    assert robot.planner.phase is Phase.HELD
    status = robot.drive.status(robot.now)
    assert status.state is DriveState.REFUSED_REVERSE and status.level is Level.WARN
    n = len(robot.targets)
    robot.run(1.0, (-TOP_M_S, 0.0))
    assert len(robot.targets) == n and robot.drive.take_events() == []
    robot.run(0.5, (TOP_M_S, 0.0))
    robot.run(0.5, (-TOP_M_S, 0.0))
    assert len(robot.drive.take_events()) == 1


def test_backwards_before_anything_moves_nothing():
    robot = Robot()
    robot.run(2.0, (-TOP_M_S, 0.3))
    assert robot.targets == [] and robot.planner.rows_published == 0


def test_turning_on_the_spot_is_refused():
    robot = Robot()
    robot.run(0.5, (0.0, 0.5))
    assert robot.targets == [] and robot.drive.state is DriveState.REFUSED_SPIN
    assert 'on the spot' in robot.drive.status(robot.now).message


def test_a_clamp_is_reported_and_logged_once():
    robot = Robot()
    robot.run(1.0, (5 * TOP_M_S, 100 * TOP_M_S))
    status = robot.drive.status(robot.now)
    assert status.level is Level.WARN and 'clamped' in status.message
    assert 'linear.x' in status.message and 'curvature' in status.message
    clamps = [e for e in robot.drive.take_events() if 'clamped' in e[1]]
    assert len(clamps) == 1
    robot.run(0.5, (TOP_M_S / 2, 0.0))
    assert robot.drive.status(robot.now).level is Level.OK


def test_gait_stop_hands_control_to_the_services_until_gait_start():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    _ok, _msg, hold = robot.planner.stop(robot.now)
    robot.drive.service_stop()
    n = len(robot.targets)
    robot.run(1.0, (TOP_M_S, 0.0))
    assert len(robot.targets) == n and robot.planner.phase is Phase.HELD
    assert robot.drive.status(robot.now).state is DriveState.STOPPED
    ok, message = robot.drive.service_start()
    assert ok and 'cmd_vel' in message
    robot.run(0.2, (TOP_M_S, 0.0))
    assert robot.planner.phase is Phase.RUNNING and len(robot.targets) > n


def test_a_planner_fault_is_not_undone_by_cmd_vel():
    robot = Robot(min_timeout_s=0.5, timeout_factor=1.0)
    robot.run(1.0, (TOP_M_S, 0.0))
    robot.run(3.0, (TOP_M_S, 0.0), arrive=False)   # the servos stop following
    assert robot.planner.phase is Phase.FAULTED
    assert robot.drive.state is DriveState.STOPPED
    assert any('gait/start' in text for _, text in robot.drive.take_events())
    robot.drive.service_start()
    robot.run(0.2, (TOP_M_S, 0.0))
    assert robot.planner.phase is Phase.RUNNING


def test_bad_settings_are_refused():
    planner = GaitPlanner(KHAN, autostart=False)
    with pytest.raises(DriveError):
        Drive(planner, MAP, timeout_s=0.0)
    drive = Drive(planner, MAP)
    with pytest.raises(DriveError):
        drive.configure(max_speed_deg_s=JOINT_SPEED_LIMIT_DEG_S + 1)
    assert drive.max_speed_deg_s == JOINT_SPEED_LIMIT_DEG_S


def test_a_rejected_twist_is_counted_with_a_capped_reason():
    robot = Robot()
    with pytest.raises(DriveError):
        robot.drive.command(0.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    robot.drive.reject('x' * 10_000)
    status = robot.drive.status(0.0)
    assert status.rejected == 2 and len(status.last_reject) <= MAX_REASON_CHARS + 40
    assert status.commands == 0
    assert MAX_ABS_LINEAR_M_S > 10 * TOP_M_S


def test_scripted_drive_from_the_shipped_map_is_never_clamped():
    from snake_gait.drive_demo import scripted_drive
    from snake_gait.steering import steering_map_for
    steering = steering_map_for(KHAN)
    assert steering is not None
    segments = scripted_drive(steering, cycles=2.0)
    assert [s.name for s in segments] == ['straight', 'left', 'right', 'stop']
    assert segments[1].angular_z_rad_s > 0 > segments[2].angular_z_rad_s
    assert segments[-1].linear_x_m_s == 0.0 and segments[-1].angular_z_rad_s == 0.0
    for seg in segments[:3]:
        plan = plan_twist(steering, seg.linear_x_m_s, seg.angular_z_rad_s)
        assert not plan.speed_clamped and not plan.curvature_clamped, seg
        assert seg.duration_s == pytest.approx(2.0 * plan.gait.cycle_time_s(plan.speed_deg_s))
        assert all(abs(a) <= JOINT_LIMIT_DEG for row in plan.gait.poses_deg for a in row)


def test_the_shipped_map_drives_the_planner_within_the_limits():
    from snake_gait.steering import steering_map_for
    steering = steering_map_for(KHAN)
    low, high = steering.curvature_range_per_m()
    robot = Robot(steering=steering)
    for curvature in (0.0, high, 2 * low, 0.3 * high):
        robot.run(4.0, (0.02, curvature * 0.02))   # Robot checks every target's limits
    assert robot.planner.rows_published > 10


def test_a_denormal_speed_is_zero_and_holds_instead_of_creeping():
    robot = Robot()
    robot.run(0.5, (5e-324, 0.0))
    assert robot.drive.state is DriveState.HELD_ZERO and robot.targets == []
    robot.run(0.5, (TOP_M_S, 1e-9))             # a denormal turn is no turn either
    assert robot.drive.status(robot.now).plan.requested_curvature_per_m == 0.0


def test_commands_alternating_faster_than_anyone_steers_are_a_warning_logged_once():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    robot.drive.take_events()
    assert robot.drive.status(robot.now).level is Level.OK
    for k in range(24):                          # two publishers: 0.02 m/s and 0, 12 a second each
        robot.run(1.0 / 24, (0.02 if k % 2 else 0.0, 0.0), rate_hz=1000.0)
    status = robot.drive.status(robot.now)
    assert status.level is Level.WARN and 'cmd_vel alternates' in status.message
    assert '0.02' in status.message and 'two publishers' in status.message
    assert [t for _, t in robot.drive.take_events() if 'alternates' in t] != []
    robot.run(0.4, (0.02, 0.0))                 # one publisher again
    for _ in range(10):
        robot.run(0.4, (0.02, 0.0))
    assert 'alternates' not in robot.drive.status(robot.now).message
    assert not [t for _, t in robot.drive.take_events() if 'alternates' in t]


def test_after_lost_feedback_the_hold_reason_says_gait_start_resumes():
    robot = Robot()
    robot.run(1.0, (TOP_M_S, 0.0))
    t = robot.now
    while robot.planner.phase is Phase.RUNNING and robot.now < t + 10.0:   # joint_states stop
        robot.drive.command(robot.now, (TOP_M_S, 0.0, 0.0), (0.0, 0.0, 0.0))
        robot.drive.tick(robot.now)
        robot.planner.tick(robot.now)
        robot.now += 0.01
    robot.run(0.3, (TOP_M_S, 0.0))               # feedback back, cmd_vel still coming
    assert robot.drive.state is DriveState.STOPPED and robot.planner.phase is Phase.HELD
    status = robot.drive.status(robot.now)
    assert status.level is Level.WARN and 'feedback lost' in status.message
    assert 'joint_states are back' in status.message and 'ignored until gait/start' in status.message
    robot.drive.service_start()
    robot.run(0.2, (TOP_M_S, 0.0))
    assert robot.planner.phase is Phase.RUNNING
