#!/usr/bin/env python3
"""Figure of a drive bag: the body's path coloured by the cmd_vel segment in force, bodies at cycle ends.

    python scripts/drive_path.py BAG [--out docs/drive_path.png]

BAG is a bag recorded by ``scripts/run.sh --drive`` (or ``--demo``): it needs body_poses
(or odom), cmd_vel and joint_targets. A segment is a run of cmd_vel messages of one kind
(straight, left, right, stop, backwards); the heading change printed for each is the odom
yaw between its first and last cycle end (the same body shape at both).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from snake_msgs_py.bag.reader import BagReader  # noqa: E402
from snake_msgs_py.review.analysis import summarise, topic_for  # noqa: E402

from snake_gait.drive import plan_twist  # noqa: E402
from snake_gait.gaits import DEFAULT_GAIT, load_gait  # noqa: E402
from snake_gait.steering import steering_map_for  # noqa: E402

COLOURS = {'straight': 'tab:blue', 'left': 'tab:green', 'right': 'tab:red',
           'stop': '0.4', 'backwards': 'tab:purple'}


def kind(linear_x: float, angular_z: float) -> str:
    """The segment a twist belongs to."""
    if linear_x < 0.0:
        return 'backwards'
    if linear_x == 0.0:
        return 'stop'
    if abs(angular_z) < 1e-9:
        return 'straight'
    return 'left' if angular_z > 0.0 else 'right'


def _stamp_s(msg: object, log_time_ns: int, origin: int) -> float:
    """The message's header stamp (or its log time when it has none), s after origin."""
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    ns = log_time_ns
    if stamp is not None and (stamp.sec or stamp.nanosec):
        ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return (ns - origin) / 1e9


def segments(reader: BagReader, origin: int) -> list[tuple[str, float, float, float, float]]:
    """(kind, start s, end s, linear.x, angular.z) of each run of cmd_vel messages of one kind."""
    topic = topic_for(reader, 'cmd_vel')
    if topic is None:
        raise SystemExit('drive_path: the bag has no cmd_vel topic (record with run.sh --drive)')
    out: list[list] = []
    for message, msg in reader.decoded([topic]):
        twist = getattr(msg, 'twist', msg)   # TwistStamped or Twist
        t = _stamp_s(msg, message.log_time_ns, origin)
        k = kind(twist.linear.x, twist.angular.z)
        if out and out[-1][0] == k:
            out[-1][2] = t
        else:
            out.append([k, t, t, twist.linear.x, twist.angular.z])
    return [tuple(s) for s in out]


def odom_yaw(reader: BagReader, origin: int) -> tuple[np.ndarray, np.ndarray]:
    """Odom times (s) and unwrapped yaw (rad)."""
    topic = topic_for(reader, 'odom')
    t, yaw = [], []
    for message, msg in reader.decoded([topic]):
        q = msg.pose.pose.orientation
        t.append(_stamp_s(msg, message.log_time_ns, origin))
        yaw.append(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))
    return np.array(t), np.unwrap(np.array(yaw))


def main(argv: list[str] | None = None) -> int:
    """Write the figure; print the heading change of each segment."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('bag')
    parser.add_argument('--out', default='docs/drive_path.png')
    parser.add_argument('--gait', default=DEFAULT_GAIT, help='the gait the planner ran')
    args = parser.parse_args(argv)
    reader = BagReader(args.bag)
    origin = reader.start_ns
    summary = summarise(reader)   # the review's one pass: body path and targets
    body, targets = summary.path, summary.targets
    if body is None or targets is None:
        raise SystemExit('drive_path: the bag needs body_poses and joint_targets')
    segs = segments(reader, origin)
    steering = steering_map_for(load_gait(args.gait))
    t_odom, yaw = odom_yaw(reader, origin)
    centroid = body.centroid

    fig, ax = plt.subplots(figsize=(8, 6))
    lines = []
    ends = []
    for name, t0, t1, linear_x, angular_z in segs:
        sel = (body.t >= t0) & (body.t <= t1 + 0.5)
        if not sel.any():
            continue
        ax.plot(centroid[sel, 0], centroid[sel, 1], color=COLOURS[name], lw=2.0,
                label=name if name not in [l[0] for l in lines] else None)
        in_seg, per_cycle = [], math.nan
        if linear_x > 0.0:
            # Cycle ends of this segment: arrivals at row 1 of its steered gait (the moment
            # the next target goes out), where the body has the same shape every cycle.
            plan = plan_twist(steering, linear_x, angular_z)
            per_cycle = math.degrees(plan.point.turn_per_cycle_rad)
            start = np.radians(plan.gait.poses_deg[0])
            in_seg = [float(targets.t[k + 1]) for k in range(targets.count - 1)
                      if t0 <= targets.t[k] <= t1 + 0.5 and targets.t[k + 1] >= t_odom[0]
                      and np.all(np.abs(targets.position[k] - start) < 1e-6)]
        ends += in_seg
        turn = math.nan
        if len(in_seg) >= 2:
            turn = math.degrees(np.interp(in_seg[-1], t_odom, yaw) - np.interp(in_seg[0], t_odom, yaw))
        lines.append((name, t1 - t0, turn, max(len(in_seg) - 1, 0) * per_cycle,
                      max(len(in_seg) - 1, 0)))
    for e in ends:
        k = int(np.searchsorted(body.t, e))
        if k < len(body.t):
            ax.plot(body.xy[k, :, 0], body.xy[k, :, 1], '-o', ms=2.0, lw=1.0, color='0.25',
                    alpha=0.45)
    ax.plot(*centroid[0], 'ko', ms=5)
    ax.annotate('start', centroid[0], textcoords='offset points', xytext=(-10, 8))
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x (m, odom)')
    ax.set_ylabel('y (m, odom)')
    ax.set_title('Driven by cmd_vel only: body centroid per segment, bodies at cycle ends')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    for name, duration, turn, predicted, cycles in lines:
        print(f'{name:10s} {duration:5.1f} s  heading change {turn:+7.1f}° over {cycles} cycles'
              f' (first to last cycle end); steering map {predicted:+7.1f}°')
    print(f'figure: {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
