"""The outputs' rate limit on an injected clock; one-shots and hand-overs on both of rclpy's executors."""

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


# -- OneShot and Handoff on a real rclpy executor (no graph: one node, its own domain) ----

import threading  # noqa: E402
import time  # noqa: E402
from typing import Any, Iterator  # noqa: E402

import pytest  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.timer import Timer  # noqa: E402

from snake_msgs_py.testing import isolated_env, wait_until  # noqa: E402
from snake_msgs_py.wake import Handoff, OneShot  # noqa: E402

KINDS = ['python', 'events']


@pytest.fixture
def context() -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(isolated_env()['ROS_DOMAIN_ID']))
    yield ctx
    ctx.try_shutdown()


def make_executor(kind: str, ctx: Context) -> Any:
    return EventsExecutor(context=ctx) if kind == 'events' else SingleThreadedExecutor(context=ctx)


@pytest.fixture(params=KINDS)
def node(request: pytest.FixtureRequest, context: Context) -> Iterator[tuple[Node, Any]]:
    """A node on either executor, spun in short slices as runtime.spin does."""
    n = Node('wake_test', context=context, start_parameter_services=False)
    executor = make_executor(request.param, context)
    executor.add_node(n)
    yield n, executor
    executor.shutdown(timeout_sec=2.0)
    n.destroy_node()


def spin_until(executor: Any, condition, what: str) -> None:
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
    shot.set(start + 0.05)
    later.set(start + 0.3)
    spin_until(executor, lambda: -1.0 in fired, 'the later one-shot')
    assert len([t for t in fired if t >= 0]) == 1, fired     # once, not periodically
    assert fired[0] >= start + 0.05
    assert shot.due_s is None


def test_a_one_shot_set_to_none_does_not_fire_and_at_latest_keeps_the_sooner(node):
    n, executor = node
    fired: list[str] = []
    cancelled = OneShot(n, lambda: fired.append('cancelled'))
    sooner = OneShot(n, lambda: fired.append('sooner'))
    marker = OneShot(n, lambda: fired.append('marker'))
    now = time.monotonic()
    cancelled.set(now + 0.05)
    cancelled.set(None)
    sooner.set(now + 0.05)
    sooner.at_latest(now + 10.0)     # later than set: ignored
    assert sooner.due_s == pytest.approx(now + 0.05)
    marker.set(now + 0.3)
    spin_until(executor, lambda: 'marker' in fired, 'the marker')
    assert fired == ['sooner', 'marker']


def test_a_one_shot_moved_later_after_its_alarm_went_off_waits_for_the_new_time(node):
    n, executor = node
    fired: list[float] = []
    shot = OneShot(n, lambda: fired.append(time.monotonic()))
    marker = OneShot(n, lambda: fired.append(-1.0))
    now = time.monotonic()
    shot.set(now)          # its alarm posts at once ...
    time.sleep(0.05)       # ... while the executor is not spun (the post waits in its queue)
    moved = time.monotonic() + 0.2
    shot.set(moved)        # ... and the node moves it later before the post runs
    marker.set(moved + 0.2)
    spin_until(executor, lambda: -1.0 in fired, 'the marker')
    assert len(fired) == 2 and fired[0] >= moved, (fired, moved)


def test_no_rclpy_timer_is_reset_while_one_shots_fire_on_a_spinning_node(node, monkeypatch):
    """The EventsExecutor of rclpy 7.1 mis-times the timers of a clock whose timers are reset
    while it spins (wake.py): one-shots set again and again must not reset any."""
    n, executor = node
    resets: list[Timer] = []
    real_reset = Timer.reset
    monkeypatch.setattr(Timer, 'reset', lambda self: (resets.append(self), real_reset(self))[1])
    fired: list[int] = []
    shots: list[OneShot] = []

    def again(i: int) -> None:
        fired.append(i)
        if len(fired) < 60:
            shots[i].set(time.monotonic() + 0.002 * (i + 1))
    shots.extend(OneShot(n, lambda i=i: again(i)) for i in range(3))
    for shot in shots:
        shot.set(time.monotonic())
    spin_until(executor, lambda: len(fired) >= 60, '60 one-shot fires')
    assert resets == []


def test_a_one_shot_set_before_the_node_is_on_an_executor_fires_once_it_spins(context):
    for kind in KINDS:
        n = Node(f'early_{kind}', context=context, start_parameter_services=False)
        fired: list[str] = []
        shot = OneShot(n, lambda: fired.append('fired'))
        shot.set(time.monotonic())
        # The alarm posts at once; with no executor yet, the node's stopped timer takes it.
        wait_until(lambda: shot.handoff._timer.time_until_next_call() is not None, 30.0,
                   'the post through the timer')
        executor = make_executor(kind, context)
        executor.add_node(n)
        try:
            spin_until(executor, lambda: fired == ['fired'], f'the early one-shot ({kind})')
        finally:
            executor.shutdown(timeout_sec=2.0)
            n.destroy_node()


