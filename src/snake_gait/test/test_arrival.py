"""Move supervision without the planner: done, predicted, late, feedback lost, timeouts."""

import math

import pytest

from snake_gait import arrival
from snake_gait.arrival import Verdict
from snake_gait.errors import PlannerError
from snake_gait.feedback import MAX_SERVO_CONFIG_CHARS, Feedback, command_wire_s
from snake_gait.move import Move
from snake_gait.planner_types import PlannerConfig, Stepping, Target


def move_to(goal, speeds=(50.0, 50.0), move_time_s=0.4, published_s=0.0, start=(0.0, 0.0)):
    target = Target(seq=1, gait='g', cycle=1, row=2, positions_deg=goal, speeds_deg_s=speeds,
                    move_time_s=move_time_s)
    return Move(target=target, published_s=published_s, start_deg=start, deadline_s=0.5,
                timeout_from_s=published_s, joints_tracked=(0, 1))


def fed(*reports, max_age_s=0.5):
    """Feedback that recorded (time s, pose deg) reports in order."""
    fb = Feedback()
    for at_s, pose in reports:
        fb.record(at_s, pose, max_age_s)
    return fb


def test_timed_move_is_done_at_its_deadline_only():
    cfg = PlannerConfig(stepping=Stepping.TIMED)
    move = move_to((20.0, 20.0))
    assert arrival.judge(cfg, Feedback(), move, 0.49) is Verdict.GOING
    assert arrival.judge(cfg, Feedback(), move, 0.5) is Verdict.ARRIVED


def test_closed_loop_arrives_within_tolerance_and_is_late_only_with_fresh_feedback():
    cfg = PlannerConfig(tolerance_deg=2.0, timeout_factor=2.0, min_timeout_s=0.1,
                        feedback_max_age_s=0.5, predict_arrival=False)
    move = move_to((20.0, 20.0))
    assert arrival.timeout_s(cfg, move) == pytest.approx(0.8)
    assert arrival.judge(cfg, fed((0.1, (19.0, 21.5))), move, 0.2) is Verdict.ARRIVED
    off = fed((0.78, (19.0, 10.0)))
    assert arrival.judge(cfg, off, move, 0.79) is Verdict.GOING
    assert arrival.judge(cfg, off, move, 0.81) is Verdict.LATE
    assert arrival.fault_reason(cfg, off, move) == (
        'row 2 (cycle 1) not reached within 0.80 s (tolerance 2°); worst joint_2 is 10.0° off')
    # Stale feedback: blind, so never late (the planner holds on lost feedback instead).
    assert arrival.judge(cfg, fed((0.1, (19.0, 10.0))), move, 0.9) is Verdict.GOING


def test_prediction_sends_the_next_row_the_latency_and_the_wire_time_before_the_end():
    cfg = PlannerConfig(tolerance_deg=1.0, feedback_max_age_s=0.5, target_latency_s=0.015,
                        command_wire_s=0.005)
    move = move_to((20.0, 20.0))
    fb = fed((0.30, (15.0, 15.0)), (0.34, (17.0, 17.0)))
    arrival.observe(cfg, fb, move, 0.34, (17.0, 17.0))
    # 3° left at 50 °/s: the end at 0.40 s, the send 0.015 + 0.005 s before it.
    assert move.predicted_end_s == pytest.approx(0.40)
    assert arrival.predicted_send_s(cfg, move) == pytest.approx(0.38)
    assert arrival.next_check_s(cfg, fb, move) == pytest.approx(0.38)
    assert arrival.judge(cfg, fb, move, 0.37) is Verdict.GOING
    assert arrival.judge(cfg, fb, move, 0.381) is Verdict.PREDICTED
    assert set(move.arrival_estimates_s) == {0, 1}


def test_a_joint_that_does_not_keep_up_gives_no_prediction():
    cfg = PlannerConfig(tolerance_deg=1.0, feedback_max_age_s=0.5)
    move = move_to((20.0, 20.0))
    fb = fed((0.30, (15.0, 15.0)), (0.34, (17.0, 15.1)))
    arrival.observe(cfg, fb, move, 0.34, (17.0, 15.1))
    assert move.predicted_end_s is None
    assert arrival.judge(cfg, fb, move, 0.39) is Verdict.GOING


def test_feedback_is_lost_on_the_second_stale_check_in_closed_loop_only():
    cfg = PlannerConfig(feedback_max_age_s=0.2)
    move = move_to((20.0, 20.0))
    fb = fed((0.1, (5.0, 5.0)))
    assert arrival.feedback_lost(cfg, fb, move, 0.2) == ''
    assert arrival.feedback_lost(cfg, fb, move, 0.4) == ''
    assert arrival.feedback_lost(cfg, fb, move, 0.45).startswith(
        'feedback lost: no joint_states for more than 0.2 s during row 2 (cycle 1)')
    timed = PlannerConfig(stepping=Stepping.TIMED, feedback_max_age_s=0.2)
    assert arrival.feedback_lost(timed, fed((0.1, (5.0, 5.0))), move, 0.9) == ''


def test_the_wire_time_of_the_first_command_comes_from_servo_config():
    # 4 bytes of 10 bits at 115200 baud, as the driver writes it (an SC16A frame).
    assert command_wire_s('{"board": "sc16a", "first_command_wire_s": 0.000347}') == 0.000347
    assert command_wire_s('{"board": "sc16a", "baudrate": 9600}') is None   # an older driver
    for text, why in (('[1]', 'expected an object'), ('{', 'not JSON'),
                      ('{"first_command_wire_s": -1}', 'expected 0..0.05 s'),
                      ('{"first_command_wire_s": true}', 'expected 0..0.05 s'),
                      ('{"first_command_wire_s": "4 ms"}', 'expected 0..0.05 s'),
                      (' ' * (MAX_SERVO_CONFIG_CHARS + 1), 'expected at most'),
                      ('[' * 10_000, 'nested too deep')):
        with pytest.raises(PlannerError, match=why):
            command_wire_s(text)


def test_the_planner_refuses_a_latency_or_wire_time_out_of_range():
    for name in ('target_latency_s', 'command_wire_s'):
        for bad in (-0.001, 0.051, math.nan):
            with pytest.raises(PlannerError, match=name):
                PlannerConfig(**{name: bad}).validated()
    assert arrival.lead_s(PlannerConfig(target_latency_s=0.001, command_wire_s=0.004)) == (
        pytest.approx(0.005))
