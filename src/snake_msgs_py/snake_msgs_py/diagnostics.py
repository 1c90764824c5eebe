"""DiagnosticStatus builders shared by every node (each node reports on /diagnostics)."""

from __future__ import annotations

from typing import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def status(
    name: str,
    level: bytes,
    message: str,
    hardware_id: str = '',
    values: Mapping[str, object] | None = None,
) -> DiagnosticStatus:
    """One DiagnosticStatus; values are stringified (floats to 6 significant digits)."""
    msg = DiagnosticStatus()
    msg.name = name
    msg.level = level
    msg.message = message
    msg.hardware_id = hardware_id
    for key, value in (values or {}).items():
        text = f'{value:.6g}' if isinstance(value, float) else str(value)
        msg.values.append(KeyValue(key=str(key), value=text))
    return msg


def array(stamp, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """A DiagnosticArray stamped with ``stamp`` (builtin_interfaces/Time)."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
