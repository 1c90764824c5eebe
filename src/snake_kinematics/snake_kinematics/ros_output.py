"""ROS messages of the kinematics node built from numpy arrays (message types only, no rclpy).

body_poses, odom and tf, sent at the output rate, are built as serialised bytes
(snake_msgs_py.cdr.Writer) and published as such: converting a message object is most of
what rclpy's publish costs, and building the objects most of the rest. The markers, at a
lower rate and of a large type, are rclpy message objects. Their one costly part is the
path, which grows to path_length (2000) points over a long run: building 2000
geometry_msgs/Point objects takes
about 5 ms and converting them at publish about 1.3 ms (measured on the development
machine). So :class:`PathPoints` converts a path array only when it is a new one (the world
model replaces it when it appends a point, a few times a second), and the node sends the
path marker only then (and once a second for late subscribers). The markers' builder also
takes the message it built last time (``out``) and updates it in place: rclpy's message
constructors were about half of its work (measured with scripts/benchmark.py).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from snake_msgs_py import cdr

from snake_kinematics import body
from snake_kinematics.errors import KinematicsError
from snake_kinematics.robot_model import Transform

# z (m) of every pose, transform and marker point: the body lies in the ground plane.
_Z = 0.0


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def pose_array(stamp: Time, frame_id: str, poses: np.ndarray) -> bytes:
    """PoseArray (serialised) of planar poses (n, 3) = (x m, y m, yaw rad)."""
    w = cdr.Writer()
    w.header(stamp.sec, stamp.nanosec, frame_id)
    values = np.asarray(poses, dtype=float).tolist()
    w.u32(len(values))
    flat: list[float] = []
    sin, cos = math.sin, math.cos
    for x, y, yaw in values:
        flat += (x, y, _Z, 0.0, 0.0, sin(0.5 * yaw), cos(0.5 * yaw))
    w.doubles(flat)
    return w.done()


def odometry(stamp: Time, frame_id: str, child_frame_id: str, pose: Sequence[float],
             velocity: Sequence[float], pose_covariance: Sequence[float] | np.ndarray = (0.0,) * 36,
             twist_covariance: Sequence[float] | np.ndarray = (0.0,) * 36) -> bytes:
    """Odometry (serialised) of one planar pose (x m, y m, yaw rad); velocity (vx m/s, vy m/s, ω rad/s) in the child frame.

    Covariances are row-major 6×6 (36 values): (x, y, z, roll, pitch, yaw) in m², rad² and
    the twist's (vx, vy, vz, ωx, ωy, ωz) in m²/s², rad²/s².
    """
    pose_cov = np.asarray(pose_covariance, dtype=float).tolist()
    twist_cov = np.asarray(twist_covariance, dtype=float).tolist()
    if len(pose_cov) != 36 or len(twist_cov) != 36:
        raise KinematicsError(f'covariances of {len(pose_cov)} and {len(twist_cov)} values; expected 36 each')
    x, y, yaw = (float(v) for v in pose)
    vx, vy, wz = (float(v) for v in velocity)
    w = cdr.Writer()
    w.header(stamp.sec, stamp.nanosec, frame_id)
    w.string(child_frame_id)
    # pose.pose, pose.covariance, twist.twist, twist.covariance: float64s back to back.
    w.doubles([x, y, _Z, 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw), *pose_cov,
               vx, vy, 0.0, 0.0, 0.0, wz, *twist_cov])
    return w.done()


def transforms(stamp: Time, planar: Sequence[Transform]) -> bytes:
    """TFMessage (serialised) of planar transforms (parent, child, x m, y m, yaw rad)."""
    w = cdr.Writer()
    w.u32(len(planar))
    sec, nanosec = stamp.sec, stamp.nanosec
    sin, cos = math.sin, math.cos
    for parent, child, x, y, yaw in planar:
        w.header(sec, nanosec, parent)
        w.string(child)
        w.doubles((float(x), float(y), _Z, 0.0, 0.0, sin(0.5 * yaw), cos(0.5 * yaw)))
    return w.done()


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


def _set_points(points: list[Point], points_xy: np.ndarray) -> None:
    """Update the Points of a marker in place to points (..., 2) in m (grown or cut to their number)."""
    values = np.asarray(points_xy, dtype=float).reshape(-1, 2).tolist()
    while len(points) < len(values):
        points.append(Point(z=_Z))
    del points[len(values):]
    for point, (x, y) in zip(points, values):
        point.x = x
        point.y = y


_BODY_MARKERS = (('crosses', Marker.LINE_LIST, 0.1, (0.2, 0.4, 0.9, 1.0)),
                 ('scale_tips', Marker.SPHERE_LIST, 0.25, (0.6, 0.6, 0.6, 1.0)),
                 ('gripping_tips', Marker.SPHERE_LIST, 0.4, (0.9, 0.1, 0.1, 1.0)))


def markers(stamp: Time, frame_id: str, poses: np.ndarray, geometry: body.CrossGeometry,
            gripping: np.ndarray, path: list[Point] | None, out: MarkerArray | None = None) -> MarkerArray:
    """MarkerArray: crosses (line list), scale tips, gripping tips (highlighted), and the body's path when given.

    ``out`` (the previous one) is updated in place: its markers and their Points are reused
    (a Marker's constructor builds a dozen sub-messages), only stamps, sizes and points change.
    """
    l = geometry.l
    ends = body.member_ends(poses, l)                          # (n+1, 2, 2)
    tips = body.scale_tips(poses, geometry.half_width)         # (n+1, 2, 2)
    scaled = (np.arange(poses.shape[0]) % 2) == 0
    grip = gripping.astype(bool) & scaled[:, None]
    plain = ~gripping.astype(bool) & scaled[:, None]
    if out is None or len(out.markers) < len(_BODY_MARKERS):
        out = MarkerArray(markers=[_marker(stamp, frame_id, ns, kind, size * l, rgba, [])
                                   for ns, kind, size, rgba in _BODY_MARKERS])
    found = out.markers
    # Per link: the centre member (front, rear), then the transverse member (left, right).
    for m, (_, _, size, _), xy in zip(found, _BODY_MARKERS,
                                      (np.concatenate([ends, tips], axis=1), tips[plain], tips[grip])):
        m.header.stamp = stamp
        m.header.frame_id = frame_id
        m.scale.x = m.scale.y = m.scale.z = size * l
        _set_points(m.points, xy)
    body_markers = list(found[:len(_BODY_MARKERS)])
    if path is None:
        if len(found) != len(body_markers):
            out.markers = body_markers
        return out
    # A LINE_STRIP needs two points: DELETE until it has them.
    action = Marker.ADD if len(path) >= 2 else Marker.DELETE
    if len(found) > len(body_markers):
        line = found[len(body_markers)]
        line.header.stamp, line.header.frame_id, line.action = stamp, frame_id, action
        line.scale.x = line.scale.y = line.scale.z = 0.05 * l
        line.points = path
    else:
        out.markers = body_markers + [_marker(stamp, frame_id, 'path', Marker.LINE_STRIP, 0.05 * l,
                                              (0.1, 0.7, 0.2, 1.0), path, action=action)]
    return out
