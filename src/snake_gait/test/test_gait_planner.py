"""The planner state machine without ROS: row order, timing, closed loop, control, switching."""

import pytest

from snake_gait.errors import PlannerError
from snake_gait.planner import GaitPlanner, Level, Phase, PlannerConfig, Stepping, report_time_s
from snake_gait.tables import (KHAN_TABLE_1_DEG, khan_gait, make_gait, move_time_s,
                               synchronised_speeds_deg_s)


def timed(**kw):
    return PlannerConfig(stepping=Stepping.TIMED, **kw)


def run_timed(planner, until_s=60.0, dt=0.01, start_s=0.0):
    """Tick a timed planner from start_s until it stops running; [(time, target)]."""
    out, t = [], start_s
    while planner.phase is Phase.RUNNING and t < until_s:
        out += [(t, x) for x in planner.tick(t)]
        t += dt
    return out


def test_timed_one_cycle_publishes_table_1_in_order_then_done():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    out = run_timed(planner)
    assert [x.positions_deg for _, x in out] == [tuple(r) for r in KHAN_TABLE_1_DEG]
    assert [(x.cycle, x.row) for _, x in out] == [(1, r) for r in range(1, 8)]
    assert planner.phase is Phase.DONE
    assert planner.cycles_done == 1 and planner.rows_published == 7


def test_timed_rows_are_spaced_by_their_move_time():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    out = run_timed(planner, dt=0.001)
    for (t0, a), (t1, b) in zip(out[1:], out[2:]):
        assert t1 - t0 == pytest.approx(a.move_time_s, abs=0.0015)
        assert b.move_time_s == pytest.approx(
            move_time_s([q - p for p, q in zip(a.positions_deg, b.positions_deg)], 95.0))


def test_first_row_without_pose_goes_at_max_speed_and_waits_the_worst_case():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    (first,) = planner.tick(0.0)
    assert first.speeds_deg_s == (95.0,) * 4 and first.move_time_s is None
    assert planner.tick(90.0 / 95.0 - 0.01) == []
    (second,) = planner.tick(90.0 / 95.0 + 0.001)
    assert second.row == 2


def test_first_row_from_measured_pose_is_synchronised():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    planner.measure(0.0, (0.0, 0.0, 0.0, 0.0))
    (first,) = planner.tick(0.0)
    assert first.from_measured and first.move_time_s == pytest.approx(45.0 / 95.0)
    assert first.speeds_deg_s == pytest.approx((95.0,) * 4)


def test_two_cycles_count_rows_and_cycles():
    planner = GaitPlanner(khan_gait(), timed(cycles=2))
    out = run_timed(planner)
    assert len(out) == 13 and planner.cycles_done == 2
    assert [x.row for _, x in out[7:]] == [2, 3, 4, 5, 6, 7]


def test_forever_keeps_going():
    planner = GaitPlanner(khan_gait(), timed(cycles=0))
    out = run_timed(planner, until_s=20.0)
    assert planner.phase is Phase.RUNNING and len(out) > 13


def follow(planner, t, pose=None):
    """Feed the last target back as measured (a perfect servo), then tick."""
    planner.measure(t, pose)
    return planner.tick(t)


def test_closed_loop_steps_on_feedback_not_on_time():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1))
    assert planner.tick(0.0) == []              # no pose yet: row 1 waits
    assert planner.status(0.0).level is Level.WARN
    assert planner.status(0.0).message == 'no joint_states yet'
    assert planner.tick(100.0) == []            # no feedback: wait, never fault
    assert planner.phase is Phase.RUNNING
    rows = []
    t = 100.0
    pose = (0.0, 0.0, 0.0, 0.0)
    while planner.phase is Phase.RUNNING:
        t += 0.05
        got = follow(planner, t, pose)
        for x in got:
            rows.append(x)
            pose = x.positions_deg
        assert len(rows) < 50
    assert [(x.cycle, x.row) for x in rows] == [(1, r) for r in range(1, 8)]
    # Row 1 from the pose measured; each later one from the row before, which the joints
    # were seen closing in on (here, a servo that jumps: the same pose).
    assert rows[0].from_measured and not any(x.from_measured for x in rows[1:])
    assert planner.phase is Phase.DONE and planner.rows_published == 7


