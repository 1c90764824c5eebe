"""Hostile serial devices on real pseudo-terminals (test support; not used at run time).

``Impostor``: another program's pseudo-terminal, optionally behind a symlink the driver
was told to use; it stays silent or answers whatever it is sent with random bytes, and
records every byte it receives. ``HostileProxy``: a pseudo-terminal between the driver and
a board (board_sim), passing the driver's bytes on untouched and spoiling a share of the
board's replies: random bytes instead of a reply, a reply cut short, or a forged reply
(well formed, the requested channel, a random position).
"""

from __future__ import annotations

import os
import random
import select
import threading
import tty
from pathlib import Path

from snake_servo_driver.sc16a import protocol


def _pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)   # no echo, no line discipline
    return master, slave, os.ttyname(slave)


class _Pump:
    """A thread running ``step(timeout)`` until stop()."""

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.step(0.02)

    def step(self, timeout_s: float) -> None:
        raise NotImplementedError

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)


class Impostor(_Pump):
    """A pseudo-terminal that is not an SC16A board: ``mode`` 'silent' or 'garbage'."""

    def __init__(self, mode: str = 'silent', link: str | None = None, seed: int = 0) -> None:
        super().__init__()
        assert mode in ('silent', 'garbage'), mode
        self.mode = mode
        self.rng = random.Random(seed)
        self.master, self.slave, self.path = _pty()
        self.link = Path(link) if link else None
        if self.link is not None:
            self.link.unlink(missing_ok=True)
            self.link.symlink_to(self.path)
        self.lock = threading.Lock()
        self.rx = bytearray()
        self._thread.start()

    def step(self, timeout_s: float) -> None:
        ready, _, _ = select.select([self.master], [], [], timeout_s)
        if not ready:
            return
        try:
            data = os.read(self.master, 4096)
        except OSError:
            return
        with self.lock:
            self.rx += data
        if self.mode == 'garbage':
            os.write(self.master, bytes(self.rng.randrange(256) for _ in range(len(data) + self.rng.randint(0, 3))))

    def received(self) -> bytes:
        """Every byte the driver wrote to this device so far."""
        with self.lock:
            return bytes(self.rx)

    def close(self) -> None:
        """Stop, close the pseudo-terminal and remove the symlink."""
        self.stop()
        if self.link is not None:
            self.link.unlink(missing_ok=True)
        for fd in (self.master, self.slave):
            os.close(fd)


class HostileProxy(_Pump):
    """The driver talks to ``path``; its bytes go to ``board_path``; the board's replies come
    back spoiled: each with probability ``random_rate`` replaced by 1–4 random bytes, else
    ``truncate_rate`` cut to 1–2 bytes, else ``forge_rate`` replaced by a well-formed reply for
    the same channel with a random position. ``mute`` drops every reply."""

    def __init__(self, board_path: str, random_rate: float = 0.0, truncate_rate: float = 0.0,
                 forge_rate: float = 0.0, seed: int = 0) -> None:
        super().__init__()
        self.rates = (random_rate, truncate_rate, forge_rate)
        self.rng = random.Random(seed)
        self.mute = False
        self.master, self.slave, self.path = _pty()
        self.board = os.open(board_path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.board)
        self.decoder = protocol.ReplyDecoder()
        self.counts = {'intact': 0, 'random': 0, 'truncated': 0, 'forged': 0, 'muted': 0}
        self._thread.start()

    def _spoil(self, reply: protocol.PositionReply) -> bytes:
        good = protocol.encode_reply(reply.channel, reply.position)
        if self.mute:
            self.counts['muted'] += 1
            return b''
        r = self.rng.random()
        p_random, p_cut, p_forge = self.rates
        if r < p_random:
            self.counts['random'] += 1
            return bytes(self.rng.randrange(256) for _ in range(self.rng.randint(1, 4)))
        if r < p_random + p_cut:
            self.counts['truncated'] += 1
            return good[:self.rng.randint(1, 2)]
        if r < p_random + p_cut + p_forge:
            self.counts['forged'] += 1
            return protocol.encode_reply(reply.channel, self.rng.randint(protocol.POSITION_MIN, protocol.POSITION_MAX))
        self.counts['intact'] += 1
        return good

    def step(self, timeout_s: float) -> None:
        ready, _, _ = select.select([self.master, self.board], [], [], timeout_s)
        for fd in ready:
            try:
                data = os.read(fd, 4096)
            except OSError:
                continue
            if fd == self.master:
                os.write(self.board, data)
            else:
                out = b''.join(self._spoil(r) for r in self.decoder.feed(data))
                if out:
                    os.write(self.master, out)

    def close(self) -> None:
        """Stop and close both sides."""
        self.stop()
        for fd in (self.master, self.slave, self.board):
            os.close(fd)
