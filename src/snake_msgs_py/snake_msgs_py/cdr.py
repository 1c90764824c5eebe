"""CDR encoding (XCDR1, little endian) of the fixed-shape messages published at high rate.

rclpy turns a Python message into its C struct field by field; for a PoseArray of five
poses that costs more than everything else on the kinematics node's output path. rclpy
also publishes ``bytes`` as an already serialized message, so the node encodes these few
types itself. The bytes are exactly what rclpy's own serialization gives (tested against
``rclpy.serialization.serialize_message``), so subscribers, bags and tools see no difference.
No rclpy here.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from snake_msgs_py.errors import ContractError

# Representation identifier CDR_LE and two option bytes (OMG DDS-XTypes, 7.6.3.1.2).
ENCAPSULATION_CDR_LE = b'\x00\x01\x00\x00'
_INT32_MIN, _INT32_MAX = -(2 ** 31), 2 ** 31 - 1
_UINT32_MAX = 2 ** 32 - 1
COVARIANCE_SIZE = 36


class CdrWriter:
    """Appends CDR primitives, each aligned to its size from the end of the encapsulation header."""

    def __init__(self) -> None:
        self._parts: list[bytes] = [ENCAPSULATION_CDR_LE]
        self._size = 0

    def _put(self, data: bytes, align: int) -> None:
        pad = -self._size % align
        if pad:
            self._parts.append(b'\x00' * pad)
        self._parts.append(data)
        self._size += pad + len(data)

    def int32(self, value: int) -> None:
        """A signed 32-bit integer."""
        if not _INT32_MIN <= value <= _INT32_MAX:
            raise ContractError(f'int32 value {value!r} is out of range')
        self._put(struct.pack('<i', value), 4)

    def uint32(self, value: int) -> None:
        """An unsigned 32-bit integer (also sequence lengths)."""
        if not 0 <= value <= _UINT32_MAX:
            raise ContractError(f'uint32 value {value!r} is out of range')
        self._put(struct.pack('<I', value), 4)

    def string(self, text: str) -> None:
        """A string: length including the terminating NUL, the UTF-8 bytes, the NUL."""
        data = text.encode('utf-8') + b'\x00'
        self.uint32(len(data))
        self._put(data, 1)

    def boolean(self, value: bool) -> None:
        """A bool (one byte)."""
        self._put(b'\x01' if value else b'\x00', 1)

    def float32s(self, values: Sequence[float]) -> None:
        """Consecutive float32 fields (no length)."""
        self._put(struct.pack(f'<{len(values)}f', *values), 4)

    def float64s(self, values: Sequence[float] | np.ndarray) -> None:
        """Consecutive float64 fields or a fixed-size float64 array (no length); arrays are flattened."""
        if isinstance(values, np.ndarray):
            data = np.ascontiguousarray(values, dtype='<f8').tobytes()
        else:
            data = struct.pack(f'<{len(values)}d', *values)
        self._put(data, 8)

    def getvalue(self) -> bytes:
        """The serialized message, encapsulation header included."""
        return b''.join(self._parts)


def _header(w: CdrWriter, sec: int, nanosec: int, frame_id: str) -> None:
    w.int32(sec)
    w.uint32(nanosec)
    w.string(frame_id)


def pose_array(sec: int, nanosec: int, frame_id: str,
               poses: Sequence[Sequence[float]]) -> bytes:
    """geometry_msgs/msg/PoseArray; each pose (x, y, z m, qx, qy, qz, qw)."""
    w = CdrWriter()
    _header(w, sec, nanosec, frame_id)
    w.uint32(len(poses))
    flat = [v for pose in poses for v in pose]
    if len(flat) != 7 * len(poses):
        raise ContractError(f'poses of {len(flat)} values in all; expected 7 per pose '
                            '(x, y, z, qx, qy, qz, qw)')
    if flat:
        w.float64s(flat)
    return w.getvalue()


def odometry(sec: int, nanosec: int, frame_id: str, child_frame_id: str,
             pose: Sequence[float], twist: Sequence[float],
             pose_covariance: Sequence[float] = (0.0,) * COVARIANCE_SIZE,
             twist_covariance: Sequence[float] = (0.0,) * COVARIANCE_SIZE) -> bytes:
    """nav_msgs/msg/Odometry; pose (x, y, z m, qx, qy, qz, qw), twist (vx, vy, vz m/s, ωx, ωy, ωz rad/s)."""
    if len(pose) != 7 or len(twist) != 6:
        raise ContractError(f'pose of {len(pose)} and twist of {len(twist)} values; expected 7 and 6')
    if len(pose_covariance) != COVARIANCE_SIZE or len(twist_covariance) != COVARIANCE_SIZE:
        raise ContractError(f'covariances of {len(pose_covariance)} and {len(twist_covariance)} '
                            f'values; expected {COVARIANCE_SIZE} each')
    w = CdrWriter()
    _header(w, sec, nanosec, frame_id)
    w.string(child_frame_id)
    w.float64s([*pose, *pose_covariance, *twist, *twist_covariance])
    return w.getvalue()


@dataclass(frozen=True)
class PointsMarker:
    """A visualization_msgs/msg/Marker drawn from its points alone (lists, strips, spheres).

    Identity pose, one scale for x, y and z (m), RGBA colour, lifetime 0 (forever); ``xyz``
    holds the points in m, flat (x0, y0, z0, x1, ...) or as an array of shape (k, 3). Every
    other field is empty.
    """

    ns: str
    type: int
    scale: float
    color: tuple[float, float, float, float]
    xyz: Sequence[float] | np.ndarray
    action: int = 0
    id: int = 0


def _empty_header(w: CdrWriter) -> None:
    _header(w, 0, 0, '')


def marker_array(sec: int, nanosec: int, frame_id: str, markers: Sequence[PointsMarker]) -> bytes:
    """visualization_msgs/msg/MarkerArray of points-only markers, all stamped and framed alike."""
    w = CdrWriter()
    w.uint32(len(markers))
    for m in markers:
        coords = m.xyz.size if isinstance(m.xyz, np.ndarray) else len(m.xyz)
        if coords % 3:
            raise ContractError(f'marker {m.ns!r}: {coords} coordinates; expected x, y, z per point')
        _header(w, sec, nanosec, frame_id)
        w.string(m.ns)
        w.int32(m.id)
        w.int32(m.type)
        w.int32(m.action)
        w.float64s((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, m.scale, m.scale, m.scale))  # pose, scale
        w.float32s(m.color)
        w.int32(0)                  # lifetime
        w.uint32(0)
        w.boolean(False)            # frame_locked
        w.uint32(coords // 3)       # points
        if coords:
            w.float64s(m.xyz)
        w.uint32(0)                 # colors
        w.string('')                # texture_resource
        _empty_header(w)            # texture: header, format, data
        w.string('')
        w.uint32(0)
        w.uint32(0)                 # uv_coordinates
        w.string('')                # text
        w.string('')                # mesh_resource
        w.string('')                # mesh_file: filename, data
        w.uint32(0)
        w.boolean(False)            # mesh_use_embedded_materials
    return w.getvalue()
