"""Services and cmd_vel on the cores without ROS: replies, hand-over, refusals counted once."""

import math

from snake_gait import control
from snake_gait.drive import MAX_FRAME_ID_CHARS, Drive
from snake_gait.planner import GaitPlanner, Phase, PlannerConfig, Stepping
from snake_gait.tables import khan_gait


def planner():
    return GaitPlanner(khan_gait(), PlannerConfig(stepping=Stepping.TIMED), autostart=False)


def test_table_control_start_stop_step_replies():
    p = planner()
    assert control.start(p, None, 0.0) == (True, 'gait/start: running khan')
    assert p.phase is Phase.RUNNING
    ok, message, hold = control.stop(p, None, 0.1)
    assert (ok, message, hold) == (True, 'gait/stop: held', None)
    assert control.step(p, None, 0.2) == (True, 'gait/step: stepping one row')
    assert control.step(p, None, 0.3) == (False, 'gait/step: a step is still under way')


def test_cmd_vel_control_is_ignored_after_stop_until_start():
    p = planner()
    drive = Drive(p, control.steering_map(p.gait))
    ok, message, _ = control.stop(p, drive, 0.0)
    assert ok and message.endswith('; cmd_vel ignored until gait/start')
    ok, message = control.start(p, drive, 0.1)
    assert ok and message.startswith('gait/start: cmd_vel control')
    assert p.phase is Phase.HELD   # cmd_vel, not gait/start, resumes the gait


def test_cmd_vel_refusals_are_counted_once_and_a_long_frame_is_not_read_further():
    p = planner()
    drive = Drive(p, control.steering_map(p.gait))
    long_frame = control.cmd_vel(drive, 0.0, (0.01, 0.0, 0.0), (0.0, 0.0, 0.0),
                                 'f' * (MAX_FRAME_ID_CHARS + 1))
    assert long_frame.rejected.startswith(f'cmd_vel header.frame_id of {MAX_FRAME_ID_CHARS + 1}')
    assert not long_frame.targets and not long_frame.error
    bad = control.cmd_vel(drive, 0.1, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), None)
    assert bad.rejected and not bad.targets
    assert drive.status(0.1).rejected == 2
    good = control.cmd_vel(drive, 0.2, (0.01, 0.0, 0.0), (0.0, 0.0, 0.0), '')
    assert not good.rejected and not good.error
    assert drive.status(0.2).rejected == 2


def test_a_second_cmd_vel_publisher_or_a_type_clash_is_named():
    twist = 'geometry_msgs/msg/Twist'
    assert control.publishers_warning('/snake/cmd_vel', twist, []) == ''
    assert control.publishers_warning('/snake/cmd_vel', twist, [twist]) == ''
    two = control.publishers_warning('/snake/cmd_vel', twist, [twist, twist])
    assert two.startswith('/snake/cmd_vel: 2 publishers of geometry_msgs/msg/Twist')
    clash = control.publishers_warning('/snake/cmd_vel', twist, ['geometry_msgs/msg/TwistStamped'])
    assert 'geometry_msgs/msg/TwistStamped' in clash and 'type clash' in clash and '1 publisher' in clash
