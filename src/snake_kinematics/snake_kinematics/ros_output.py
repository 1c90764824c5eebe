"""ROS messages of the kinematics node built from numpy arrays (message types only, no rclpy).

Ordinary rclpy message objects. The one costly part is the markers' path, which grows to
path_length (2000) points over a long run: building 2000 geometry_msgs/Point objects takes
about 5 ms and converting them at publish about 1.3 ms (measured on the development
machine). So :class:`PathPoints` converts a path array only when it is a new one (the world
model replaces it when it appends a point, a few times a second), and the node sends the
path marker only then (and once a second for late subscribers).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseArray
from nav_msgs.msg import Odometry
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_kinematics import body

# Marker heights (m): everything lies in the ground plane, drawn a little above it.
_Z = 0.0


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def _pose(x: float, y: float, yaw: float) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y = x, y
    pose.orientation.z, pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return pose


def pose_array(stamp: Time, frame_id: str, poses: np.ndarray) -> PoseArray:
    """PoseArray of planar poses (n, 3) = (x m, y m, yaw rad)."""
    msg = PoseArray()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.poses = [_pose(x, y, yaw) for x, y, yaw in np.asarray(poses, dtype=float).tolist()]
    return msg


def odometry(stamp: Time, frame_id: str, child_frame_id: str, pose: Sequence[float],
             velocity: Sequence[float], pose_covariance: Sequence[float] | np.ndarray = (0.0,) * 36,
             twist_covariance: Sequence[float] | np.ndarray = (0.0,) * 36) -> Odometry:
    """Odometry of one planar pose (x m, y m, yaw rad); velocity (vx m/s, vy m/s, ω rad/s) in the child frame.

    Covariances are row-major 6×6 (36 values): (x, y, z, roll, pitch, yaw) in m², rad² and
    the twist's (vx, vy, vz, ωx, ωy, ωz) in m²/s², rad²/s².
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    x, y, yaw = (float(v) for v in pose)
    msg.pose.pose = _pose(x, y, yaw)
    vx, vy, wz = (float(v) for v in velocity)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = vx, vy, wz
    msg.pose.covariance = np.asarray(pose_covariance, dtype=float)
    msg.twist.covariance = np.asarray(twist_covariance, dtype=float)
    return msg


def _points(points_xy: np.ndarray) -> list[Point]:
    """geometry_msgs/Point of points (..., 2) in m, in the ground plane."""
    return [Point(x=x, y=y, z=_Z) for x, y in np.asarray(points_xy, dtype=float).reshape(-1, 2).tolist()]


class PathPoints:
    """The path (k, 2) as Points, converted again only when the world model hands a new array."""

    def __init__(self) -> None:
        self._array: np.ndarray | None = None
        self.points: list[Point] = []

    def update(self, path: np.ndarray) -> bool:
        """Take the current path array; True when it is a new one (its Points rebuilt)."""
        if path is self._array:
            return False
        self._array = path
        self.points = _points(path)
        return True


def _marker(stamp: Time, frame_id: str, ns: str, kind: int, scale: float,
            rgba: tuple[float, float, float, float], points: list[Point], marker_id: int = 0,
            action: int = Marker.ADD) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.ns, m.id, m.type, m.action = ns, marker_id, kind, action
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    m.points = points
    return m


def markers(stamp: Time, frame_id: str, poses: np.ndarray, geometry: body.CrossGeometry,
            gripping: np.ndarray, path: list[Point] | None) -> MarkerArray:
    """MarkerArray: crosses (line list), scale tips, gripping tips (highlighted), and the body's path when given."""
    l = geometry.l
    ends = body.member_ends(poses, l)                          # (n+1, 2, 2)
    tips = body.scale_tips(poses, geometry.half_width)         # (n+1, 2, 2)
    scaled = (np.arange(poses.shape[0]) % 2) == 0
    grip = gripping.astype(bool) & scaled[:, None]
    plain = ~gripping.astype(bool) & scaled[:, None]
    out = [
        # Per link: the centre member (front, rear), then the transverse member (left, right).
        _marker(stamp, frame_id, 'crosses', Marker.LINE_LIST, 0.1 * l, (0.2, 0.4, 0.9, 1.0),
                _points(np.concatenate([ends, tips], axis=1))),
        _marker(stamp, frame_id, 'scale_tips', Marker.SPHERE_LIST, 0.25 * l, (0.6, 0.6, 0.6, 1.0),
                _points(tips[plain])),
        _marker(stamp, frame_id, 'gripping_tips', Marker.SPHERE_LIST, 0.4 * l, (0.9, 0.1, 0.1, 1.0),
                _points(tips[grip])),
    ]
    if path is not None:
        # A LINE_STRIP needs two points: DELETE until it has them.
        out.append(_marker(stamp, frame_id, 'path', Marker.LINE_STRIP, 0.05 * l, (0.1, 0.7, 0.2, 1.0),
                           path, action=Marker.ADD if len(path) >= 2 else Marker.DELETE))
    return MarkerArray(markers=out)
