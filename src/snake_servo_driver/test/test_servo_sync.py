"""Arrival synchronisation on the board model for every move of the paper's Table 1 gait."""

import itertools

import pytest

from snake_servo_driver.common import wire
from snake_servo_driver.sc16a import arrival as sync
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sc16a.calibration import joint_calibration
from snake_servo_driver.sim.sc16a_board import BoardModel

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
    m.advance(100.0)
    final = {mv.channel: mv for mv in m.moves}   # the last move of each servo
    assert all(m.servos[ch].angle_at(100.0) == pytest.approx(CAL.angle_deg(final[ch].position)) for ch in final)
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


def test_joint_too_slow_to_wait_gets_a_held_back_frame():
    # 3° in the 2.37 s that joint_4's 38° at 16 °/s takes needs 1.3 °/s, below Table 3's 2 °/s.
    start, target = (0, 0, 0, 0), (-3, 19, -30, 38)
    g = [sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, target[k], start[k], v)
         for k, v in enumerate((95, 59, 34, 16))]
    plan = sync.plan_synchronised(g, 9600, itertools.cycle([1, 2, 3, 4]))
    held = [f for f in plan.frames if f.name == 'joint_1'][0]
    assert held.speed == 1 and held.start_s > 0.5
    assert any(frame[0] == 0x41 for _, frame in plan.followups)
    assert 0x41 not in plan.burst
    arrivals, _ = run_on_board(plan, start, 9600)
    assert max(arrivals.values()) - min(arrivals.values()) < 1e-6
    assert max(arrivals.values()) <= 1.03 * plan.ideal_s


@pytest.mark.parametrize('fillers', [0, sync.MAX_OFFSET_BYTES])
@pytest.mark.parametrize('baud', [9600, 115200])
def test_random_moves_plan_matches_board_and_never_loses_to_the_paper(baud, fillers):
    import random
    rng = random.Random(baud + fillers)
    for _ in range(60):
        start = tuple(round(rng.uniform(-45, 45), 1) for _ in range(4))
        target = tuple(round(rng.uniform(-45, 45), 1) for _ in range(4))
        speeds = tuple(rng.uniform(0, 120) for _ in range(4))
        g = [sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, target[k], CAL.angle_deg(CAL.position_value(start[k])),
                            speeds[k]) for k in range(4)]
        ours = sync.plan_synchronised(g, baud, itertools.cycle([1, 2, 3, 4]), max_filler_bytes=fillers)
        paper = sync.plan_paper(g, baud)
        arrivals, board = run_on_board(ours, [x.start_deg for x in g], baud)
        moving = [f.channel for f in ours.frames if f.moving]
        if moving:
            spread = max(arrivals[c] for c in moving) - min(arrivals[c] for c in moving)
            assert spread == pytest.approx(ours.spread_s, abs=1e-9), (start, target, speeds)
            assert ours.spread_s <= paper.spread_s + 1e-3, (start, target, speeds)
        assert board.errors() == {'garbage_bytes': 0, 'resyncs': 0, 'invalid': 0}
        assert all(1 <= f.speed <= 63 for _, f in board.frames)
        assert {f.channel: f.position for _, f in board.frames} == {
            k + 1: CAL.position_value(target[k]) for k in range(4)}


def test_next_move_planned_mid_move_from_the_previous_plan():
    # The gait steps on once every joint is within 2°: the next move starts while joints
    # still finish; PlannedFrame.angle_at says where they are, as the board model has them.
    m = BoardModel(baud=9600)
    a, b, c = TABLE_1[0], TABLE_1[1], TABLE_1[2]
    for ch, x in enumerate(a, 1):
        m.servo(ch).angle0_deg = x
    first = sync.plan_synchronised(goals(a, b), 9600, itertools.cycle([1, 2, 3, 4]))
    m.feed(first.burst, 0.0)
    pending = list(first.followups)
    t_next = first.move_s - 0.015        # 15 ms before the planned arrival
    for t, frame in pending:
        if t < t_next:
            m.advance(t)
            m.feed(frame, t)
    m.advance(t_next)
    by_name = {f.name: f for f in first.frames}
    starts = [by_name[f'joint_{k}'].angle_at(t_next) for k in range(1, 5)]
    assert starts == pytest.approx([m.servos[k].angle_at(t_next) for k in range(1, 5)], abs=1e-9)
    assert any(abs(s - CAL.angle_deg(CAL.position_value(x))) > 0.3 for s, x in zip(starts, b))
    d = [abs(y - x) for x, y in zip(starts, c)]
    # They keep moving until their new frames land: the plan asks where they will be then.
    g = [sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, c[k], starts[k], 95 * d[k] / max(d),
                        (lambda dt, f=by_name[f'joint_{k + 1}']: f.angle_at(t_next + dt, switch_cutoff=t_next)))
         for k in range(4)]
    second = sync.plan_synchronised(g, 9600, itertools.cycle([1, 2, 3, 4]))
    n = len(m.moves)
    m.feed(second.burst, t_next)
    for t, frame in second.followups:
        m.advance(t_next + t)
        m.feed(frame, t_next + t)
    m.advance(100.0)
    last = {mv.channel: mv for mv in list(m.moves)[n:]}
    arrivals = [last[k].t_arrival - t_next for k in range(1, 5)]
    assert max(arrivals) - min(arrivals) == pytest.approx(second.spread_s, abs=1e-9)
    assert second.spread_s < 1e-3


