"""The driver's monotonic counters (reported on /diagnostics), shared by its parts. No rclpy."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Counters:
    """Monotonic counters reported on /diagnostics."""

    frames_sent: int = 0
    bytes_sent: int = 0
    moves_sent: int = 0
    requests_sent: int = 0
    replies: int = 0
    timeouts: int = 0
    resyncs: int = 0
    garbage_bytes: int = 0
    invalid_replies: int = 0
    unexpected_replies: int = 0
    implausible_replies: int = 0     # discarded: faster than commanded, or off the plan
    jumps_confirmed: int = 0         # a jump believed after check_replies replies agreed on it
    check_replies: int = 0           # replies taken by the start-up check
    checks_passed: int = 0           # start-up checks passed (at start and after each reconnect)
    reconnects: int = 0
    link_errors: int = 0
    targets_received: int = 0
    targets_accepted: int = 0
    targets_rejected: int = 0
    targets_coalesced: int = 0
    targets_expired: int = 0
    targets_ignored_disabled: int = 0
    followups_sent: int = 0
