"""Diagnostics for every node, shaped like ROS's ``diagnostic_updater`` (Python API).

A node makes one :class:`Updater` with its period and hardware id, adds named tasks, and
each task fills a :class:`StatusWrapper` (``summary`` and ``add``, as
``diagnostic_updater.DiagnosticStatusWrapper``). The updater publishes every task's status
on ``/diagnostics`` each period, and at once on ``force_update()``. Status names are
``<fully qualified node name>: <task name>``, so several robots in one domain stay apart.
With a sourced ROS install that has ``diagnostic_updater``, ``Updater`` can be swapped for
``diagnostic_updater.Updater`` (``setHardwareID``/``add``/``force_update`` have the same
shape); the node code stays as it is.

Levels are ``DiagnosticStatus`` constants (bytes) everywhere; :func:`level_of` turns the
int levels the rclpy-free cores use into them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from snake_msgs_py import contract, qos

if TYPE_CHECKING:   # rclpy only for the type; the module is imported by nodes anyway
    from rclpy.callback_groups import CallbackGroup
    from rclpy.node import Node

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE
_BY_INT = {0: OK, 1: WARN, 2: ERROR, 3: STALE}

# Values in one status at most (a status is one line per value in every tool that shows it).
MAX_VALUES = 128


def level_of(level: int | bytes) -> bytes:
    """A DiagnosticStatus level (bytes) from an int 0..3 or a level already in bytes."""
    if isinstance(level, bytes):
        if level not in (OK, WARN, ERROR, STALE):
            raise ValueError(f'diagnostic level {level!r}; expected OK, WARN, ERROR or STALE')
        return level
    try:
        return _BY_INT[int(level)]
    except KeyError:
        raise ValueError(f'diagnostic level {level!r}; expected 0..3') from None


def _text(value: object) -> str:
    return f'{value:.6g}' if isinstance(value, float) else str(value)


class StatusWrapper:
    """A DiagnosticStatus being filled in by a task (``summary``, ``add``), as in diagnostic_updater."""

    def __init__(self, name: str, hardware_id: str = '') -> None:
        self.name = name
        self.hardware_id = hardware_id
        self.level: bytes = OK
        self.message = ''
        self.values: dict[str, str] = {}

    def summary(self, level: int | bytes, message: str) -> None:
        """Set the level and the one-line message (capped to contract.MAX_REASON_CHARS)."""
        self.level = level_of(level)
        self.message = contract.cap_reason(str(message))

    def add(self, key: str, value: object) -> None:
        """Add a key/value line (floats to 6 significant digits, texts capped)."""
        if len(self.values) < MAX_VALUES or key in self.values:
            self.values[str(key)] = contract.cap_reason(_text(value))

    def update(self, values: Mapping[str, object]) -> None:
        """Add several key/value lines."""
        for key, value in values.items():
            self.add(key, value)

    def to_msg(self) -> DiagnosticStatus:
        """The DiagnosticStatus message."""
        msg = DiagnosticStatus()
        msg.name = self.name
        msg.level = self.level
        msg.message = self.message
        msg.hardware_id = self.hardware_id
        msg.values = [KeyValue(key=k, value=v) for k, v in self.values.items()]
        return msg


Task = Callable[[StatusWrapper], object]


class Updater:
    """Publishes the node's named diagnostic tasks on /diagnostics every ``period_s`` and on demand."""

    def __init__(self, node: 'Node', period_s: float = 1.0, hardware_id: str = '',
                 callback_group: 'CallbackGroup | None' = None) -> None:
        self._node = node
        self._tasks: list[tuple[str, Task]] = []
        self.hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
        self._timer = node.create_timer(period_s, self.update, callback_group=callback_group)

    def setHardwareID(self, hardware_id: str) -> None:   # noqa: N802 (diagnostic_updater's name)
        """Set the hardware id every status carries (diagnostic_updater's spelling)."""
        self.hardware_id = hardware_id

    def add(self, name: str, task: Task) -> None:
        """Add a task: ``task(stat)`` fills ``stat`` each period."""
        self._tasks.append((name, task))

    def statuses(self) -> list[DiagnosticStatus]:
        """Run every task now and return their statuses (no publishing)."""
        prefix = self._node.get_fully_qualified_name()
        out = []
        for name, task in self._tasks:
            stat = StatusWrapper(f'{prefix}: {name}', self.hardware_id)
            task(stat)
            out.append(stat.to_msg())
        return out

    def update(self) -> None:
        """Publish every task's status now (the periodic call)."""
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = self.statuses()
        self._pub.publish(msg)

    def force_update(self) -> None:
        """Publish at once, between periods (after a state change worth telling)."""
        self.update()


def status(
    name: str,
    level: int | bytes,
    message: str,
    hardware_id: str = '',
    values: Mapping[str, object] | None = None,
) -> DiagnosticStatus:
    """One DiagnosticStatus; values are stringified (floats to 6 significant digits)."""
    stat = StatusWrapper(name, hardware_id)
    stat.summary(level, message)
    stat.update(values or {})
    return stat.to_msg()


def array(stamp: object, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """A DiagnosticArray stamped with ``stamp`` (builtin_interfaces/Time)."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