def _moving_goals(rng, fillers_ok=True):
    """A random move started while every joint still runs toward its previous target."""
    prev = [rng.uniform(-45, 45) for _ in range(4)]
    start = [p + rng.choice((-1, 1)) * rng.uniform(0.0, 2.0) for p in prev]
    target = [rng.uniform(-45, 45) for _ in range(4)]
    d = [abs(b - a) for a, b in zip(start, target)]
    speeds = [rng.uniform(10, 95) for _ in range(4)]
    from snake_servo_driver.sc16a import motion
    return [sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, target[k], start[k], 95 * d[k] / max(d),
                           (lambda t, s=start[k], e=prev[k], v=speeds[k]: motion.toward(s, e, v * t)))
            for k in range(4)]


def _three_pass_reference(goals_, baud, channels, fillers=0):
    """plan_synchronised as it was before the first plan was skipped (no cache)."""
    from dataclasses import replace
    plan = sync._plan_once(goals_, baud, channels, 0.03, fillers)
    for _ in range(2):
        done = {f.name: f.done_s for f in plan.frames}
        plan = sync._plan_once([replace(g, start_deg=g.start_at(done[g.name])) for g in goals_],
                               baud, channels, 0.03, fillers)
        if {f.name: f.done_s for f in plan.frames} == done:
            break
    return plan


@pytest.mark.parametrize('baud', [9600, 115200])
def test_plan_of_a_moving_start_equals_the_three_pass_plan(baud):
    import random
    rng = random.Random(baud)
    same = held = 0
    for _ in range(150):
        g = _moving_goals(rng)
        ref = _three_pass_reference(g, baud, itertools.cycle([1, 2, 3, 4]))
        ours = sync.plan_synchronised(g, baud, itertools.cycle([1, 2, 3, 4]), cache=None)
        if ours == ref:
            same += 1
        else:
            # Only where the plan from the current angles holds a frame back (its landing
            # times are then not the back-to-back ones the shortcut assumes).
            first = sync._plan_once(g, baud, itertools.cycle([1, 2, 3, 4]), 0.03, 0)
            assert first.request_channels or any(f.start_s >= len(first.burst) * wire.byte_time_s(baud)
                                                 for f in first.frames)
            held += 1
    assert same >= 140, (same, held)


@pytest.mark.parametrize('fillers', [0, sync.MAX_OFFSET_BYTES])
@pytest.mark.parametrize('baud', [9600, 115200])
def test_cached_plan_is_byte_identical_to_planning_again(baud, fillers):
    import random
    rng = random.Random(7 * baud + fillers)
    cache = sync.PlanCache(maxsize=128)
    moves = [goals(a, b) for a, b in MOVES] + [_moving_goals(rng) for _ in range(20)]
    moves += [[sync.JointGoal(f'joint_{k + 1}', k + 1, CAL, rng.uniform(-45, 45), CAL.angle_deg(rng.randrange(420, 1203)),
                              rng.uniform(0, 120)) for k in range(4)] for _ in range(40)]
    for rep in range(3):
        for g in moves:
            ch_cached, ch_plain = itertools.cycle([1, 2, 3, 4]), itertools.cycle([1, 2, 3, 4])
            cached = sync.plan_synchronised(g, baud, ch_cached, max_filler_bytes=fillers, cache=cache)
            plain = sync.plan_synchronised(g, baud, ch_plain, max_filler_bytes=fillers, cache=None)
            assert cached.burst == plain.burst and cached.followups == plain.followups
            assert cached == plain
            # A hit draws no request channels that planning again would have drawn.
            assert next(ch_cached) == next(ch_plain)
    assert cache.hits > 0 and len(cache) <= 128
    if fillers == 0:
        assert cache.hits >= 2 * cache.misses // 3


def test_plan_cache_is_bounded_and_keeps_the_recent_plans():
    cache = sync.PlanCache(maxsize=4)
    moves = [goals(a, b) for a, b in MOVES]
    for g in moves:
        sync.plan_synchronised(g, 9600, itertools.cycle([1]), cache=cache)
    assert len(cache) == 4 and cache.misses == 6 and cache.hits == 0
    sync.plan_synchronised(moves[-1], 9600, itertools.cycle([1]), cache=cache)
    assert cache.hits == 1
    sync.plan_synchronised(moves[0], 9600, itertools.cycle([1]), cache=cache)   # dropped: planned again
    assert cache.misses == 7
    # Another calibration object with the same id could not be told apart by the key alone.
    other = joint_calibration('servo', speed_pairs=((2.0, 1.0), (95.0, 63.0)))
    g2 = [replace_cal(x, other) for x in moves[-1]]
    p2 = sync.plan_synchronised(g2, 9600, itertools.cycle([1]), cache=cache)
    assert p2 == sync.plan_synchronised(g2, 9600, itertools.cycle([1]), cache=None)


def replace_cal(goal, cal):
    """The goal with another calibration."""
    from dataclasses import replace
    return replace(goal, calibration=cal)
