"""ROS messages of the kinematics node built from numpy arrays (message types only, no rclpy).

All three are built as serialized CDR (snake_msgs_py.cdr), which rclpy publishes as is:
building message objects cost more than the rest of the node's output path, and the markers'
path grows to thousands of points over a long run.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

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
             velocity: Sequence[float], pose_covariance: Sequence[float] | np.ndarray = (0.0,) * 36,
             twist_covariance: Sequence[float] | np.ndarray = (0.0,) * 36) -> bytes:
    """Serialized Odometry (CDR) of one planar pose (x m, y m, yaw rad); velocity (vx m/s, vy m/s, ω rad/s) in the child frame.

    Covariances are row-major 6×6 (36 values): (x, y, z, roll, pitch, yaw) in m², rad² and
    the twist's (vx, vy, vz, ωx, ωy, ωz) in m²/s², rad²/s².
    """
    x, y, yaw = (float(v) for v in pose)
    _, _, qz, qw = yaw_to_quaternion(yaw)
    vx, vy, wz = (float(v) for v in velocity)
    return cdr.odometry(stamp.sec, stamp.nanosec, frame_id, child_frame_id,
                        (x, y, 0.0, 0.0, 0.0, qz, qw), (vx, vy, 0.0, 0.0, 0.0, wz),
                        _floats(pose_covariance), _floats(twist_covariance))


def _floats(values: Sequence[float] | np.ndarray) -> Sequence[float]:
    return values.tolist() if isinstance(values, np.ndarray) else values


def _xyz(points_xy: np.ndarray) -> np.ndarray:
    """Points (..., 2) in m as an array (k, 3) in the ground plane."""
    xy = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    out = np.empty((xy.shape[0], 3))
    out[:, :2] = xy
    out[:, 2] = _Z
    return out


def markers(stamp: Time, frame_id: str, poses: np.ndarray, geometry: body.CrossGeometry,
            gripping: np.ndarray, path: np.ndarray) -> bytes:
    """Serialized MarkerArray: crosses (line list), scale tips, gripping tips (highlighted), the body's path (k, 2)."""
    l = geometry.l
    ends = body.member_ends(poses, l)                          # (n+1, 2, 2)
    tips = body.scale_tips(poses, geometry.half_width)         # (n+1, 2, 2)
    # Per link: the centre member (front, rear), then the transverse member (left, right).
    crosses = _xyz(np.concatenate([ends, tips], axis=1))
    scaled = (np.arange(poses.shape[0]) % 2) == 0
    grip = gripping.astype(bool) & scaled[:, None]
    plain = ~gripping.astype(bool) & scaled[:, None]
    path_xy = np.asarray(path, dtype=float).reshape(-1, 2)
    specs = [
        cdr.PointsMarker('crosses', Marker.LINE_LIST, 0.1 * l, (0.2, 0.4, 0.9, 1.0), crosses),
        cdr.PointsMarker('scale_tips', Marker.SPHERE_LIST, 0.25 * l, (0.6, 0.6, 0.6, 1.0),
                         _xyz(tips[plain])),
        cdr.PointsMarker('gripping_tips', Marker.SPHERE_LIST, 0.4 * l, (0.9, 0.1, 0.1, 1.0),
                         _xyz(tips[grip])),
        # A LINE_STRIP needs two points; an empty SPHERE_LIST is fine.
        cdr.PointsMarker('path', Marker.LINE_STRIP, 0.05 * l, (0.1, 0.7, 0.2, 1.0),
                         _xyz(path_xy),
                         action=Marker.ADD if path_xy.shape[0] >= 2 else Marker.DELETE),
    ]
    return cdr.marker_array(stamp.sec, stamp.nanosec, frame_id, specs)
