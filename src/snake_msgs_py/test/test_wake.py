"""The outputs' rate limit on an injected clock."""

from snake_msgs_py.wake import RateGate


def passed(gate: RateGate, times: list[float]) -> list[float]:
    return [t for t in times if gate.open(t)]


def test_ticks_jittering_around_the_period_all_pass():
    # A 100 Hz timer whose ticks come up to ±2 ms off: every tick of a 100 Hz limit goes out
    # (a gate that counted from each output instead would let only every other one through).
    times = [0.01 * k + (0.002 if k % 2 else -0.002) for k in range(1, 200)]
    assert passed(RateGate(0.01), times) == times


def test_a_fast_stream_is_held_to_the_period_plus_one():
    times = [0.001 * k for k in range(10_000)]        # 1 kHz for 10 s
    out = passed(RateGate(0.25), times)
    assert len(out) <= 10.0 / 0.25 + 1
    assert len(out) >= 10.0 / 0.25 - 1
    assert min(b - a for a, b in zip(out, out[1:])) >= 0.125 - 1e-12


def test_zero_period_always_opens_and_a_new_period_applies_from_the_next_slot():
    gate = RateGate(0.0)
    assert passed(gate, [0.0, 0.0, 1e-6]) == [0.0, 0.0, 1e-6]
    gate.period_s = 1.0
    assert gate.open(1.0)
    assert not gate.open(1.4)
    assert gate.open(2.0)


# -- OneShot on a real rclpy executor (no graph: one node, its own domain) --------

import time  # noqa: E402
from typing import Iterator  # noqa: E402

import pytest  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402

from snake_msgs_py.testing import isolated_env, wait_until  # noqa: E402
from snake_msgs_py.wake import OneShot  # noqa: E402


@pytest.fixture
def node() -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(isolated_env()['ROS_DOMAIN_ID']))
    n = Node('wake_test', context=ctx, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(n)
    yield n, executor
    executor.shutdown()
    n.destroy_node()
    ctx.try_shutdown()


def spin_until(executor: SingleThreadedExecutor, condition, what: str) -> None:
    def spun():
        executor.spin_once(timeout_sec=0.02)
        return condition()
    wait_until(spun, 30.0, what)


def test_a_one_shot_fires_once_not_before_its_time(node):
    n, executor = node
    fired: list[float] = []
    shot = OneShot(n, lambda: fired.append(time.monotonic()))
    later = OneShot(n, lambda: fired.append(-1.0))   # a marker well after the first
    start = time.monotonic()
    shot.set(start + 0.05, start)
    later.set(start + 0.3, start)
    spin_until(executor, lambda: -1.0 in fired, 'the later one-shot')
    assert len([t for t in fired if t >= 0]) == 1, fired     # once, not periodically
    assert fired[0] >= start + 0.05 - 1e-3
    assert shot.due_s is None


def test_a_one_shot_set_to_none_does_not_fire_and_at_latest_keeps_the_sooner(node):
    n, executor = node
    fired: list[str] = []
    cancelled = OneShot(n, lambda: fired.append('cancelled'))
    sooner = OneShot(n, lambda: fired.append('sooner'))
    marker = OneShot(n, lambda: fired.append('marker'))
    now = time.monotonic()
    cancelled.set(now + 0.05, now)
    cancelled.set(None)
    sooner.set(now + 0.05, now)
    sooner.at_latest(now + 10.0, now)     # later than set: ignored
    assert sooner.due_s == pytest.approx(now + 0.05)
    marker.set(now + 0.3, now)
    spin_until(executor, lambda: 'marker' in fired, 'the marker')
    assert fired == ['sooner', 'marker']

