"""The four packages build with colcon in a Jazzy-style workspace and run from install/."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from snake_msgs_py.testing import GraphProbe, NodeProcess, isolated_env, wait_until

PACKAGES = {
    'snake_msgs_py': ['recorder', 'snake_bag', 'snake_container'],
    'snake_gait': ['gait_planner', 'drive_demo'],
    'snake_kinematics': ['kinematics'],
    'snake_servo_driver': ['servo_driver', 'board_sim'],
    'snake_bringup': ['snake_bringup'],
}


@pytest.fixture(scope='module')
def workspace(tmp_path_factory) -> Path:
    """A colcon workspace with a copy of src/, built (no symlinks: the real install layout)."""
    if shutil.which('colcon') is None:
        pytest.fail('colcon is not installed; scripts/test.sh installs colcon-core and colcon-ros')
    repo = Path(__file__).resolve().parents[1]
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(repo / 'src', ws / 'src',
                    ignore=shutil.ignore_patterns('*.egg-info', '__pycache__', 'build'))
    proc = subprocess.run(['colcon', 'build', '--event-handlers', 'console_direct-'],
                          cwd=ws, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return ws


def sourced_env(ws: Path) -> dict[str, str]:
    """The environment after `source install/setup.sh` in an isolated ROS graph."""
    script = f'. "{ws}/install/setup.sh" >/dev/null && "{sys.executable}" -c "import os, json; print(json.dumps(dict(os.environ)))"'
    out = subprocess.run(['sh', '-c', script], capture_output=True, text=True, check=True,
                         env=dict(os.environ, COLCON_CURRENT_PREFIX=str(ws / 'install')))
    import json
    return isolated_env(base=json.loads(out.stdout))


def test_executables_are_installed_under_lib_package(workspace):
    for package, executables in PACKAGES.items():
        for exe in executables:
            path = workspace / 'install' / package / 'lib' / package / exe
            assert path.is_file() and os.access(path, os.X_OK), f'{path} missing'
        share = workspace / 'install' / package / 'share' / package
        assert (share / 'package.xml').is_file()
        marker = workspace / 'install' / package / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        assert marker.is_file()


def test_config_files_are_installed_under_share(workspace):
    for package in PACKAGES:
        for config in (workspace / 'src' / package / 'config').glob('*'):
            installed = workspace / 'install' / package / 'share' / package / 'config' / config.name
            assert installed.read_bytes() == config.read_bytes(), f'{installed} not installed'


def test_a_node_starts_from_the_install(workspace):
    env = sourced_env(workspace)
    where = subprocess.run([sys.executable, '-c', 'import snake_gait; print(snake_gait.__file__)'],
                           env=env, capture_output=True, text=True, check=True).stdout
    assert str(workspace / 'install') in where, f'snake_gait imported from {where}'
    exe = workspace / 'install' / 'snake_gait' / 'lib' / 'snake_gait' / 'gait_planner'
    with GraphProbe(env) as probe, NodeProcess([str(exe), '--ros-args', '-r', '__ns:=/ws'], env) as node:
        wait_until(lambda: '/ws/gait_planner' in probe.node_names() or not node.alive(), 60,
                   'the installed gait_planner in the graph')
        assert node.alive(), node.stderr()