def test_closed_loop_first_row_waits_for_feedback_then_goes_once_synchronised():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1))
    for t in (0.0, 0.1, 5.0):
        assert planner.tick(t) == []
    planner.measure(5.0, (0.0, 0.0, 0.0, 0.0))
    (first,) = planner.tick(5.0)
    assert first.row == 1 and first.from_measured
    assert first.move_time_s == pytest.approx(45.0 / 95.0)
    assert first.speeds_deg_s == pytest.approx((95.0,) * 4)
    # More feedback on the way to row 1 does not send it again.
    for t, f in ((5.1, 0.2), (5.2, 0.4)):
        planner.measure(t, tuple(f * v for v in KHAN_TABLE_1_DEG[0]))
        assert planner.tick(t) == []
    assert planner.rows_published == 1


def test_closed_loop_first_row_waits_while_feedback_is_stale():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1, feedback_max_age_s=0.5))
    planner.measure(0.0, (0.0, 0.0, 0.0, 0.0))
    assert planner.tick(2.0) == [] and planner.phase is Phase.RUNNING
    assert 'stale' in planner.status(2.0).message
    planner.measure(3.0, (1.0, 0.0, 0.0, 0.0))
    (first,) = planner.tick(3.0)
    assert first.row == 1 and first.move_time_s == pytest.approx(46.0 / 95.0)


def test_closed_loop_within_tolerance_moves_on():
    # Without prediction the report within tolerance is what moves the gait on (with it, a
    # joint still moving holds the row until the predicted end: tested below).
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1, tolerance_deg=2.0,
                                                     predict_arrival=False))
    planner.measure(0.0, (0.0, 0.0, 0.0, 0.0))
    (first,) = planner.tick(0.0)
    assert first.row == 1
    planner.measure(0.1, tuple(v + 2.5 for v in KHAN_TABLE_1_DEG[0]))
    assert planner.tick(0.1) == []
    planner.measure(0.2, tuple(v + 1.9 for v in KHAN_TABLE_1_DEG[0]))
    (row2,) = planner.tick(0.2)
    assert row2.row == 2
    planner.measure(0.3, tuple(v - 2.1 for v in KHAN_TABLE_1_DEG[1]))
    assert planner.tick(0.3) == []
    planner.measure(0.4, tuple(v - 1.9 for v in KHAN_TABLE_1_DEG[1]))
    (row3,) = planner.tick(0.4)
    assert row3.row == 3


def test_closed_loop_speeds_come_from_measured_pose_when_the_joints_are_at_rest():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1))
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    measured = (-44.0, 44.0, -44.0, 44.0)
    (row2,) = follow(planner, 0.1, measured)
    delta = [g - m for g, m in zip(KHAN_TABLE_1_DEG[1], measured)]
    assert row2.move_time_s == pytest.approx(move_time_s(delta, 95.0))
    assert row2.speeds_deg_s[0] == pytest.approx(95.0)
    assert row2.speeds_deg_s[1] == pytest.approx(95.0 * 25.0 / 41.0)


def test_closed_loop_timeout_faults_and_holds():
    cfg = PlannerConfig(cycles=1, timeout_factor=2.0, min_timeout_s=0.1)
    planner = GaitPlanner(khan_gait(), cfg)
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    follow(planner, 0.01, KHAN_TABLE_1_DEG[0])   # row 2 out at 0.01, 0.442 s move
    assert planner.tick(0.01 + 2 * 0.4421 - 0.01) == []
    assert planner.phase is Phase.RUNNING
    planner.measure(0.9, KHAN_TABLE_1_DEG[0])
    assert planner.tick(0.01 + 2 * 0.4422 + 0.01) == []
    assert planner.phase is Phase.FAULTED
    status = planner.status(1.0)
    assert status.level is Level.ERROR and 'row 2' in status.message
    assert planner.tick(5.0) == []   # held
    planner.measure(5.0, KHAN_TABLE_1_DEG[0])
    ok, _ = planner.start(5.0)       # retry: the same row again
    assert ok
    (again,) = planner.tick(5.0)
    assert again.row == 2


