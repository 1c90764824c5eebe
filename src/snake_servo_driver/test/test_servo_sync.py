"""Arrival synchronisation on the board model for every move of the paper's Table 1 gait."""

import itertools

import pytest

from snake_servo_driver import protocol, sync
from snake_servo_driver.board_model import BoardModel
from snake_servo_driver.calibration import joint_calibration

# Paper Table 1 (degrees); row 7 repeats row 1.
TABLE_1 = [(-45, 45, -45, 45), (-3, 19, -30, 38), (35, -25, 13, 3), (45, -45, 45, -45),
           (1, -17, 28, -37), (-36, 27, -16, 0), (-45, 45, -45, 45)]
CAL = joint_calibration('servo')
MOVES = list(zip(TABLE_1, TABLE_1[1:]))


def goals(start, target, max_speed=95.0):
    """The planner's ideal move (Table 5): the largest |Δθ| at max_speed, the rest proportional."""
    deltas = [abs(b - a) for a, b in zip(start, target)]
    return [sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, target[k], start[k], max_speed * deltas[k] / max(deltas))
            for k in range(4)]


def run_on_board(plan, start, baud):
    """Feed the plan's bytes to a board model whose servos sit at ``start``; arrival per channel."""
    m = BoardModel(baud=baud)
    for ch, a in enumerate(start, 1):
        m.servo(ch).angle0_deg = a
    m.feed(plan.burst, 0.0)
    for t, frame in plan.followups:
        m.advance(t)
        m.feed(frame, t)
    m.advance(10.0)
    final = {mv.channel: mv for mv in m.moves}   # the last move of each servo
    assert all(m.servos[ch].angle_at(10.0) == pytest.approx(CAL.angle_deg(final[ch].position)) for ch in final)
    return {ch: mv.t_arrival for ch, mv in final.items()}, m


@pytest.mark.parametrize('fillers', [sync.MAX_OFFSET_BYTES, 0])
@pytest.mark.parametrize('baud', [9600, 115200])
@pytest.mark.parametrize('move', range(6))
def test_synchronised_arrivals_beat_the_paper_by_four(move, baud, fillers):
    start, target = MOVES[move]
    g = goals(start, target)
    paper = sync.plan_paper(g, baud)
    ours = sync.plan_synchronised(g, baud, itertools.cycle([1, 2, 3, 4]), max_filler_bytes=fillers)
    if fillers == 0:
        assert len(ours.burst) == 16
    paper_arr, _ = run_on_board(paper, start, baud)
    ours_arr, board = run_on_board(ours, start, baud)
    moving = [k + 1 for k in range(4) if start[k] != target[k]]
    paper_spread = max(paper_arr[c] for c in moving) - min(paper_arr[c] for c in moving)
    ours_spread = max(ours_arr[c] for c in moving) - min(ours_arr[c] for c in moving)
    # The board model measures what the plan predicts.
    assert ours_spread == pytest.approx(ours.spread_s, abs=1e-9)
    assert max(ours_arr.values()) == pytest.approx(ours.move_s, abs=1e-9)
    assert paper_spread == pytest.approx(paper.spread_s, abs=1e-9)
    assert ours_spread <= paper_spread / 4
    assert ours.move_s <= 1.03 * ours.ideal_s
    # Every frame the board saw is a valid target frame, never speed 0.
    assert board.errors() == {'garbage_bytes': 0, 'resyncs': 0, 'invalid': 0}
    for _, f in board.frames:
        assert 1 <= f.speed <= 63
        assert f.position == CAL.position_value(target[f.channel - 1])


def test_paper_plan_is_table_5_rounded_and_back_to_back():
    g = goals(*MOVES[0])
    p = sync.plan_paper(g, 9600)
    assert [f.speed for f in p.frames] == [CAL.speed_value(v) for v in (95, 95 * 26 / 42, 95 * 15 / 42, 95 * 7 / 42)]
    assert [f.start_s for f in p.frames] == pytest.approx([0, 4 / 960, 8 / 960, 12 / 960])
    assert p.burst == b''.join(protocol.encode_position(f.channel, f.position, f.speed) for f in p.frames)
    # The paper's spread on this move is the ~15 ms rounding plus up to 12.5 ms of wire.
    assert 0.005 < p.spread_s < 0.03


def test_unknown_start_falls_back_to_the_paper_plan():
    g = [sync.JointGoal(f'joint_{k}', k, CAL, 10.0, None, 50.0) for k in range(1, 5)]
    p = sync.plan_synchronised(g, 9600, itertools.cycle([1]))
    assert p.mode == 'paper' and p.spread_s is None and len(p.burst) == 16


def test_joint_already_there_goes_last_and_plan_is_valid():
    g = [sync.JointGoal('joint_1', 1, CAL, 30.0, 0.0, 95.0), sync.JointGoal('joint_2', 2, CAL, 5.0, 5.0, 0.0)]
    p = sync.plan_synchronised(g, 9600, itertools.cycle([1, 2]))
    assert [f.name for f in p.frames] == ['joint_1', 'joint_2']
    assert not p.frames[1].moving and p.spread_s == 0.0
    assert all(1 <= f.speed <= 63 for f in p.frames)


def test_velocity_faster_than_the_servo_is_capped_at_speed_63():
    g = [sync.JointGoal('joint_1', 1, CAL, 45.0, -45.0, 500.0)]
    p = sync.plan_synchronised(g, 9600, itertools.cycle([1]))
    assert p.frames[0].speed == 63 and p.ideal_s == pytest.approx(90 / 95)
