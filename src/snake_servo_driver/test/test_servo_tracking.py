"""MoveTracker.estimate_deg: a report moved on by its move plan to a later time (joint_states)."""

import itertools

import pytest

from snake_servo_driver.sc16a import arrival as sync
from snake_servo_driver.sc16a.calibration import joint_calibration
from snake_servo_driver.sc16a.tracking import Measurement, MoveTracker, TRUST_PLAN_DEG
from snake_servo_driver.sim.sc16a_board import BoardModel

# Rows 1 and 2 of the paper's Table 1 (degrees).
TABLE_1 = [(-45, 45, -45, 45), (-3, 19, -30, 38)]
CAL = joint_calibration('servo')


def goals(start, target, max_speed=95.0):
    """The planner's ideal move (Table 5): the largest |Δθ| at max_speed, the rest proportional."""
    deltas = [abs(b - a) for a, b in zip(start, target)]
    return [sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, target[k], start[k], max_speed * deltas[k] / max(deltas))
            for k in range(4)]


def _moved():
    """Row 1 -> row 2 of Table 1 planned at 9600 baud, on a board model and in a tracker (t0 = 0)."""
    a, b = TABLE_1[0], TABLE_1[1]
    m = BoardModel(baud=9600)
    for ch, x in enumerate(a, 1):
        m.servo(ch).angle0_deg = x
    plan = sync.plan_synchronised(goals(a, b), 9600, itertools.cycle([1, 2, 3, 4]))
    m.feed(plan.burst, 0.0)
    for t, frame in plan.followups:
        m.advance(t)
        m.feed(frame, t)
    m.advance(100.0)
    tracker = MoveTracker()
    tracker.moved(plan, 0.0, {f'joint_{k + 1}': x for k, x in enumerate(b)}, 0.0)
    return plan, m, tracker


def _report(angle_deg, t_sample, late_s=0.0, read_late_s=0.0):
    """A report of a request done at t_sample, answered up to late_s later (t_latest); the
    core's best estimate has the board read it read_late_s after t_sample (t_read)."""
    return Measurement(0, angle_deg, t_sample + 0.003 + late_s, t_sample, t_sample + late_s,
                       t_sample + read_late_s)


@pytest.mark.parametrize('joint', [1, 2, 3, 4])
def test_a_report_read_mid_move_is_moved_on_to_where_the_servo_is_later(joint):
    plan, m, tracker = _moved()
    name = f'joint_{joint}'
    t_sample = 0.5 * plan.move_s
    for t in (t_sample + 0.01, t_sample + 0.036, plan.move_s - 0.002, plan.move_s + 0.05):
        got = tracker.estimate_deg(name, _report(m.servos[joint].angle_at(t_sample), t_sample), t)
        assert got == pytest.approx(m.servos[joint].angle_at(t), abs=1e-6)
    # The raw report lags a moving servo by speed × age: the estimate is what removes it.
    assert abs(m.servos[joint].angle_at(t_sample + 0.036) - m.servos[joint].angle_at(t_sample)) > 0.5


@pytest.mark.parametrize('joint', [1, 2, 3, 4])
def test_a_report_the_board_read_late_is_moved_on_from_when_it_read_it(joint):
    plan, m, tracker = _moved()
    name = f'joint_{joint}'
    servo = m.servos[joint]
    direction = 1 if TABLE_1[1][joint - 1] > TABLE_1[0][joint - 1] else -1
    t_sample, late = 0.5 * plan.move_s, 0.005
    t = t_sample + 0.02
    # The board read the servo 5 ms after the request's last byte (and answered as late):
    # counted from t_read, the estimate is exact.
    read_late = _report(servo.angle_at(t_sample + late), t_sample, late, late)
    assert tracker.estimate_deg(name, read_late, t) == pytest.approx(servo.angle_at(t), abs=1e-6)
    # Counted from the request's time instead, it would lead the servo by the plan's run
    # over those 5 ms (the planner would then send the next row early).
    lead = (tracker.estimate_deg(name, _report(servo.angle_at(t_sample + late), t_sample, late), t)
            - servo.angle_at(t)) * direction
    assert lead == pytest.approx((servo.angle_at(t_sample + late) - servo.angle_at(t_sample)) * direction,
                                 abs=1e-6)
    assert lead > 0.0


