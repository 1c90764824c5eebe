"""drive_demo: publish a scripted drive on cmd_vel (straight, left, right, stop), then exit.

The script comes from the gait's steering map (snake_gait.drive): a forward speed every
segment can hold without a clamp, and turns at a share of the map's curvature range, each
segment lasting a number of gait cycles. Run it against a planner with control:=cmd_vel,
e.g. inside ``scripts/run.sh --drive``:

    drive_demo --cycles 3 --ros-args -r __ns:=/snake
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

from snake_msgs_py.contract import JOINT_SPEED_LIMIT_DEG_S

from snake_gait.drive import plan_twist
from snake_gait.errors import SnakeGaitError
from snake_gait.gaits import DEFAULT_GAIT, load_gait

if TYPE_CHECKING:
    from snake_gait.steering import SteeringMap

# Share of the slowest top speed of the segments (below 1: no segment is clamped).
SPEED_SHARE = 0.9
# Share of the steering map's curvature range used for the turns.
CURVATURE_SHARE = 0.5


@dataclass(frozen=True)
class Segment:
    """One leg of the drive: a twist (m/s, rad/s) held for duration_s (s)."""

    name: str
    linear_x_m_s: float
    angular_z_rad_s: float
    duration_s: float


# Longest wait for the planner's first row of a moving segment before timing it anyway (s).
PLANNER_WAIT_S = 30.0


def scripted_drive(steering: 'SteeringMap', cycles: float = 3.0, stop_s: float = 1.0,
                   max_speed_deg_s: float = JOINT_SPEED_LIMIT_DEG_S) -> list[Segment]:
    """Straight, left, right for ``cycles`` gait cycles each, then a zero twist for stop_s (s)."""
    low, high = steering.curvature_range_per_m()
    curvatures = {'straight': 0.0, 'left': CURVATURE_SHARE * high,
                  'right': CURVATURE_SHARE * low}
    probe = {name: plan_twist(steering, 1e-3, k * 1e-3, max_speed_deg_s)
             for name, k in curvatures.items()}
    speed = SPEED_SHARE * min(p.top_speed_m_s for p in probe.values())
    out = []
    for name, k in curvatures.items():
        plan = plan_twist(steering, speed, k * speed, max_speed_deg_s)
        cycle_s = plan.gait.cycle_time_s(plan.speed_deg_s)
        out.append(Segment(name, speed, k * speed, cycles * cycle_s))
    out.append(Segment('stop', 0.0, 0.0, stop_s))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of drive_demo: publish the scripted drive on cmd_vel, exit 0 when done."""
    import rclpy
    from geometry_msgs.msg import Twist, TwistStamped
    from sensor_msgs.msg import JointState
    from rclpy.utilities import remove_ros_args

    from snake_msgs_py import contract, qos
    from snake_msgs_py.runtime.spin import StopSignals

    from snake_gait.steering import steering_map_for

    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(prog='drive_demo', description=__doc__.split('\n')[0])
    parser.add_argument('--cycles', type=float, default=3.0,
                        help='gait cycles per segment (default 3)')
    parser.add_argument('--gait', default=DEFAULT_GAIT,
                        help='the gait the planner runs, for its steering map (default: khan)')
    parser.add_argument('--rate-hz', type=float, default=10.0,
                        help='cmd_vel rate (Hz, default 10)')
    parser.add_argument('--stamped', action='store_true',
                        help='publish geometry_msgs/TwistStamped (planner cmd_vel_stamped:=true)')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if not (args.cycles > 0 and 0.5 <= args.rate_hz <= 100.0):
        parser.error('--cycles must be > 0 and --rate-hz within 0.5..100')
    try:
        steering = steering_map_for(load_gait(args.gait))
    except SnakeGaitError as err:
        print(f'drive_demo: {err}', file=sys.stderr)
        return 2
    if steering is None:
        print(f'drive_demo: gait {args.gait!r} has no steering map', file=sys.stderr)
        return 2
    segments = scripted_drive(steering, args.cycles)

    rclpy.init(args=argv)
    stop = StopSignals()
    node = rclpy.create_node('drive_demo')
    kind = TwistStamped if args.stamped else Twist
    pub = node.create_publisher(kind, contract.CMD_VEL, qos.for_topic(contract.CMD_VEL))
    log = node.get_logger()
    try:
        # A segment's time counts from the first joint_targets row it brought: a drive
        # published into a graph still starting (the planner waiting for its subscribers,
        # discovery running late) would otherwise lose its straight part.
        rows_seen = [0]
        node.create_subscription(JointState, contract.JOINT_TARGETS,
                                 lambda _msg: rows_seen.__setitem__(0, rows_seen[0] + 1),
                                 qos.for_topic(contract.JOINT_TARGETS))
        period = 1.0 / args.rate_hz
        for seg in segments:
            log.info(f'{seg.name}: linear.x {seg.linear_x_m_s:.4f} m/s, angular.z'
                     f' {seg.angular_z_rad_s:+.4f} rad/s for {seg.duration_s:.1f} s')
            moving = seg.linear_x_m_s > 0.0
            rows_before = rows_seen[0]
            started = None if moving else time.monotonic()
            give_up = time.monotonic() + PLANNER_WAIT_S
            while not stop.requested:
                now = time.monotonic()
                if started is None and (rows_seen[0] > rows_before or now > give_up):
                    if rows_seen[0] == rows_before:
                        log.warning(f'no joint_targets within {PLANNER_WAIT_S:g} s of'
                                    f' driving {seg.name}; timing it from now')
                    started = now
                if started is not None and now >= started + seg.duration_s:
                    break
                msg = kind()
                twist = msg.twist if args.stamped else msg
                if args.stamped:
                    msg.header.stamp = node.get_clock().now().to_msg()
                twist.linear.x = seg.linear_x_m_s
                twist.angular.z = seg.angular_z_rad_s
                pub.publish(msg)
                rclpy.spin_once(node, timeout_sec=period)   # the publishing rate
            if stop.requested:
                break
        log.info('drive done')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
