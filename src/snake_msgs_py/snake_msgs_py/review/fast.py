"""Fast CDR readers for the review's high-rate types: only the fields the review uses.

rclpy builds a Python object per nested field (a PoseArray of 5 poses is 16 objects, a
MarkerArray hundreds), which made decoding most of the review's time. These readers walk
the CDR bytes with snake_msgs_py.cdr and return light objects holding only
what analysis and export read (``header_stamp_ns`` reads the stamp of either kind). They
are used only for a topic whose schema in the bag is the installed definition
(BagReader.decoder_for chose rclpy) and whose installed type hash is the one they were
written for (Jazzy), so a changed definition falls back to the full decoders; the tests
compare them with rclpy on the same bytes.
"""

from __future__ import annotations

import struct
from types import SimpleNamespace
from typing import Any, Callable

from snake_msgs_py.bag.reader import BagReader
from snake_msgs_py.bag.schema import type_hash
from snake_msgs_py.cdr import Cursor, joint_state
from snake_msgs_py.errors import BagError

_I3 = struct.Struct('<iii')
_ODOM = struct.Struct('<7d36d6d')


class _Point:
    __slots__ = ('x', 'y', 'z', 'w')

    def __init__(self, x: float, y: float, z: float, w: float = 1.0) -> None:
        self.x, self.y, self.z, self.w = x, y, z, w


class _Pose:
    __slots__ = ('position', 'orientation')

    def __init__(self, values: tuple[float, ...]) -> None:
        self.position = _Point(values[0], values[1], values[2])
        self.orientation = _Point(values[3], values[4], values[5], values[6])


def pose_array(data: bytes) -> SimpleNamespace:
    """geometry_msgs/msg/PoseArray: header and poses (position, orientation)."""
    c = Cursor(data)
    header = c.header()
    count = c.u32()
    values = c.doubles(7 * count)
    return SimpleNamespace(header=header, poses=[_Pose(values[7 * k:7 * k + 7])
                                                 for k in range(count)])


def odometry(data: bytes) -> SimpleNamespace:
    """nav_msgs/msg/Odometry: header, child_frame_id, pose.pose and twist.twist."""
    c = Cursor(data)
    header = c.header()
    child = c.string()
    c.align(8)
    values = _ODOM.unpack_from(c.data, c.need(_ODOM.size, 'pose and twist'))  # pose, its covariance, twist
    twist = values[43:49]
    pose = _Pose(values[:7])
    linear, angular = _Point(*twist[:3]), _Point(*twist[3:])
    return SimpleNamespace(header=header, child_frame_id=child,
                           pose=SimpleNamespace(pose=pose),
                           twist=SimpleNamespace(twist=SimpleNamespace(linear=linear,
                                                                       angular=angular)))


def uint8_multi_array(data: bytes) -> SimpleNamespace:
    """std_msgs/msg/UInt8MultiArray: layout (dim: label, size, stride; data_offset) and data."""
    c = Cursor(data)
    dims = []
    for _ in range(c.u32()):  # layout.dim: label, size, stride
        label = c.string()
        size = c.u32()
        dims.append(SimpleNamespace(label=label, size=size, stride=c.u32()))
    offset = c.u32()  # data_offset
    size = c.u32()
    start = c.need(size, 'UInt8MultiArray data')
    return SimpleNamespace(data=data[start:start + size],
                           layout=SimpleNamespace(dim=dims, data_offset=offset))


def marker_array(data: bytes) -> SimpleNamespace:
    """visualization_msgs/msg/MarkerArray: per marker ns, id, type, action, points (count), text."""
    c = Cursor(data)
    markers = []
    for _ in range(c.u32()):
        c.header()
        ns = c.string()
        c.align(4)
        ident, kind, action = _I3.unpack_from(c.data, c.need(_I3.size, 'id, type, action'))
        c.skip(10, 8, 8)            # pose (7), scale (3)
        c.skip(4, 4, 4)             # color
        c.skip(2, 4, 4)             # lifetime
        c.skip(1, 1, 1)             # frame_locked
        points = c.u32()
        c.skip(points, 24, 8)
        c.skip(c.u32(), 16, 4)      # colors
        c.string()                  # texture_resource
        c.header()                  # texture: header, format, data
        c.string()
        c.skip(c.u32(), 1, 1)
        c.skip(c.u32(), 8, 4)       # uv_coordinates
        text = c.string()
        c.string()                  # mesh_resource
        c.string()                  # mesh_file: filename, data
        c.skip(c.u32(), 1, 1)
        c.skip(1, 1, 1)             # mesh_use_embedded_materials
        markers.append(SimpleNamespace(ns=ns, id=ident, type=kind, action=action,
                                       points=range(points), text=text))
    return SimpleNamespace(markers=markers)


# The Jazzy definitions these readers follow (type hashes of the installed .json files).
READERS: dict[str, tuple[str, Callable[[bytes], Any]]] = {
    'sensor_msgs/msg/JointState': (
        'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e', joint_state),
    'geometry_msgs/msg/PoseArray': (
        'RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0', pose_array),
    'nav_msgs/msg/Odometry': (
        'RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0', odometry),
    'std_msgs/msg/UInt8MultiArray': (
        'RIHS01_5687e861b8d307a5e48b7515467ae7a5fc2daf805bd0ce6d8e9e604bade9f385',
        uint8_multi_array),
    'visualization_msgs/msg/MarkerArray': (
        'RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf',
        marker_array),
}


def header_stamp_ns(msg: Any) -> int | None:
    """A decoded message's header stamp (ns since the epoch), None if it has no header."""
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def review_decoder(reader: BagReader, topic: str) -> Callable[[bytes], Any]:
    """The fastest decoder of a topic good for the review: a reader above, else decoder_for."""
    full = reader.decoder_for(topic)
    summary = reader.topics[topic]
    entry = READERS.get(summary.type)
    if entry is None or reader.decoder_names.get(topic) != 'rclpy':
        return full
    try:
        if type_hash(summary.type) != entry[0]:
            return full
    except BagError:
        return full
    reader.decoder_names[topic] = 'snake_msgs_py fast CDR'
    return entry[1]