def test_timed_mode_never_faults_without_feedback():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    run_timed(planner)
    assert planner.phase is Phase.DONE


def test_stop_holds_at_measured_pose_and_start_resumes_the_row():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1))
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    follow(planner, 0.1, KHAN_TABLE_1_DEG[0])           # row 2 under way
    mid = (-20.0, 30.0, -37.0, 41.0)
    planner.measure(0.2, mid)
    ok, _, hold = planner.stop(0.2)
    assert ok and hold is not None and hold.hold and hold.positions_deg == mid
    assert planner.phase is Phase.HELD
    assert planner.tick(10.0) == []
    planner.measure(10.0, mid)
    ok, _ = planner.start(10.0)
    (resumed,) = planner.tick(10.0)
    assert resumed.row == 2 and resumed.from_measured
    assert resumed.move_time_s == pytest.approx(17.0 / 95.0)
    assert planner.rows_published == 2


def test_step_does_one_row_then_holds():
    planner = GaitPlanner(khan_gait(), timed(cycles=0), autostart=False)
    assert planner.phase is Phase.HELD and planner.tick(0.0) == []
    ok, _ = planner.step(0.0)
    assert ok
    (row1,) = planner.tick(0.0)
    assert row1.row == 1
    assert planner.tick(5.0) == [] and planner.phase is Phase.HELD
    planner.step(5.0)
    (row2,) = planner.tick(5.0)
    assert row2.row == 2
    assert planner.tick(10.0) == [] and planner.phase is Phase.HELD
    ok, message = planner.start(10.0)
    assert ok
    assert planner.tick(10.0)[0].row == 3
    ok, message = planner.step(10.0)
    assert not ok and 'running' in message


def test_gait_switch_waits_for_the_cycle_boundary():
    other = make_gait('square', [(10, 10, 10, 10), (-10, -10, -10, -10)])
    planner = GaitPlanner(khan_gait(), timed(cycles=3))
    out = []
    t = 0.0
    switched = False
    while planner.phase is Phase.RUNNING and t < 60:
        for x in planner.tick(t):
            out.append(x)
            if x.row == 3 and not switched:
                assert planner.request_gait(other) is False
                switched = True
        t += 0.01
    gaits = [(x.gait, x.cycle, x.row) for x in out]
    assert gaits[:7] == [('khan', 1, r) for r in range(1, 8)]
    assert gaits[7:] == [('square', 2, 1), ('square', 2, 2), ('square', 2, 3),
                         ('square', 3, 2), ('square', 3, 3)]


def test_gait_switch_needs_same_joint_count():
    planner = GaitPlanner(khan_gait(), timed())
    with pytest.raises(PlannerError, match='joints'):
        planner.request_gait(make_gait('two', [(1, 1), (2, 2)]))


def test_six_and_eight_joint_tables_run():
    for n in (6, 8):
        rows = [tuple((-1) ** (i + k) * 30.0 for i in range(n)) for k in range(3)]
        rows[2] = tuple(0.0 for _ in range(n))
        planner = GaitPlanner(make_gait(f'n{n}', rows), timed(cycles=1))
        out = run_timed(planner)
        assert [len(x.positions_deg) for _, x in out] == [n] * 4
        assert planner.phase is Phase.DONE


