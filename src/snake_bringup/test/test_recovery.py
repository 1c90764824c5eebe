"""Where a killed recorder's bag is recovered: never onto a disk without room for it."""

from __future__ import annotations

from pathlib import Path

from snake_bringup import recovery
from snake_msgs_py.bag import files


def _bag(tmp_path: Path, size: int) -> Path:
    bag = tmp_path / 'disk' / 'run'
    bag.mkdir(parents=True)
    (bag / 'run_0.mcap').write_bytes(b'\0' * size)
    return bag


def test_beside_the_bag_when_its_disk_has_room(tmp_path):
    bag = _bag(tmp_path, 10_000)
    assert recovery.recovery_target(bag, free=lambda p: 10**12) == bag.parent / 'run_recovered'


def test_elsewhere_when_the_bag_disk_is_full(tmp_path, monkeypatch):
    home = tmp_path / 'home'
    home.mkdir()
    monkeypatch.setenv('HOME', str(home))
    bag = _bag(tmp_path, 50_000)
    free = {bag.parent: 1000}
    target = recovery.recovery_target(bag, free=lambda p: free.get(p, 10**12))
    assert target == home / 'run_recovered'


def test_none_when_no_place_has_room(tmp_path):
    assert recovery.recovery_target(_bag(tmp_path, 50_000), free=lambda p: 100) is None


def test_the_margin_is_part_of_the_room_needed(tmp_path):
    bag = _bag(tmp_path, 1_000_000)
    need = recovery.recovery_needs(bag)
    assert need > 1_000_000
    assert recovery.recovery_target(bag, free=lambda p: need - 1) is None
    assert recovery.recovery_target(bag, free=lambda p: need) is not None


def test_an_existing_recovered_copy_is_kept(tmp_path):
    (tmp_path / 'run_recovered').mkdir()
    (tmp_path / 'run_recovered_2').mkdir()
    assert files.unused_path(tmp_path, 'run') == tmp_path / 'run_recovered_3'


def test_a_failed_copy_is_removed(tmp_path):
    target = tmp_path / 'run_recovered'
    target.mkdir()
    (target / 'run_recovered_0.mcap').write_bytes(b'')
    recovery.discard(target)
    assert not target.exists()
    recovery.discard(target)   # nothing there: no error


def test_the_command_quotes_paths():
    assert recovery.command(Path('/a b/run'), '/x/run_recovered') == \
        "snake_bag recover '/a b/run' --out /x/run_recovered"
