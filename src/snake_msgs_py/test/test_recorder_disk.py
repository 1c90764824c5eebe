"""The recorder's disk watch and snake_bag's recover hint without ROS: fake free space."""

from __future__ import annotations

from pathlib import Path

from snake_msgs_py.bag.files import RECOVER_MARGIN_BYTES, recover_command
from snake_msgs_py.recorder.disk import MIB, DiskWatch


class FakeDisk:
    def __init__(self, free_mib: float) -> None:
        self.free = int(free_mib * MIB)

    def __call__(self, path: Path) -> int:
        return self.free


def test_free_space_and_minutes_left_at_the_bags_rate_warn_early_then_stop(tmp_path: Path) -> None:
    disk = FakeDisk(1064.0)
    watch = DiskWatch(tmp_path, warn_minutes=10.0, reserve_mib=64.0, free=disk)
    state = watch.look(0.0, 0)
    assert state.level == 0 and state.minutes_left is None and not state.stop
    # 1 MiB/s with 1000 MiB above the reserve: 16.7 minutes left, no warning yet.
    state = watch.look(10.0, 10 * MIB)
    assert state.level == 0 and abs(state.minutes_left - 1000 / 60) < 0.01
    assert state.values()['disk_free_mib'] == 1064.0 and state.values()['bag_rate_kib_s'] == 1024.0
    disk.free = int(564 * MIB)                        # 500 MiB above: 8.3 minutes
    state = watch.look(20.0, 20 * MIB)
    assert state.level == 1 and not state.stop
    assert '8.3 min of recording left' in state.message and '564 MiB free' in state.message
    disk.free = int(63 * MIB)                         # below the reserve: stop, say why
    state = watch.look(30.0, 30 * MIB)
    assert state.level == 2 and state.stop and 'below the reserve of 64 MiB' in state.message


def test_recover_hint_names_a_place_with_room(tmp_path: Path, monkeypatch) -> None:
    bag = tmp_path / 'full' / 'run'
    bag.mkdir(parents=True)
    (bag / 'run_0.mcap').write_bytes(b'\x89MCAP0\r\n' + bytes(1000))
    home = tmp_path / 'home'
    home.mkdir()
    monkeypatch.setenv('HOME', str(home))
    need = 1008 + RECOVER_MARGIN_BYTES
    roomy = recover_command(bag, free=lambda p: need)
    assert roomy.endswith(f"--out {tmp_path / 'full' / 'run_recovered'}")
    # The bag's disk is full: the hint points recover at the home directory.
    full = recover_command(bag, free=lambda p: 0 if str(p).startswith(str(tmp_path / 'full')) else need)
    assert full.endswith(f"--out {home / 'run_recovered'}")
    # Nowhere has room: the beside path, and a note saying how much is needed.
    nowhere = recover_command(bag, free=lambda p: 0)
    assert f"--out {tmp_path / 'full' / 'run_recovered'}" in nowhere and '# needs about 64 MiB free' in nowhere
