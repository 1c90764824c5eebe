"""common.port_watch: the reader thread that tells the executor when reply bytes arrive (a pty)."""

from __future__ import annotations

import os
import threading
import tty

from snake_msgs_py.testing import wait_until

from snake_servo_driver.common.port_watch import PortWatch


class Counter:
    def __init__(self) -> None:
        self.count = 0
        self._lock = threading.Lock()

    def __call__(self) -> None:
        with self._lock:
            self.count += 1


def test_notifies_once_per_arming_while_bytes_wait_and_again_after_a_rewatch():
    master, slave = os.openpty()
    tty.setraw(slave)                      # as pyserial sets a port: bytes, not lines
    notified = Counter()
    watch = PortWatch(notified)
    try:
        watch.watch(slave)
        os.write(master, b'\x01\x02')
        wait_until(lambda: notified.count >= 1, 10.0, 'the first notify')
        os.write(master, b'\x03')          # unread bytes, but not re-armed: no second notify
        watch.watch(slave)                 # the executor serviced without reading everything
        wait_until(lambda: notified.count >= 2, 10.0, 'the notify after the re-arm')
        assert notified.count == 2         # one per arming, never one per byte
        assert os.read(slave, 16) == b'\x01\x02\x03'
        watch.watch(slave)
        os.write(master, b'\x04')
        wait_until(lambda: notified.count >= 3, 10.0, 'the notify for new bytes')
        assert notified.count == 3
    finally:
        watch.close()
        os.close(master)
        os.close(slave)
    assert not watch._thread.is_alive()


def test_a_descriptor_closed_under_the_watch_is_survived_and_a_new_one_watched():
    notified = Counter()
    watch = PortWatch(notified)
    master, slave = os.openpty()
    try:
        watch.watch(slave)
        os.close(slave)                     # a reconnect closes the port under the select
        os.close(master)
        # While the port is closed the node watches None (the core's fileno() is None until
        # it reopens, a poll round later at the soonest). The new descriptor may have the old
        # one's number: only the None between them tells the thread to select anew, since
        # Linux does not wake a select whose descriptor another thread closed.
        watch.watch(None)
        master, slave = os.openpty()
        tty.setraw(slave)
        watch.watch(slave)
        os.write(master, b'\x05')
        wait_until(lambda: notified.count >= 1, 10.0, 'a notify on the new descriptor')
        watch.watch(None)                  # closed port: nothing watched, nothing notified
        watch.close()
        watch.close()                      # idempotent
    finally:
        os.close(master)
        os.close(slave)
    assert not watch._thread.is_alive()


# -- the SC16A core driven by events alone: its own due times and reply bytes ---------------

import select  # noqa: E402
import time  # noqa: E402

from snake_servo_driver.testing.cores import make_core  # noqa: E402


def event_loop_step(core) -> None:
    """One turn of the node's loop: service, then wait for reply bytes or the core's due time."""
    core.service()
    now = time.monotonic()
    due = core.next_due_s(now)
    fd = core.fileno()
    read_from = core.read_from_s(now)
    if read_from > now:        # the awaited reply cannot be whole yet
        fd = None
        due = read_from if due is None else min(due, read_from)
    timeout = 1.0 if due is None else min(1.0, max(0.0, due - now))
    select.select([fd] if fd is not None else [], [], [], timeout)


def test_the_core_needs_no_timer_its_due_times_and_reply_bytes_drive_it(make_board):
    board = make_board()
    core = make_core(board.path, poll_rate_hz=30.0)
    try:
        turns = [0]

        def step(predicate):
            event_loop_step(core)
            turns[0] += 1
            return predicate()
        wait_until(lambda: step(lambda: core.checked), 30.0, 'the start-up check, by events only',
                   interval_s=0.0)
        # Rounds keep coming at the poll rate, each with every joint's reply read.
        samples = [0]

        def sampled():
            if core.sample(time.monotonic()) is not None:
                samples[0] += 1
            return samples[0] >= 20
        turns[0] = 0
        wait_until(lambda: step(sampled), 60.0, '20 poll rounds sampled', interval_s=0.0)
        # A round is its write and one read of every reply: a few turns, not one per reply
        # (4), per byte (12) or a busy loop (a turn per millisecond would be 33).
        assert turns[0] / samples[0] <= 4, (turns[0], samples[0])
        print(f'turns per poll round: {turns[0] / samples[0]:.1f}')
    finally:
        core.close()


def test_a_closed_port_is_due_at_its_reopen_attempt(tmp_path):
    core = make_core(str(tmp_path / 'no-such-port'), reconnect_min_s=0.5)
    before = time.monotonic()
    core.service()                       # the first attempt fails: the next after the backoff
    due = core.next_due_s(time.monotonic())
    assert due is not None and before + 0.5 <= due <= time.monotonic() + 0.5
    assert core.fileno() is None
