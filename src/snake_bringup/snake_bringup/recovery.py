"""Where a killed recorder's bag is recovered to: beside it if the disk has room, else elsewhere.

A recorder that stopped because its disk filled leaves no room beside its bag for the
finished copy; a copy started there would fail and leave an empty file. So the target is
the first of a few places with room for a copy of the unfinished file (no rclpy).
"""

from __future__ import annotations

import shlex
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterable

# A recovered copy is about the size of what it copies (same chunks, a new summary); the
# margin covers the summary and metadata.yaml, and keeps a filesystem from being filled to
# its last byte.
MARGIN_BYTES = 1 << 20
MARGIN_SHARE = 0.2


def needed_bytes(source_bytes: int) -> int:
    """Free space a recovered copy of ``source_bytes`` needs."""
    return int(source_bytes * (1 + MARGIN_SHARE)) + MARGIN_BYTES


def unused_path(folder: Path, name: str) -> Path:
    """``folder/<name>_recovered``, or ``_recovered_2``, ... when that exists."""
    target = folder / f'{name}_recovered'
    n = 2
    while target.exists():
        target = folder / f'{name}_recovered_{n}'
        n += 1
    return target


def candidate_folders(bag: Path) -> list[Path]:
    """The places tried, in order: beside the bag, the temporary folder, the home folder."""
    out: list[Path] = []
    for folder in (bag.parent, Path(tempfile.gettempdir()), Path.home()):
        if folder not in out:
            out.append(folder)
    return out


def choose_target(bag: Path, source_bytes: int,
                  free_bytes: Callable[[Path], int] = lambda p: shutil.disk_usage(p).free,
                  folders: Iterable[Path] | None = None) -> Path | None:
    """Where to write the recovered copy of ``bag``: the first folder with room, or None."""
    need = needed_bytes(source_bytes)
    for folder in (candidate_folders(bag) if folders is None else folders):
        try:
            if free_bytes(folder) >= need:
                return unused_path(folder, bag.name)
        except OSError:
            continue
    return None


def command(bag: Path, target: str) -> str:
    """The shell command that recovers ``bag`` into ``target``."""
    return f'snake_bag recover {shlex.quote(str(bag))} --out {shlex.quote(target)}'


def discard(target: Path) -> None:
    """Remove a recovered copy that failed half-way (never leave an empty bag behind)."""
    if target.is_dir():
        shutil.rmtree(target, ignore_errors=True)
    elif target.exists():
        target.unlink(missing_ok=True)
