"""Where a bag's files are, whether its MCAP file was finished, and how to recover it (no rclpy).

A bag is a directory with metadata.yaml and one .mcap file, or a bare .mcap file. A file
whose writer was killed has no summary and does not end with the MCAP magic; the fix is the
exact ``snake_bag recover`` command given by ``recover_command``.
"""

from __future__ import annotations

import os
import shlex
import shutil
import tempfile
from pathlib import Path
from typing import Callable

from snake_msgs_py.bag import metadata as meta
from snake_msgs_py.errors import BagError

MCAP_MAGIC = b'\x89MCAP0\r\n'
# Room (bytes) a recovered copy needs beyond the size of the bag it is made from.
RECOVER_MARGIN_BYTES = 64 * 1024 * 1024


def free_bytes(path: Path) -> int:
    """Bytes free for an unprivileged writer on the filesystem holding ``path`` (or its
    nearest existing parent)."""
    path = Path(path)
    while not path.exists() and path != path.parent:
        path = path.parent
    return shutil.disk_usage(path).free


def recovered_path(bag_dir: Path) -> Path:
    """Where ``snake_bag recover`` writes the finished copy by default: <bag>_recovered beside it."""
    return bag_dir.parent / f'{bag_dir.name}_recovered'


def _bag_bytes(source: Path) -> int:
    """Size of a bag's MCAP file(s) (0 if unreadable)."""
    try:
        files = [source] if source.is_file() else list(source.glob('*.mcap'))
        return sum(f.stat().st_size for f in files)
    except OSError:
        return 0


def unused_path(folder: Path, name: str) -> Path:
    """``folder/<name>_recovered``, or ``_recovered_2``, ... when that exists (never overwritten)."""
    target = folder / f'{name}_recovered'
    n = 2
    while target.exists():
        target = folder / f'{name}_recovered_{n}'
        n += 1
    return target


def recovery_folders(bag_dir: Path) -> list[Path]:
    """Where a recovered copy may go, in order: beside the bag, the home, the temporary folder."""
    out: list[Path] = []
    for folder in (Path(bag_dir).parent, Path.home(), Path(tempfile.gettempdir())):
        if folder not in out:
            out.append(folder)
    return out


def recovery_needs(source: str | os.PathLike[str]) -> int:
    """Bytes free a recovered copy of ``source`` needs (its size and a margin)."""
    return _bag_bytes(Path(source)) + RECOVER_MARGIN_BYTES


def recovery_target(source: str | os.PathLike[str], bag_dir: str | os.PathLike[str] | None = None,
                    free: Callable[[Path], int] = free_bytes) -> Path | None:
    """Where the finished copy of an unfinished bag goes: a new folder in the first place of
    recovery_folders with room for it (a bag cut short by a full disk cannot be recovered onto
    the same disk); None if none has."""
    bag_dir = Path(bag_dir) if bag_dir is not None else Path(source)
    need = recovery_needs(source)
    for folder in recovery_folders(bag_dir):
        try:
            if free(folder) >= need:
                return unused_path(folder, bag_dir.name)
        except OSError:
            continue
    return None


def recover_command(source: str | os.PathLike[str], bag_dir: str | os.PathLike[str] | None = None,
                    free: Callable[[Path], int] = free_bytes) -> str:
    """The shell command that rewrites an unfinished bag (dir or .mcap) as a finished copy,
    into a place with room for it (recovery_target); with room nowhere, a note says how much."""
    source = Path(source)
    bag_dir = Path(bag_dir) if bag_dir is not None else source
    out = recovery_target(source, bag_dir, free)
    note = ''
    if out is None:
        out = recovered_path(bag_dir)
        note = (f'  # needs about {recovery_needs(source) // (1024 * 1024)} MiB free; {bag_dir.parent}'
                ' and the other places tried have less: give --out a disk with room')
    return f'snake_bag recover {shlex.quote(str(source))} --out {shlex.quote(str(out))}{note}'


def is_finished(path: Path) -> bool:
    """True when the file ends with the MCAP magic (finished); BagError if it is not MCAP."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as stream:
            head = stream.read(len(MCAP_MAGIC))
            if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
                raise BagError(f'{path}: {size} bytes, shorter than the MCAP magic; the writer'
                               ' stopped before writing anything, nothing to read or recover')
            if head != MCAP_MAGIC:
                raise BagError(f'{path}: not an MCAP file (no MCAP magic at the start)')
            if size < 2 * len(MCAP_MAGIC):
                return False
            stream.seek(size - len(MCAP_MAGIC))
            return stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except FileNotFoundError as err:
        raise BagError(f'{path}: no such file') from err
    except IsADirectoryError as err:
        raise BagError(f'{path}: is a directory, expected an MCAP file') from err
    except OSError as err:
        raise BagError(f'{path}: cannot read ({err.strerror})') from err


def resolve_bag(path: str | os.PathLike[str]) -> tuple[Path, Path, meta.BagInfo | None]:
    """(bag directory, .mcap file, parsed metadata.yaml or None) for a bag dir or .mcap file."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag (the path does not exist)')
    if path.is_file():
        bag_dir, file_path = path.parent, path
    else:
        bag_dir, file_path = path, None
    info = None
    yaml_path = bag_dir / 'metadata.yaml'
    if yaml_path.is_file():
        try:
            info = meta.parse_metadata(yaml_path.read_text(encoding='utf-8'), str(yaml_path))
        except OSError as err:
            raise BagError(f'{yaml_path}: cannot read ({err.strerror})') from err
        if file_path is not None and file_path.name not in (
                Path(p).name for p in info.relative_file_paths):
            info = None  # the metadata describes other files
    if file_path is None:
        if info is not None and info.relative_file_paths:
            if len(info.relative_file_paths) > 1:
                raise BagError(f'{bag_dir}: split bags ({len(info.relative_file_paths)} files)'
                               ' are not supported')
            file_path = bag_dir / Path(info.relative_file_paths[0]).name
            if not file_path.exists():
                raise BagError(f'{file_path}: listed in metadata.yaml but missing')
        else:
            candidates = sorted(bag_dir.glob('*.mcap'))
            if not candidates:
                raise BagError(f'{bag_dir}: no metadata.yaml and no .mcap file; not a bag')
            if len(candidates) > 1:
                raise BagError(f'{bag_dir}: no metadata.yaml and {len(candidates)} .mcap files')
            file_path = candidates[0]
    return bag_dir, file_path, info
