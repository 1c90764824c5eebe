"""What the servo_driver node needs from a board's core (no rclpy): one interface, two cores.

``sc16a.core.SC16ACore`` drives the SC16A on a byte stream it schedules itself;
``dynamixel.core.DynamixelCore`` drives a Dynamixel bus through ROBOTIS's SDK
(request/response). Both keep limits, e-stop and the newest target in
``common.targets.TargetQueue``, reconnect with ``common.reconnect.Reconnect``, and build
/diagnostics with ``common.report``; the node only sees ``ServoCore``. A third board is one
new subpackage: its core (implementing ``ServoCore``; ``CoreBase`` gives the shared parts),
its params module (``common.params.BoardParams``: parameters, core construction, texts,
run-time changes), and one entry in ``boards.BOARDS`` (the one list of boards).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, Sequence

if TYPE_CHECKING:
    from snake_servo_driver.common.reconnect import Reconnect
    from snake_servo_driver.common.targets import TargetQueue


class Written(bytes):
    """Bytes written to the device, with ``before`` and ``after``: the core's monotonic clock
    (s) around the write call, between which the device got them. A bytes object to every
    other reader (servo_commands)."""

    before: float
    after: float

    def __new__(cls, data: bytes, before: float, after: float) -> 'Written':
        chunk = super().__new__(cls, data)
        chunk.before, chunk.after = before, after
        return chunk


@dataclass(frozen=True)
class JointSample:
    """One measured joint vector: read at clock time ``t`` (s), SI units, joint order;
    ``velocities_rad_s`` and ``efforts_nm`` empty where the board does not measure them."""

    t: float
    positions_rad: tuple[float, ...]
    velocities_rad_s: tuple[float, ...] = ()
    efforts_nm: tuple[float, ...] = ()


class ServoCore(Protocol):
    """A board's driver core as the node uses it (times are the core's monotonic clock, s)."""

    config: Any       # the core's own config dataclass; every one has ``port`` and ``poll_rate_hz``

    @property
    def task_name(self) -> str:
        """The /diagnostics task name."""

    @property
    def is_open(self) -> bool:
        """True while the device is open."""

    @property
    def link_state(self) -> str:
        """What the device connection is doing ('open', or why not)."""

    @property
    def checked(self) -> bool:
        """True once the start-up check of this connection passed (targets may be sent)."""

    @property
    def check_s(self) -> float | None:
        """How long the last start-up check took (s)."""

    def check_state(self) -> str:
        """Why targets are held back ('' once the check passed)."""

    def submit_target(self, names: Sequence[str], positions_rad: Sequence[float],
                      velocities_rad_s: Sequence[float], now: float) -> str:
        """Queue a target (newest wins); '' if accepted, else the rejection reason."""

    def refuse_target(self, reason: str, now: float) -> str:
        """Count a target refused unread (too big to be valid); the rejection reason."""

    def set_enabled(self, enabled: bool) -> None:
        """Enable output; False is the emergency stop."""

    def service(self, now: float | None = None) -> None:
        """Do all device work that is due now (bounded in time)."""

    def next_due_s(self, now: float) -> float | None:
        """When (s) service() next has work if no byte and no target arrives; None: only they start work."""

    def read_from_s(self, now: float) -> float:
        """When (s) to wait on fileno() again: once the awaited reply bytes can have arrived (≤ now: at once)."""

    def fileno(self) -> int | None:
        """The open port's descriptor to wait on for reply bytes (None: closed, or read inside each call)."""

    def take_written(self) -> list[bytes]:
        """The byte chunks written since the last call (for servo_commands)."""

    def sample(self, now: float) -> JointSample | None:
        """A new measured joint vector since the last call (None if none)."""

    def reboot(self) -> tuple[bool, str]:
        """Reboot servos that report a hardware error: (success, what was done)."""

    def check_limit_change(self, limit_deg: float) -> None:
        """SafetyError if ``limit_deg`` is out of range or would loosen the current limit."""

    def set_limit_deg(self, limit_deg: float) -> None:
        """Tighten the joint limit (deg)."""

    def set_port(self, port: str) -> None:
        """Switch to another device path (checked again before any target is sent)."""

    def status(self, now: float) -> tuple[int, str]:
        """Overall diagnostic level (DiagnosticStatus int) and message."""

    def values(self, now: float) -> dict[str, object]:
        """Diagnostic key/values."""

    def close(self) -> None:
        """Close the device."""


class CoreBase:
    """The ServoCore parts every board shares: the target queue (limits, e-stop, newest
    target), the reopen policy, and the bytes written since the last take_written()."""

    targets: TargetQueue
    reconnect: Reconnect
    _written: list[bytes]

    @property
    def link_state(self) -> str:
        """What the device connection is doing ('open', or why not)."""
        return self.reconnect.state

    @property
    def enabled(self) -> bool:
        """False while the emergency stop holds."""
        return self.targets.enabled

    def submit_target(self, names: Sequence[str], positions_rad: Sequence[float],
                      velocities_rad_s: Sequence[float], now: float) -> str:
        """Queue a target (newest wins); '' if accepted, else the rejection reason."""
        return self.targets.submit(names, positions_rad, velocities_rad_s, now)

    def refuse_target(self, reason: str, now: float) -> str:
        """Count a target refused unread (too big to be valid); the rejection reason."""
        return self.targets.refuse(reason, now)

    def check_limit_change(self, limit_deg: float) -> None:
        """SafetyError if ``limit_deg`` is out of range or would loosen the current limit."""
        self.targets.check_limit_change(limit_deg)

    def take_written(self) -> list[bytes]:
        """The byte chunks written since the last call (for servo_commands)."""
        out, self._written = self._written, []
        return out
