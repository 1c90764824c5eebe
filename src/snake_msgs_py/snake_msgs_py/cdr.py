"""A reader and a writer of serialised ROS 2 messages (XCDR1, little endian) for the few types on a hot path.

rclpy's deserialize_message builds the full message through its generated classes, whose
setters check every field: about 20 µs for a four-joint JointState in a loop here, but
200–260 µs on its first call after the process slept (a node woken at 30 Hz always is),
against 85–125 µs for this reader (``python -m snake_msgs_py.cdr`` measures both). The bag review uses it for its
high-rate types, and the nodes for the joint vectors that come through an intake (``Batch``
of serialised messages). Every read checks that its bytes are there, so a message of n bytes
costs O(n) whatever its lengths say, and a bad one raises CdrError naming what and where;
text is read more strictly than rclpy does (Cursor.string). The tests compare it with rclpy
on the same bytes.

Writing is the same from the other side: rclpy builds a message object through the same
setters and converts every field again when it publishes it. Building and publishing a
four-joint JointState took 250–280 µs as an object on the first call after a sleep, and
180–205 µs as bytes from :class:`Writer`; in a loop both take 13–30 µs (``python -m
snake_msgs_py.cdr`` measures both, three runs). The nodes publish their high-rate outputs
that way. The tests read what it writes with rclpy's deserialize_message.
"""

from __future__ import annotations

import struct
from types import SimpleNamespace
from typing import Sequence

from snake_msgs_py.errors import CdrError

# The encapsulation header rclpy and Fast DDS write on this platform: CDR, little endian.
CDR_LE = b'\x00\x01'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class Cursor:
    """A read position in one serialised message (alignment counts from the end of its 4-byte header)."""

    __slots__ = ('data', 'pos')

    def __init__(self, data: bytes) -> None:
        if len(data) < 4:
            raise CdrError(f'serialised message of {len(data)} bytes; expected at least 4')
        if data[:2] != CDR_LE:
            raise CdrError(f'serialised message with encapsulation 0x{data[:2].hex()};'
                           f' expected 0x{CDR_LE.hex()} (CDR, little endian)')
        self.data = data
        self.pos = 4

    def align(self, size: int) -> None:
        """Move past the padding before a value of ``size`` bytes."""
        self.pos += -(self.pos - 4) % size

    def need(self, size: int, what: str) -> int:
        """The position of ``size`` bytes of ``what`` (advanced past them); CdrError if the message ends first."""
        start = self.pos
        if size > len(self.data) - start:
            raise self._past_end(size, start, what)
        self.pos = start + size
        return start

    def _past_end(self, size: int, start: int, what: str) -> CdrError:
        return CdrError(f'{what} of {size} bytes at byte {start} runs past the end of the'
                        f' {len(self.data)}-byte message')

    # u32, string, skip and header are the readers' most frequent calls (every length,
    # name and header; a MarkerArray has dozens): alignment and bounds are written out in them.
    def u32(self) -> int:
        """An unsigned 32-bit value (a length or a field)."""
        start = self.pos + (-self.pos & 3)   # aligned to 4 from the header's end (also at 4)
        if start + 4 > len(self.data):
            raise self._past_end(4, start, 'uint32')
        self.pos = start + 4
        value: int = _U32.unpack_from(self.data, start)[0]
        return value

    def string(self) -> str:
        """A string: its length with the terminating NUL, then UTF-8 text and the NUL.

        Stricter than rclpy, which decodes up to the first NUL and replaces bytes that are
        not UTF-8: a string without its NUL, with a NUL inside or with bytes that are not
        UTF-8 is refused, so that no malformed name can read as a valid one.
        """
        size = self.u32()
        start = self.pos
        end = start + size
        data = self.data
        if end > len(data):
            raise self._past_end(size, start, 'string')
        self.pos = end
        if size == 0:
            return ''
        text = data[start:end - 1]
        if data[end - 1] != 0 or 0 in text:
            raise CdrError(f'string of {size} bytes at byte {start} does not end at its one NUL')
        try:
            return text.decode('utf-8')
        except UnicodeDecodeError as err:
            raise CdrError(f'string of {size} bytes at byte {start} is not UTF-8: {err.reason}') from err

    def skip(self, count: int, size: int, align: int) -> None:
        """Pass over ``count`` values of ``size`` bytes aligned to ``align``."""
        if count:
            start = self.pos + (-(self.pos - 4) % align)
            end = start + count * size
            if end > len(self.data):
                raise self._past_end(count * size, start, 'sequence')
            self.pos = end

    def doubles(self, count: int) -> tuple[float, ...]:
        """``count`` float64 values."""
        if not count:
            return ()
        self.align(8)
        return struct.unpack_from(f'<{count}d', self.data, self.need(8 * count, 'float64 sequence'))

    def header(self) -> SimpleNamespace:
        """std_msgs/Header: stamp (sec, nanosec) and frame_id."""
        start = self.pos + (-self.pos & 3)
        if start + 8 > len(self.data):
            raise self._past_end(8, start, 'stamp')
        self.pos = start + 8
        sec, nanosec = _STAMP.unpack_from(self.data, start)
        return SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec),
                               frame_id=self.string())


