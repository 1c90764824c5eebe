"""ROS messages of the kinematics node built from numpy arrays (message types only, no rclpy).

body_poses and odom go out at up to 100 Hz, so they are built as serialized CDR (snake_msgs_py.cdr),
which rclpy publishes as is; markers, at 10 Hz, are ordinary message objects.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_kinematics import body
from snake_msgs_py import cdr

# Marker heights (m): everything lies in the ground plane, drawn a little above it.
_Z = 0.0


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def pose_array(stamp: Time, frame_id: str, poses: np.ndarray) -> bytes:
    """Serialized PoseArray (CDR, for publishing as is) of planar poses (n, 3) = (x m, y m, yaw rad)."""
    half = 0.5 * np.asarray(poses[:, 2], dtype=float)
    rows = [(x, y, 0.0, 0.0, 0.0, qz, qw) for x, y, qz, qw
            in zip(poses[:, 0].tolist(), poses[:, 1].tolist(), np.sin(half).tolist(), np.cos(half).tolist())]
    return cdr.pose_array(stamp.sec, stamp.nanosec, frame_id, rows)


def odometry(stamp: Time, frame_id: str, child_frame_id: str, pose: Sequence[float],
             velocity: Sequence[float]) -> bytes:
    """Serialized Odometry (CDR) of one planar pose (x m, y m, yaw rad); velocity (vx m/s, vy m/s, ω rad/s) in the child frame."""
    x, y, yaw = (float(v) for v in pose)
    _, _, qz, qw = yaw_to_quaternion(yaw)
    vx, vy, wz = (float(v) for v in velocity)
    return cdr.odometry(stamp.sec, stamp.nanosec, frame_id, child_frame_id,
                        (x, y, 0.0, 0.0, 0.0, qz, qw), (vx, vy, 0.0, 0.0, 0.0, wz))


def _point(x: float, y: float) -> Point:
    return Point(x=float(x), y=float(y), z=_Z)


def _marker(stamp: Time, frame_id: str, ns: str, kind: int, scale: float,
            color: tuple[float, float, float, float]) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.ns = ns
    m.id = 0
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(scale)
    m.color = ColorRGBA(r=color[0], g=color[1], b=color[2], a=color[3])
    m.lifetime = Duration(sec=0, nanosec=0)
    return m


def markers(stamp: Time, frame_id: str, poses: np.ndarray, geometry: body.CrossGeometry,
            gripping: np.ndarray, path: Sequence[np.ndarray]) -> MarkerArray:
    """Crosses (line list), scale tips, gripping tips (highlighted) and the body's path."""
    l = geometry.l
    ends = body.member_ends(poses, l)
    tips = body.scale_tips(poses, geometry.half_width)
    crosses = _marker(stamp, frame_id, 'crosses', Marker.LINE_LIST, 0.1 * l, (0.2, 0.4, 0.9, 1.0))
    for i in range(poses.shape[0]):
        crosses.points += [_point(*ends[i, 0]), _point(*ends[i, 1]),
                           _point(*tips[i, 0]), _point(*tips[i, 1])]
    scaled = (np.arange(poses.shape[0]) % 2) == 0
    tip_marker = _marker(stamp, frame_id, 'scale_tips', Marker.SPHERE_LIST, 0.25 * l,
                         (0.6, 0.6, 0.6, 1.0))
    grip_marker = _marker(stamp, frame_id, 'gripping_tips', Marker.SPHERE_LIST, 0.4 * l,
                          (0.9, 0.1, 0.1, 1.0))
    for i in np.flatnonzero(scaled):
        for side in (body.LEFT, body.RIGHT):
            target = grip_marker if gripping[i, side] else tip_marker
            target.points.append(_point(*tips[i, side]))
    path_marker = _marker(stamp, frame_id, 'path', Marker.LINE_STRIP, 0.05 * l, (0.1, 0.7, 0.2, 1.0))
    path_marker.points = [_point(p[0], p[1]) for p in path]
    # A LINE_STRIP needs two points; an empty SPHERE_LIST is fine.
    if len(path_marker.points) < 2:
        path_marker.action = Marker.DELETE
    out = MarkerArray()
    out.markers = [crosses, tip_marker, grip_marker, path_marker]
    return out