@pytest.mark.parametrize('change', [
    {'max_speed_deg_s': 0.5}, {'max_speed_deg_s': 96.0}, {'cycles': -1},
    {'tolerance_deg': 0.0}, {'timeout_factor': 0.5},
])
def test_bad_settings_are_rejected(change):
    planner = GaitPlanner(khan_gait(), timed())
    with pytest.raises(PlannerError):
        planner.configure(0.0, **change)
    assert planner.config == timed()


def test_speed_change_applies_from_the_next_move():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    planner.tick(0.0)
    planner.configure(0.1, max_speed_deg_s=47.5)
    (row2,) = planner.tick(1.0)
    assert row2.move_time_s == pytest.approx(42.0 / 47.5)
    assert max(row2.speeds_deg_s) == pytest.approx(47.5)


def test_arrival_spread_from_feedback():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1))
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    (row2,) = follow(planner, 0.0, KHAN_TABLE_1_DEG[0])
    target, speeds = row2.positions_deg, row2.speeds_deg_s
    start = KHAN_TABLE_1_DEG[0]
    t_arrive = row2.move_time_s
    tau = 0.010
    # Joints 1-3 are tau before their target at their commanded speed; joint 4 lags.
    pose = [g - (1 if g > s0 else -1) * v * tau for g, s0, v in zip(target, start, speeds)]
    pose[3] = (start[3] + target[3]) / 2
    planner.measure(t_arrive - tau, tuple(pose))
    assert planner.status(1.0).last_spread_ms is None
    pose[3] = target[3] + speeds[3] * tau
    planner.measure(t_arrive + 0.020 - tau, tuple(pose))
    spread = planner.status(1.0).last_spread_ms
    assert spread == pytest.approx(20.0, abs=0.01)


def _row2_under_way(feedback_max_age_s=0.5):
    cfg = PlannerConfig(cycles=1, timeout_factor=2.0, min_timeout_s=0.1,
                        feedback_max_age_s=feedback_max_age_s)
    planner = GaitPlanner(khan_gait(), cfg)
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    (row2,) = follow(planner, 0.01, KHAN_TABLE_1_DEG[0])
    assert row2.row == 2
    return planner


def test_feedback_loss_holds_reports_and_start_resends_from_the_measured_pose():
    planner = _row2_under_way()
    planner.measure(0.2, (-30.0, 35.0, -40.0, 42.0))
    # The driver dies: joint_states stop. Fresh until 0.7 s, then stale on two ticks: held.
    assert planner.tick(0.6) == [] and planner.phase is Phase.RUNNING
    assert planner.tick(0.71) == [] and planner.phase is Phase.RUNNING
    assert planner.tick(0.72) == [] and planner.phase is Phase.HELD
    status = planner.status(0.72)
    assert status.level is Level.WARN
    assert 'feedback lost' in status.message and 'row 2' in status.message
    assert 'gait/start' in status.message and status.hold_reason
    for t in (1.0, 5.0, 10.0):
        assert planner.tick(t) == []
    assert planner.phase is Phase.HELD       # held, not faulted
    # Feedback returns (a restarted driver): still held, nothing is sent by itself.
    here = (-10.0, 25.0, -33.0, 40.0)
    planner.measure(10.0, here)
    assert planner.tick(10.0) == [] and planner.phase is Phase.HELD
    planner.measure(10.1, here)
    assert planner.tick(10.1) == []
    assert 'feedback lost' in planner.status(10.1).message
    ok, message = planner.start(10.1)
    assert ok and 'row 2 again' in message
    (again,) = planner.tick(10.1)
    assert again.row == 2 and again.from_measured and not again.hold
    # Synchronised from where the joints are: 7° on joint_1 is the largest move left.
    assert again.move_time_s == pytest.approx(7.0 / 95.0)
    for g, m, v in zip(again.positions_deg, here, again.speeds_deg_s):
        assert abs(g - m) / v == pytest.approx(again.move_time_s) if v else g == m
    assert planner.rows_published == 2 and planner.phase is Phase.RUNNING
    assert planner.status(10.1).level is Level.OK and planner.status(10.1).hold_reason is None
    # The move goes on from there: arrival moves on to row 3.
    (row3,) = follow(planner, 10.2, KHAN_TABLE_1_DEG[1])
    assert row3.row == 3


