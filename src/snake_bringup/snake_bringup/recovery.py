"""Recovering a killed recorder's bag from the bring-up: where to (a place with room, as
``snake_bag`` chooses it: snake_msgs_py.bag.files.recovery_target), and never leaving a
half-written copy behind (no rclpy)."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

from snake_msgs_py.bag.files import recovery_folders, recovery_needs, recovery_target

__all__ = ['command', 'discard', 'recovery_folders', 'recovery_needs', 'recovery_target']


def command(bag: Path, target: str) -> str:
    """The shell command that recovers ``bag`` into ``target``."""
    return f'snake_bag recover {shlex.quote(str(bag))} --out {shlex.quote(target)}'


def discard(target: Path) -> None:
    """Remove a recovered copy that failed half-way (never leave an empty bag behind)."""
    if target.is_dir():
        shutil.rmtree(target, ignore_errors=True)
    elif target.exists():
        target.unlink(missing_ok=True)
