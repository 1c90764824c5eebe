"""Where a killed recorder's bag is recovered: never onto a disk without room for it."""

from __future__ import annotations

from pathlib import Path

from snake_bringup import recovery


def test_beside_the_bag_when_its_disk_has_room(tmp_path):
    bag = tmp_path / 'run'
    target = recovery.choose_target(bag, 10_000, free_bytes=lambda p: 10**9)
    assert target == tmp_path / 'run_recovered'


def test_elsewhere_when_the_bag_disk_is_full(tmp_path):
    full, roomy = tmp_path / 'full', tmp_path / 'roomy'
    full.mkdir(), roomy.mkdir()
    free = {full: 1000, roomy: 10**9}
    target = recovery.choose_target(full / 'run', 50_000, free_bytes=free.__getitem__,
                                    folders=[full, roomy])
    assert target == roomy / 'run_recovered'


def test_none_when_no_place_has_room(tmp_path):
    assert recovery.choose_target(tmp_path / 'run', 50_000, free_bytes=lambda p: 100,
                                  folders=[tmp_path]) is None


def test_the_margin_is_part_of_the_room_needed(tmp_path):
    need = recovery.needed_bytes(1_000_000)
    assert need > 1_000_000
    assert recovery.choose_target(tmp_path / 'run', 1_000_000, free_bytes=lambda p: need - 1,
                                  folders=[tmp_path]) is None
    assert recovery.choose_target(tmp_path / 'run', 1_000_000, free_bytes=lambda p: need,
                                  folders=[tmp_path]) is not None


def test_an_existing_recovered_copy_is_kept(tmp_path):
    (tmp_path / 'run_recovered').mkdir()
    (tmp_path / 'run_recovered_2').mkdir()
    assert recovery.unused_path(tmp_path, 'run') == tmp_path / 'run_recovered_3'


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