def test_start_is_refused_while_feedback_is_still_lost():
    planner = _row2_under_way()
    planner.tick(1.0)
    planner.tick(1.01)
    assert planner.phase is Phase.HELD
    ok, message = planner.start(2.0)
    assert not ok and 'stale' in message and planner.phase is Phase.HELD
    ok, message = planner.step(2.0)
    assert not ok and 'stale' in message
    assert planner.tick(2.0) == []
    planner.measure(3.0, KHAN_TABLE_1_DEG[0])
    ok, _ = planner.start(3.0)
    assert ok and planner.tick(3.0)[0].row == 2


def test_a_stall_of_the_planner_itself_is_not_a_feedback_loss():
    planner = _row2_under_way()
    # This process stalls 5 s; its first tick sees old feedback, then the queued message.
    assert planner.tick(5.0) == [] and planner.phase is Phase.RUNNING
    planner.measure(5.0, KHAN_TABLE_1_DEG[1])
    (row3,) = planner.tick(5.0)
    assert row3.row == 3 and planner.phase is Phase.RUNNING


def test_feedback_loss_before_the_first_row_waits_and_after_a_fault_stays_faulted():
    planner = GaitPlanner(khan_gait(), PlannerConfig(feedback_max_age_s=0.5))
    planner.measure(0.0, (0.0,) * 4)
    for t in (1.0, 1.01, 2.0):
        assert planner.tick(t) == []
    assert planner.phase is Phase.RUNNING     # nothing under way: nothing to hold
    planner = _row2_under_way(feedback_max_age_s=1.0)
    planner.measure(0.9, KHAN_TABLE_1_DEG[0])
    planner.tick(0.01 + 2 * 0.4422 + 0.02)
    assert planner.phase is Phase.FAULTED
    for t in (2.0, 2.01, 3.0):
        planner.tick(t)
    assert planner.phase is Phase.FAULTED and planner.status(3.0).level is Level.ERROR


def test_timed_stepping_ignores_feedback_loss():
    planner = GaitPlanner(khan_gait(), timed(cycles=1, feedback_max_age_s=0.1))
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    out = run_timed(planner)
    assert len(out) == 7 and planner.phase is Phase.DONE


def test_timed_margin_lengthens_every_timed_move():
    planner = GaitPlanner(khan_gait(), timed(cycles=1, timed_margin_s=0.05))
    out = run_timed(planner, dt=0.001)
    for (t0, a), (t1, _) in zip(out[1:], out[2:]):
        assert t1 - t0 == pytest.approx(a.move_time_s + 0.05, abs=0.0015)


def test_a_blind_timed_move_goes_out_again_synchronised_after_a_switch_to_closed_loop():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    (blind,) = planner.tick(0.0)
    assert blind.move_time_s is None and not blind.from_measured
    planner.configure(0.1, stepping=Stepping.CLOSED_LOOP)
    planner.measure(0.2, (0.0, 0.0, 0.0, 0.0))
    (again,) = planner.tick(0.2)
    assert again.row == 1 and again.from_measured
    assert again.move_time_s == pytest.approx(45.0 / 95.0)
    planner.measure(0.3, (-10.0, 10.0, -10.0, 10.0))
    assert planner.tick(0.3) == [] and planner.rows_published == 1


def test_a_row_boundary_switch_goes_on_with_the_next_row_of_the_new_gait():
    shifted = make_gait('shifted', [[v / 2 for v in row] for row in KHAN_TABLE_1_DEG])
    planner = GaitPlanner(khan_gait(), timed(cycles=2))
    first = run_timed_until(planner, lambda x: x.row == 3)
    assert planner.request_gait(shifted, at_row_boundary=True) is False
    out = [x for _, x in first + run_timed(planner, start_s=first[-1][0] + 0.01)]
    after = out[out.index(next(x for x in out if x.row == 3)) + 1:]
    assert [(x.cycle, x.row) for x in after] == (
        [(1, r) for r in range(4, 8)] + [(2, r) for r in range(2, 8)])
    assert all(x.positions_deg == shifted.pose_of_row(x.row) for x in after)