class Writer:
    """A serialised message being built: the 4-byte header, then each field at its alignment."""

    __slots__ = ('buf',)

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE + b'\x00\x00')

    def align(self, size: int) -> None:
        """Pad with zeros to the alignment of a value of ``size`` bytes."""
        pad = -(len(self.buf) - 4) % size
        if pad:
            self.buf += bytes(pad)

    def u32(self, value: int) -> None:
        """An unsigned 32-bit value (a length or a field)."""
        self.align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        """A string: its UTF-8 length with the NUL, the text, the NUL; CdrError for a NUL inside."""
        data = text.encode('utf-8')
        if 0 in data:
            raise CdrError(f'string of {len(data)} bytes has a NUL inside; a reader would cut it there')
        self.u32(len(data) + 1)
        self.buf += data
        self.buf += b'\x00'

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        """std_msgs/Header: stamp (s, ns) and frame_id."""
        self.align(4)
        self.buf += _STAMP.pack(sec, nanosec)
        self.string(frame_id)

    def doubles(self, values: Sequence[float]) -> None:
        """float64 values (a fixed array or a sequence's elements, after its length)."""
        count = len(values)
        if count:
            self.align(8)
            self.buf += struct.pack(f'<{count}d', *values)

    def octets(self, data: bytes) -> None:
        """A uint8 sequence: its length, then the bytes."""
        self.u32(len(data))
        self.buf += data

    def done(self) -> bytes:
        """The serialised message."""
        return bytes(self.buf)


def write_joint_state(sec: int, nanosec: int, names: Sequence[str], positions: Sequence[float],
                      velocities: Sequence[float] = (), efforts: Sequence[float] = (),
                      frame_id: str = '') -> bytes:
    """sensor_msgs/msg/JointState serialised: stamp (s, ns), names, positions, velocities, efforts."""
    w = Writer()
    w.header(sec, nanosec, frame_id)
    w.u32(len(names))
    for name in names:
        w.string(name)
    for values in (positions, velocities, efforts):
        w.u32(len(values))
        w.doubles(values)
    return w.done()


def joint_state(data: bytes) -> SimpleNamespace:
    """sensor_msgs/msg/JointState (header, name, position, velocity, effort) with rclpy's field names."""
    c = Cursor(data)
    header = c.header()
    # Each name takes at least 4 bytes, so a count past the message ends the loop within them.
    names = [c.string() for _ in range(c.u32())]
    position = c.doubles(c.u32())
    velocity = c.doubles(c.u32())
    effort = c.doubles(c.u32())
    return SimpleNamespace(header=header, name=names, position=position, velocity=velocity,
                           effort=effort)


def _measure() -> None:
    """Print both readers' time for one JointState, hot (in a loop) and after a sleep (µs)."""
    import statistics
    import time

    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    raw = serialize_message(JointState(name=[f'joint_{i}' for i in range(1, 5)],
                                       position=[0.1, 0.2, -0.3, 0.4], velocity=[1.0] * 4))
    readers = {'snake_msgs_py.cdr': joint_state,
               'rclpy deserialize_message': lambda data: deserialize_message(data, JointState)}
    for name, read in readers.items():
        hot_start = time.perf_counter()
        for _ in range(2000):
            read(raw)
        hot_us = (time.perf_counter() - hot_start) / 2000 * 1e6
        after_sleep = []
        for _ in range(40):
            time.sleep(0.03)
            start = time.perf_counter()
            read(raw)
            after_sleep.append((time.perf_counter() - start) * 1e6)
        print(f'{name}: {hot_us:.1f} µs in a loop, {statistics.median(after_sleep):.1f} µs'
              ' (median of 40) as the first call after a 30 ms sleep')


def _measure_publish() -> None:
    """Print the time to build and publish one JointState, as a message object and as bytes (µs)."""
    import statistics
    import time

    import rclpy
    from sensor_msgs.msg import JointState

    names = [f'joint_{i}' for i in range(1, 5)]
    positions, velocities = [0.1, 0.2, -0.3, 0.4], [1.0] * 4

    def as_object() -> JointState:
        msg = JointState(name=names, position=positions, velocity=velocities)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 5, 6
        return msg

    rclpy.init()
    try:
        node = rclpy.create_node('cdr_publish_measure')
        pub = node.create_publisher(JointState, 'cdr_publish_measure', 1)
        builders = {'a message object': as_object,
                    'bytes (Writer)': lambda: write_joint_state(5, 6, names, positions, velocities)}
        for name, build in builders.items():
            hot_start = time.perf_counter()
            for _ in range(2000):
                pub.publish(build())
            hot_us = (time.perf_counter() - hot_start) / 2000 * 1e6
            after_sleep = []
            for _ in range(40):
                time.sleep(0.03)
                start = time.perf_counter()
                pub.publish(build())
                after_sleep.append((time.perf_counter() - start) * 1e6)
            print(f'build and publish {name}: {hot_us:.1f} µs in a loop, '
                  f'{statistics.median(after_sleep):.1f} µs (median of 40) as the first call after a 30 ms sleep')
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    _measure()
    _measure_publish()
