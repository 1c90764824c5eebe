"""The planner's view of joint_states (no rclpy): the last two poses (deg), when they held
(s), and whether feedback has gone stale."""

from __future__ import annotations

import math
from dataclasses import dataclass

from snake_msgs_py.contract import cap_reason, json_object
from snake_msgs_py.errors import ContractError

from snake_gait.errors import PlannerError
from snake_gait.planner_types import MAX_COMMAND_WIRE_S
from snake_gait.tables import Row

# Feedback seen stale once is checked again this much later (s) before the gait holds: after
# a stall of this process the first check may run before the queued joint_states are read.
STALE_RECHECK_S = 0.01
# A joint_states stamp dates its positions when it is at most this much (s) older than the
# message's receipt (local delivery); otherwise (sim time, another host's clock) the receipt
# time does.
MAX_DELIVERY_S = 0.05


# The servo driver's /diagnostics status: its name after the namespace, and the key of its
# latest target rejection.
DRIVER_STATUS_NAME = '/servo_driver: '
DRIVER_REJECT_KEY = 'last_reject'


def driver_note(ok: bool, message: str, last_reject: str) -> str:
    """What the servo driver's report says is wrong ('' if nothing): its message when it is
    not OK, else its latest target rejection while it reports one; capped."""
    if not ok and message:
        return cap_reason(message)
    return cap_reason(f'target rejected: {last_reject}') if last_reject else ''


# The servo driver's latched configuration (servo_config): longest text read, and the key of
# a move's wire time until its first servo command has arrived.
MAX_SERVO_CONFIG_CHARS = 1 << 16
# The same bound on the serialised message (bytes): CDR header and length, up to 4 UTF-8
# bytes a character, the terminating NUL; a longer message is refused unread.
MAX_SERVO_CONFIG_BYTES = 4 + 4 + 4 * MAX_SERVO_CONFIG_CHARS + 1
COMMAND_WIRE_KEY = 'first_command_wire_s'


def command_wire_s(text: str) -> float | None:
    """The wire time (s) of a move's first servo command from servo_config's JSON text, None
    if the driver does not say; PlannerError naming what is wrong with the text."""
    try:
        config = json_object(text, 'servo_config', MAX_SERVO_CONFIG_CHARS)
    except ContractError as err:
        raise PlannerError(str(err)) from err
    value = config.get(COMMAND_WIRE_KEY)
    if value is None:
        return None
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or not 0.0 <= value <= MAX_COMMAND_WIRE_S):
        raise PlannerError(f'servo_config {COMMAND_WIRE_KEY} {cap_reason(repr(value))}; expected'
                           f' 0..{MAX_COMMAND_WIRE_S:g} s')
    return float(value)


def report_time_s(receipt_s: float, delivery_s: float) -> float:
    """When (s, on the receipt clock) a report's positions held: its receipt minus its
    delivery delay (receipt minus stamp, s) when that is plausible, else its receipt."""
    return receipt_s - delivery_s if 0.0 <= delivery_s <= MAX_DELIVERY_S else receipt_s


@dataclass
class Feedback:
    """The measured pose (deg), when it held (s), the report before it, and a stale sighting."""

    pose: Row | None = None
    at_s: float | None = None
    previous: Row | None = None
    previous_s: float | None = None
    stale_seen_s: float | None = None

    def age_s(self, now_s: float) -> float | None:
        """Seconds since the last report, None if none came."""
        return None if self.at_s is None else now_s - self.at_s

    def is_fresh(self, now_s: float, max_age_s: float) -> bool:
        """True if a report came within max_age_s."""
        age = self.age_s(now_s)
        return age is not None and age <= max_age_s

    def record(self, now_s: float, pose: Row, max_age_s: float) -> bool:
        """Take a pose that held at now_s; True if it resumes feedback (none, or stale, before)."""
        resumed = not self.is_fresh(now_s, max_age_s)
        self.previous, self.previous_s = (None, None) if resumed else (self.pose, self.at_s)
        self.pose, self.at_s, self.stale_seen_s = pose, now_s, None
        return resumed

    def stale_twice(self, now_s: float, max_age_s: float) -> bool:
        """True once feedback that had come is stale on two checks in a row (the first one
        only notes it: after a stall of this process the queued reports may be unread)."""
        age = self.age_s(now_s)
        if age is None or age <= max_age_s:
            return False
        if self.stale_seen_s is None or now_s <= self.stale_seen_s:
            self.stale_seen_s = now_s
            return False
        return True

    def next_check_s(self, max_age_s: float) -> float | None:
        """When (s) feedback goes stale, or is checked again once seen stale; None before any."""
        if self.at_s is None:
            return None
        if self.stale_seen_s is not None:
            return self.stale_seen_s + STALE_RECHECK_S
        return self.at_s + max_age_s + 1e-6

    def resume_refusal(self, now_s: float, max_age_s: float) -> str:
        """Why a gait cannot resume from the measured pose now (feedback had come, then went stale), or ''."""
        age = self.age_s(now_s)
        if age is not None and not self.is_fresh(now_s, max_age_s):
            return (f'joint_states stale (last {age:.1f} s ago, limit {max_age_s:g} s): cannot'
                    ' resume from the measured pose until feedback returns')
        return ''