def test_a_row_boundary_switch_of_another_row_count_waits_for_the_cycle_end():
    other = make_gait('other', KHAN_TABLE_1_DEG[:4])
    planner = GaitPlanner(khan_gait(), timed(cycles=2))
    first = run_timed_until(planner, lambda x: x.row == 3)
    planner.request_gait(other, at_row_boundary=True)
    out = [x for _, x in first + run_timed(planner, start_s=first[-1][0] + 0.01)]
    assert [x.gait for x in out[:7]] == ['khan'] * 7 and out[7].gait == 'other'


def run_timed_until(planner, stop, dt=0.01):
    """Tick a timed planner until a published target satisfies ``stop``; [(time, target)]."""
    out, t = [], 0.0
    while t < 60.0:
        new = planner.tick(t)
        out += [(t, x) for x in new]
        t += dt
        if any(stop(x) for x in new):
            return out
    raise AssertionError('the planner never published the awaited row')


# -- predicted arrival (closed loop) and event-driven wake-ups -------------------------

def _row2_reports(planner, t0, row2, fractions, dt):
    """Feed reports of a servo going at row 2's speeds: (time, pose) at each fraction of the move."""
    start, goal = KHAN_TABLE_1_DEG[0], row2.positions_deg
    out = []
    for k, f in enumerate(fractions):
        t = t0 + (k + 1) * dt
        pose = tuple(s + f * (g - s) for s, g in zip(start, goal))
        planner.measure(t, pose)
        out.append((t, planner.tick(t)))
    return out


def _row2_published(**config):
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1, predict_arrival=True, **config))
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    (row2,) = follow(planner, 0.0, KHAN_TABLE_1_DEG[0])
    return planner, row2


def test_the_next_row_goes_out_at_the_predicted_end_of_the_move():
    planner, row2 = _row2_published(target_latency_s=0.0)
    move = row2.move_time_s                       # 42° at 95 °/s
    dt = 0.036                                    # a poll round at 9600 baud
    # Reports every dt, the joints exactly on schedule; the last one 30 ms before the end.
    n = int((move - 0.030) / dt)
    fractions = [k * dt / move for k in range(1, n + 1)]
    got = _row2_reports(planner, 0.0, row2, fractions, dt)
    assert all(targets == [] for _, targets in got)   # 3.7° still to go: not within 2°
    t_last = got[-1][0]
    wake = planner.next_wakeup_s(t_last)
    assert wake == pytest.approx(move, abs=1e-9)      # the predicted end, before the next report
    assert planner.tick(wake - 0.001) == []
    (row3,) = planner.tick(wake)
    assert row3.row == 3
    # From where the joints are at that moment: row 2's target, so Table 5's speeds.
    delta = [b - a for a, b in zip(KHAN_TABLE_1_DEG[1], KHAN_TABLE_1_DEG[2])]
    assert row3.move_time_s == pytest.approx(move_time_s(delta, 95.0))
    assert planner.status(wake).last_spread_ms == pytest.approx(0.0, abs=1e-6)


def test_a_joint_that_stops_short_gives_no_prediction_and_still_faults():
    planner, row2 = _row2_published()     # the defaults: prediction on, with its lead
    move, dt = row2.move_time_s, 0.036
    start, goal = KHAN_TABLE_1_DEG[0], row2.positions_deg
    t = 0.0
    frac = 0.0
    while frac < 0.95:
        t += dt
        frac = min(t / move, 1.0)
        pose = [s + frac * (g - s) for s, g in zip(start, goal)]
        pose[0] = start[0] + 0.5 * (goal[0] - start[0])    # joint_1 stuck half way
        planner.measure(t, tuple(pose))
        assert planner.tick(t) == []
        assert planner.next_wakeup_s(t) is None or planner.next_wakeup_s(t) > move
    # Reports keep coming, nothing moves on, then the move's timeout faults it.
    while planner.phase is Phase.RUNNING and t < 10.0:
        t += dt
        planner.measure(t, tuple(pose))
        assert planner.tick(t) == []
    assert planner.phase is Phase.FAULTED and 'joint_1' in planner.status(t).message


