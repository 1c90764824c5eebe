"""Moving a reading of one clock onto another (no rclpy): the offset between two clocks.

Two clocks cannot be read at the same instant; a process preempted between the two reads
(a busy machine) makes the offset wrong by as long as it was away. So the offset comes from
the narrowest of a few brackets (s clock, other clock, s clock), taken at their midpoint.
"""

from __future__ import annotations

from typing import Callable

# Brackets taken per offset: the narrowest is used.
SAMPLES = 3


def offset_ns(clock_s: Callable[[], float], other_ns: Callable[[], int], samples: int = SAMPLES) -> int:
    """``other_ns()`` minus ``clock_s()`` in ns, now (add it to a ``clock_s`` reading × 1e9)."""
    best: tuple[float, int] | None = None
    for _ in range(max(1, samples)):
        before = clock_s()
        other = other_ns()
        after = clock_s()
        if best is None or after - before < best[0]:
            best = (after - before, other - round((before + after) / 2 * 1e9))
    assert best is not None
    return best[1]