def test_t_read_stays_inside_the_interval_the_board_can_have_read_in():
    assert Measurement(0, 1.0, 2.0, 1.0, 1.5, 9.0).t_read == 1.5
    assert Measurement(0, 1.0, 2.0, 1.0, 1.5, 0.0).t_read == 1.0
    assert Measurement(0, 1.0, 2.0, 1.0, 1.5).t_read == 1.0


def test_a_servo_off_its_plan_is_shown_where_it_was_read():
    plan, m, tracker = _moved()
    t_sample = 0.5 * plan.move_s
    planned = m.servos[1].angle_at(t_sample)
    blocked = planned - (TRUST_PLAN_DEG + 0.5) * (1 if TABLE_1[1][0] > TABLE_1[0][0] else -1)
    assert tracker.estimate_deg('joint_1', _report(blocked, t_sample), t_sample + 0.03) == blocked


def test_a_servo_that_stops_short_gains_only_the_plans_remaining_run():
    plan, m, tracker = _moved()
    # Read 1.5° short of the plan 10 ms before the planned end, estimated 30 ms later: it
    # gains the plan's last 10 ms and no more, so it still shows short of the target.
    t_sample = plan.move_s - 0.010
    short = m.servos[1].angle_at(t_sample) - 1.5 * (1 if TABLE_1[1][0] > TABLE_1[0][0] else -1)
    got = tracker.estimate_deg('joint_1', _report(short, t_sample), t_sample + 0.030)
    assert got == pytest.approx(short + m.servos[1].angle_at(100.0) - m.servos[1].angle_at(t_sample), abs=1e-6)
    assert abs(got - CAL.angle_deg(CAL.position_value(TABLE_1[1][0]))) == pytest.approx(1.5, abs=1e-6)
    # Read after the plan ended: shown as read.
    late = _report(short, plan.move_s + 0.01)
    assert tracker.estimate_deg('joint_1', late, plan.move_s + 0.04) == short


def test_without_a_plan_or_for_an_earlier_time_the_report_is_unchanged():
    tracker = MoveTracker()
    assert tracker.estimate_deg('joint_1', _report(12.5, 1.0), 1.03) == 12.5
    plan, m, tracker = _moved()
    r = _report(m.servos[2].angle_at(0.2), 0.2)
    assert tracker.estimate_deg('joint_2', r, 0.19) == r.angle_deg
    tracker.forget('joint_2')     # a confirmed jump: the plan no longer says where it is
    assert tracker.estimate_deg('joint_2', r, 0.25) == r.angle_deg


def test_a_report_that_arrives_a_round_after_the_board_read_it_still_trusts_the_plan():
    # Joint 1 runs at 95 °/s; read mid-move, the report arrives 25 ms later (a poll round at
    # 9600 baud is read once, after its last reply): 2.4° behind the plan at its arrival,
    # on the plan at its read. The next move starts from the plan, not from the old report.
    plan, m, tracker = _moved()
    servo = m.servos[1]
    t_read = 0.5 * plan.move_s
    arrived = t_read + 0.025
    report = Measurement(0, servo.angle_at(t_read), arrived, t_read, arrived - 0.003)
    assert abs(servo.angle_at(arrived) - report.angle_deg) > TRUST_PLAN_DEG
    start, later = tracker.start_angle_deg('joint_1', arrived, report, stale_after_s=0.5)
    assert start == pytest.approx(servo.angle_at(arrived), abs=1e-6)
    assert later is not None