def test_without_predict_arrival_the_row_waits_for_the_report_within_tolerance():
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1, predict_arrival=False))
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    planner.tick(0.0)
    (row2,) = follow(planner, 0.0, KHAN_TABLE_1_DEG[0])
    move, dt = row2.move_time_s, 0.036
    n = int((move - 0.030) / dt)
    got = _row2_reports(planner, 0.0, row2, [k * dt / move for k in range(1, n + 1)], dt)
    t_last = got[-1][0]
    assert planner.next_wakeup_s(t_last) > move    # only the feedback/timeout checks
    assert planner.tick(move + 0.001) == []


def _on_schedule(row2, t, stuck=None):
    """Row 2's pose at t for servos on schedule; joint j of ``stuck`` {j: angle} stays there."""
    start, goal = KHAN_TABLE_1_DEG[0], row2.positions_deg
    frac = min(max(t / row2.move_time_s, 0.0), 1.0)
    pose = [s + frac * (g - s) for s, g in zip(start, goal)]
    for j, angle in (stuck or {}).items():
        pose[j] = angle
    return tuple(pose)


def test_with_a_lead_the_next_row_goes_out_that_long_before_the_predicted_end():
    lead = 0.008                # the planner's allowance and the line's first frame
    planner, row2 = _row2_published(target_latency_s=0.004, command_wire_s=0.004)
    move, dt = row2.move_time_s, 0.036
    # Reports every dt, the last 15 ms before the end: every joint is within 2° by then,
    # but still moving, so the row waits for the predicted end less the lead (frames sent
    # earlier would overtake the joints' last degrees).
    times = [move - 0.015 - k * dt for k in range(5, -1, -1)]
    for t in times:
        planner.measure(t, _on_schedule(row2, t))
        assert planner.tick(t) == []
    assert all(abs(p - g) <= 2.0 for p, g in zip(_on_schedule(row2, times[-1]), row2.positions_deg))
    wake = planner.next_wakeup_s(times[-1])
    assert wake == pytest.approx(move - lead, abs=1e-9)
    assert planner.tick(wake - 0.001) == []
    (row3,) = planner.tick(wake)
    assert row3.row == 3


def test_a_joint_seen_stopping_before_the_predicted_send_gives_no_prediction_and_faults():
    planner, row2 = _row2_published(target_latency_s=0.008)
    move, dt = row2.move_time_s, 0.036
    t = move - 0.060
    planner.measure(t - dt, _on_schedule(row2, t - dt))
    planner.measure(t, _on_schedule(row2, t))
    assert planner.next_wakeup_s(t) == pytest.approx(move - 0.008, abs=1e-9)   # predicted
    stuck = {0: _on_schedule(row2, t)[0]}       # joint_1 stops here, 5.7° short
    while planner.phase is Phase.RUNNING and t < 10.0:
        t += dt
        planner.measure(t, _on_schedule(row2, t, stuck))
        assert planner.tick(t) == []
    assert planner.phase is Phase.FAULTED
    assert 'row 2' in planner.status(t).message and 'joint_1' in planner.status(t).message


