"""The recorder's watch on the disk it writes to (no rclpy): free space, the bag's growth
rate, the minutes of recording left at that rate, an early WARN, and when to stop.

The recorder stops (and finalises the bag) once the free space falls below a reserve, so
the summary, the statistics and metadata.yaml still fit; a failed write on a full disk
would leave a bag without them.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from snake_msgs_py.bag.files import free_bytes

# Defaults of the recorder's parameters disk_warn_minutes and disk_reserve_mib.
DEFAULT_WARN_MINUTES = 10.0
DEFAULT_RESERVE_MIB = 64.0
# The growth rate is the bag's growth over this window (s): chunks are written about once
# per flush_period_s, so a shorter one jumps between 0 and a chunk per report.
RATE_WINDOW_S = 30.0
MIB = 1024 * 1024
_OK, _WARN, _ERROR = 0, 1, 2


@dataclass(frozen=True)
class DiskState:
    """One look at the disk: free bytes, the bag's growth (bytes/s), minutes left, verdict."""

    free_bytes: int
    rate_bytes_s: float
    minutes_left: float | None     # None while the bag does not grow
    level: int                     # 0 OK, 1 WARN, 2 ERROR (stop)
    message: str                   # '' when OK
    stop: bool

    def values(self) -> dict[str, object]:
        """Key/values for /diagnostics."""
        return {'disk_free_mib': round(self.free_bytes / MIB, 1),
                'bag_rate_kib_s': round(self.rate_bytes_s / 1024, 2),
                'disk_minutes_left': '' if self.minutes_left is None else round(self.minutes_left, 1)}


class DiskWatch:
    """Judges the disk from the bag's size at each look; ``free`` gives the free bytes."""

    def __init__(self, path: Path, warn_minutes: float = DEFAULT_WARN_MINUTES,
                 reserve_mib: float = DEFAULT_RESERVE_MIB,
                 free: Callable[[Path], int] = free_bytes) -> None:
        self.path = Path(path)
        self.warn_minutes = warn_minutes
        self.reserve_mib = reserve_mib
        self._free = free
        self._sizes: deque[tuple[float, int]] = deque()
        self.state: DiskState | None = None

    def look(self, now_s: float, bag_bytes: int) -> DiskState:
        """The disk's state now (s, monotonic), the bag being ``bag_bytes`` long."""
        sizes = self._sizes
        sizes.append((now_s, bag_bytes))
        while len(sizes) > 2 and now_s - sizes[1][0] >= RATE_WINDOW_S:
            sizes.popleft()
        t0, b0 = sizes[0]
        rate = (bag_bytes - b0) / (now_s - t0) if now_s > t0 else 0.0
        free = self._free(self.path)
        reserve = int(self.reserve_mib * MIB)
        minutes = (free - reserve) / rate / 60.0 if rate > 0 else None
        where = f'{free / MIB:.0f} MiB free on the disk of {self.path}'
        if free < reserve:
            state = DiskState(free, rate, minutes, _ERROR, (
                f'disk nearly full: {where}, below the reserve of {self.reserve_mib:g} MiB'
                ' (disk_reserve_mib); recording stopped, the bag finalised'), True)
        elif minutes is not None and minutes < self.warn_minutes:
            state = DiskState(free, rate, minutes, _WARN, (
                f'disk filling: {where}, {minutes:.1f} min of recording left at'
                f' {rate / 1024:.1f} KiB/s before the {self.reserve_mib:g} MiB reserve (warning'
                f' below {self.warn_minutes:g} min, disk_warn_minutes)'), False)
        else:
            state = DiskState(free, rate, minutes, _OK, '', False)
        self.state = state
        return state