@pytest.mark.parametrize('kind', KINDS)
def test_what_a_one_shots_callback_raises_reaches_the_spinner(context, kind):
    n = Node('raiser', context=context, start_parameter_services=False)
    executor = make_executor(kind, context)
    executor.add_node(n)

    def boom() -> None:
        raise RuntimeError('the wake callback failed')
    try:
        OneShot(n, boom).set(time.monotonic())
        # Not a crash of the process (a task's exception would make rclpy 7.1's
        # EventsExecutor segfault): the spinner sees it, as a callback's.
        with pytest.raises(RuntimeError, match='the wake callback failed'):
            wait_until(lambda: executor.spin_once(timeout_sec=0.05), 30, 'the exception')
    finally:
        executor.shutdown(timeout_sec=2.0)
        n.destroy_node()


def test_a_handoff_posted_from_another_thread_runs_on_the_spinning_thread(node):
    n, executor = node
    ran_on: list[int] = []
    handoff = Handoff(n, lambda: ran_on.append(threading.get_ident()))
    poster = threading.Thread(target=handoff.post)
    poster.start()
    poster.join()
    spin_until(executor, lambda: bool(ran_on), 'the hand-over')
    assert ran_on == [threading.get_ident()]


def test_a_handoff_posted_to_a_destroyed_node_is_dropped(context):
    n = Node('gone', context=context, start_parameter_services=False)
    executor = EventsExecutor(context=context)
    executor.add_node(n)
    ran: list[str] = []
    handoff = Handoff(n, lambda: ran.append('ran'))
    marker = Node('marker', context=context, start_parameter_services=False)
    executor.add_node(marker)
    marked: list[str] = []
    try:
        n.destroy_node()
        handoff.post()
        Handoff(marker, lambda: marked.append('marker')).post()   # posted after: runs after
        spin_until(executor, lambda: bool(marked), 'the marker')
        assert ran == []
    finally:
        executor.shutdown(timeout_sec=2.0)
        marker.destroy_node()


# -- the Spinner's own timetable (runtime.spin): one-shots fired by the spin loop ----------

from types import SimpleNamespace  # noqa: E402

from rclpy.executors import ExternalShutdownException  # noqa: E402

from snake_msgs_py.runtime.spin import Spinner  # noqa: E402


@pytest.fixture
def default_context() -> Iterator[None]:
    """The Spinner's executors use rclpy's default context."""
    rclpy.init(domain_id=int(isolated_env()['ROS_DOMAIN_ID']))
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize('kind', KINDS)
def test_a_spinner_fires_its_nodes_one_shots_on_its_own_thread_without_a_hand_over(
        default_context, kind, monkeypatch):
    stop = SimpleNamespace(requested=False)
    spinner = Spinner(kind, stop)   # type: ignore[arg-type]
    n = Node('spun', start_parameter_services=False)
    spinner.add_node(n)
    posts: list[Handoff] = []
    real_post = Handoff.post
    monkeypatch.setattr(Handoff, 'post', lambda self: (posts.append(self), real_post(self))[1])
    fired: list[tuple[float, float, int]] = []

    def again() -> None:
        fired.append((shot_due, time.monotonic(), threading.get_ident()))
        if len(fired) < 20:
            set_at(time.monotonic() + 0.002)
        else:
            stop.requested = True
    shot = OneShot(n, again)
    shot_due = 0.0

    def set_at(due: float) -> None:
        nonlocal shot_due
        shot_due = due
        shot.set(due)
    try:
        set_at(time.monotonic() + 0.01)   # before spinning: the alarm, one hand-over
        with pytest.raises(ExternalShutdownException):
            spinner.spin()
    finally:
        n.destroy_node()
    assert len(fired) == 20
    assert all(at >= due for due, at, _ in fired), fired      # never before its time
    assert {ident for _, _, ident in fired} == {threading.get_ident()}
    assert len(posts) == 1, posts   # the one set before the spin loop ran


@pytest.mark.parametrize('kind', KINDS)
def test_what_a_spinner_fired_one_shot_raises_comes_out_of_spin(default_context, kind):
    spinner = Spinner(kind, SimpleNamespace(requested=False))   # type: ignore[arg-type]
    n = Node('spun_raiser', start_parameter_services=False)
    spinner.add_node(n)
    calls: list[str] = []

    def first() -> None:   # fired through the alarm (set before spinning): sets the second
        calls.append('first')
        second.set(time.monotonic())

    def boom() -> None:
        raise RuntimeError('the spinner-fired callback failed')
    first_shot, second = OneShot(n, first), OneShot(n, boom)
    try:
        first_shot.set(time.monotonic())
        with pytest.raises(RuntimeError, match='the spinner-fired callback failed'):
            spinner.spin()
    finally:
        n.destroy_node()
    assert calls == ['first']
