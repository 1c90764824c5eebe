"""A reader thread that tells the executor when the serial port has bytes to read (no rclpy).

The driver's core reads the port itself (non-blocking) inside ``service``, on the executor's
thread; this thread only waits (select) until the port is readable and then calls
``notify`` once (the node hands its serial service to its executor there). It does not
watch again until the executor has read (``watch`` re-arms it), so bytes that wait for the
executor cost one wake-up, not one per byte, and the thread never touches the core.
"""

from __future__ import annotations

import os
import select
import threading
from typing import Callable

# How long close() waits for the thread (s): select returns at once on the wake pipe.
JOIN_S = 1.0


class PortWatch:
    """Calls ``notify()`` (from its own thread) once the watched descriptor is readable."""

    def __init__(self, notify: Callable[[], None], name: str = 'port-watch') -> None:
        self._notify = notify
        self._fd: int | None = None
        self._armed = False
        self._closed = False
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def watch(self, fd: int | None) -> None:
        """Watch ``fd`` (None: nothing, the port is closed) until it is readable; re-arms after a notify.

        A port closed and opened again must be watched as None in between: its new descriptor
        can have the old one's number, and only a change tells the thread to select anew (a
        select on a descriptor another thread closed is not woken by the close).
        """
        with self._lock:
            if self._closed or (fd == self._fd and self._armed):
                return
            self._fd, self._armed = fd, fd is not None
        self._poke()

    def close(self) -> None:
        """Stop the thread (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._poke()
        self._thread.join(JOIN_S)
        os.close(self._wake_r)
        os.close(self._wake_w)

    def _poke(self) -> None:
        try:
            os.write(self._wake_w, b'w')
        except BlockingIOError:
            pass   # a wake is pending already

    def _run(self) -> None:
        while True:
            with self._lock:
                if self._closed:
                    return
                fd = self._fd if self._armed else None
            watched = [self._wake_r] if fd is None else [self._wake_r, fd]
            try:
                readable, _, _ = select.select(watched, [], [])
            except (OSError, ValueError):
                # The core closed the port under the select (a reconnect): wait for the
                # next watch() with the new descriptor.
                with self._lock:
                    if self._fd == fd:
                        self._armed = False
                continue
            if self._wake_r in readable:
                os.read(self._wake_r, 4096)
            if fd is not None and fd in readable:
                with self._lock:
                    fire = self._armed and self._fd == fd and not self._closed
                    self._armed = False
                if fire:
                    self._notify()
