"""common.clocks.offset_ns: the offset between two clocks from the narrowest bracket."""

import itertools

from snake_servo_driver.common.clocks import offset_ns

AHEAD_NS = 1_000_000_000_000   # the other clock is 1000 s ahead


def test_a_read_preempted_between_the_clocks_does_not_move_the_offset():
    # First bracket: the other clock read at 10.000 s, then the process was away 3 ms
    # (its midpoint is 1.5 ms off); the second bracket is tight, read at its midpoint.
    seconds = [10.000, 10.003, 10.004, 10.005]
    others = [10_000_000_000 + AHEAD_NS, 10_004_500_000 + AHEAD_NS]
    a, b = iter(seconds), iter(others)
    assert offset_ns(lambda: next(a), lambda: next(b), samples=2) == AHEAD_NS
    # The first bracket alone is off by the 1.5 ms.
    a, b = iter(seconds), iter(others)
    assert offset_ns(lambda: next(a), lambda: next(b), samples=1) == AHEAD_NS - 1_500_000


def test_equal_clocks_give_zero():
    ticks = itertools.count()
    clock = lambda: next(ticks) * 1e-6   # noqa: E731
    assert abs(offset_ns(clock, lambda: round(clock() * 1e9))) <= 1
