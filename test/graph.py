"""The integration tests start graphs the way the bring-up does (snake_bringup.graph), and
find a bring-up's node processes by their console script."""

from __future__ import annotations

import re
from pathlib import Path

from snake_bringup.graph import Graph
from snake_msgs_py.testing import executable

__all__ = ['Graph', 'child_pid', 'children', 'executable']


def children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the direct children of process ``pid``."""
    found = []
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            kids = (task / 'children').read_text().split()
        except FileNotFoundError:
            continue   # the thread ended meanwhile
        for child in kids:
            try:
                cmdline = Path(f'/proc/{child}/cmdline').read_bytes().replace(b'\0', b' ').decode()
            except FileNotFoundError:
                continue   # it exited meanwhile
            found.append((int(child), cmdline))
    return found


def child_pid(parent: int, name: str) -> int | None:
    """The child of ``parent`` running console script ``name`` (before its --ros-args), if any."""
    for pid, cmdline in children(parent):
        if re.search(rf'(^|/){re.escape(name)}\s', cmdline.split(' --ros-args')[0] + ' '):
            return pid
    return None