def test_a_joint_that_stops_after_the_last_report_faults_on_the_next_row():
    # A stop between the last report and the predicted send cannot be seen in time: the
    # row goes out, and the joint that did not arrive faults the next row on its timeout.
    planner, row2 = _row2_published(target_latency_s=0.008)
    move, dt = row2.move_time_s, 0.036
    t = move - 0.050
    for tr in (t - dt, t):
        planner.measure(tr, _on_schedule(row2, tr))
    (row3,) = planner.tick(planner.next_wakeup_s(t))
    t_pub = move - 0.008
    stuck = _on_schedule(row2, t)[0]             # joint_1 never moved again
    t = t_pub
    while planner.phase is Phase.RUNNING and t < 20.0:
        t += dt
        pose = list(row3.positions_deg)
        pose[0] = stuck
        planner.measure(t, tuple(pose))
        assert planner.tick(t) == []
    assert planner.phase is Phase.FAULTED
    message = planner.status(t).message
    assert 'row 3' in message and 'joint_1' in message


def test_a_stamp_dates_a_report_only_when_its_delivery_delay_is_plausible():
    assert report_time_s(10.0, 0.004) == pytest.approx(9.996)
    assert report_time_s(10.0, -0.001) == 10.0      # a stamp from the future: another clock
    assert report_time_s(10.0, 5.0) == 10.0         # sim time, a bag, another host


def test_next_wakeup_names_the_timed_deadline_and_the_closed_loop_checks():
    planner = GaitPlanner(khan_gait(), timed(cycles=1))
    (first,) = planner.tick(0.0)
    assert planner.next_wakeup_s(0.0) == pytest.approx(90.0 / 95.0)
    planner = GaitPlanner(khan_gait(), PlannerConfig(cycles=1, feedback_max_age_s=0.5))
    assert planner.next_wakeup_s(0.0) is None            # no pose: wait for joint_states
    planner.measure(0.0, KHAN_TABLE_1_DEG[0])
    assert planner.next_wakeup_s(0.0) == 0.0             # row 1 is due now
    planner.tick(0.0)
    # Under way: the earlier of feedback going stale (0.5 s) and the timeout (1 s).
    assert planner.next_wakeup_s(0.1) == pytest.approx(0.5, abs=1e-5)
    planner.tick(0.5 + 1e-5)                              # stale seen once: check again soon
    assert planner.next_wakeup_s(0.5 + 1e-5) == pytest.approx(0.5 + 1e-5 + 0.01)
    planner.stop(0.6)
    assert planner.next_wakeup_s(0.6) is None


def test_phases_change_only_along_the_transition_table():
    from snake_gait.planner import TRANSITIONS, Event
    assert TRANSITIONS[(Phase.RUNNING, Event.TIMEOUT)] is Phase.FAULTED
    assert (Phase.HELD, Event.STOP) not in TRANSITIONS      # stop when held: a no-op
    assert (Phase.DONE, Event.TIMEOUT) not in TRANSITIONS
    planner = GaitPlanner(khan_gait(), timed(cycles=1), autostart=False)
    ok, message, hold = planner.stop(0.0)
    assert ok and message == 'already held' and hold is None
    assert planner.start(0.0)[0] and planner.phase is Phase.RUNNING


def test_a_row_sent_within_tolerance_while_the_joints_close_in_starts_from_the_target():
    # Every joint within 2° but still going at its speed when the predicted send comes: the
    # next row starts from row 2's target, where the joints are when its frames land, so
    # Table 5's speeds; from the pose 1.5° short, joint 4 (turning back) would go too slowly.
    planner, row2 = _row2_published()
    move, dt = row2.move_time_s, 0.036
    for t in (move - 0.016 - dt, move - 0.016):
        planner.measure(t, _on_schedule(row2, t))
        assert planner.tick(t) == []
    (row3,) = planner.tick(planner.next_wakeup_s(move - 0.016))
    assert row3.row == 3 and not row3.from_measured
    delta = [b - a for a, b in zip(KHAN_TABLE_1_DEG[1], KHAN_TABLE_1_DEG[2])]
    assert row3.speeds_deg_s == pytest.approx(
        synchronised_speeds_deg_s(delta, 95.0, khan_gait().min_move_time_s))
