"""scripts/env.sh with a sourced ROS 2 Jazzy: it uses that install instead of the ROS wheels.

A sourced Jazzy is what `source /opt/ros/jazzy/setup.bash` leaves: ROS_DISTRO=jazzy, rclpy
on PYTHONPATH, its libraries on LD_LIBRARY_PATH, AMENT_PREFIX_PATH. This machine has no
such install, so the test builds exactly that environment around the ROS wheels of the
test venv (their site-packages on PYTHONPATH, their libraries on LD_LIBRARY_PATH; the
wheels' own bootstrapper is not involved; this repository's packages left out), copies the repository to a temporary folder and
sources env.sh there. The venv it makes must see the system site-packages, hold no ROS
wheels, import rclpy from the sourced install and the four packages from the copy, and
leave AMENT_PREFIX_PATH as the sourced install set it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import rclpy

REPO = Path(__file__).resolve().parents[1]
PROBE = r'''
import json, os, sys
import rclpy
rclpy.init()
from snake_kinematics.node import KinematicsNode
node = KinematicsNode()
name = node.get_name()
node.destroy_node()
rclpy.shutdown()
import snake_msgs_py
print(json.dumps({'prefix': sys.prefix, 'rclpy': rclpy.__file__, 'snake': snake_msgs_py.__file__,
                  'node': name, 'ament': os.environ.get('AMENT_PREFIX_PATH', '')}))
'''


def sourced_jazzy_env(scratch: Path) -> dict[str, str]:
    """The environment of a shell that sourced ROS 2 Jazzy (simulated from the wheels if needed).

    The simulated install's site-packages is a folder in ``scratch`` of links to the test
    venv's, without this repository's own packages (as in /opt/ros, they are not there).
    """
    keep = {k: v for k, v in os.environ.items()
            if k in ('HOME', 'TMPDIR', 'LANG') or k.startswith(('PIP_', 'http_', 'https_', 'HTTP', 'NO_PROXY'))}
    if os.environ.get('ROS_DISTRO') == 'jazzy':
        keep.update({k: v for k, v in os.environ.items()
                     if k in ('ROS_DISTRO', 'PYTHONPATH', 'LD_LIBRARY_PATH', 'AMENT_PREFIX_PATH')})
        return keep
    site_packages = Path(rclpy.__file__).resolve().parents[1]
    prefix = site_packages.parents[2]
    libs = [str(prefix / 'lib')] + sorted(str(p) for p in site_packages.glob('ros_*.libs'))
    ros_site = scratch / 'ros_site_packages'
    ros_site.mkdir()
    for entry in site_packages.iterdir():
        if not entry.name.startswith(('snake_', '__editable__')):
            (ros_site / entry.name).symlink_to(entry)
    keep.update({'ROS_DISTRO': 'jazzy', 'PYTHONPATH': str(ros_site),
                 'LD_LIBRARY_PATH': os.pathsep.join(libs), 'AMENT_PREFIX_PATH': str(prefix)})
    return keep


def copy_repo(dest: Path) -> None:
    """What env.sh needs of the repository: scripts, requirements and the four packages."""
    ignore = shutil.ignore_patterns('__pycache__', '*.egg-info', 'build', 'install', 'log')
    shutil.copytree(REPO / 'scripts', dest / 'scripts', ignore=ignore)
    shutil.copytree(REPO / 'src', dest / 'src', ignore=ignore)
    shutil.copy(REPO / 'requirements.txt', dest / 'requirements.txt')


def source_env_sh(repo: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(['bash', '-c', 'source scripts/env.sh && python -'], cwd=repo, env=env,
                          input=PROBE, capture_output=True, text=True, timeout=900)


def test_a_sourced_jazzy_is_used_instead_of_the_ros_wheels(tmp_path):
    repo = tmp_path / 'repo'
    copy_repo(repo)
    env = sourced_jazzy_env(tmp_path)
    # The base interpreter (not this venv's), with a system PATH: a fresh shell.
    env['PYTHON'] = str(Path(sys.base_prefix) / 'bin' / 'python3')
    env['PATH'] = '/usr/bin:/bin'
    first = source_env_sh(repo, env)
    assert first.returncode == 0, first.stderr[-3000:]
    assert 'Setting up' in first.stderr
    seen = json.loads(first.stdout.strip().splitlines()[-1])

    venv = repo / '.venv'
    assert seen['prefix'] == str(venv)
    assert 'include-system-site-packages = true' in (venv / 'pyvenv.cfg').read_text()
    # rclpy from the sourced install, none installed into the venv; the packages from the copy.
    assert Path(seen['rclpy']).resolve().is_relative_to(Path(rclpy.__file__).resolve().parents[1])
    assert not list(venv.glob('lib/python*/site-packages/rclpy'))
    assert not list(venv.glob('lib/python*/site-packages/ros_jazzy_*'))
    assert Path(seen['snake']).resolve().is_relative_to(repo / 'src')
    assert seen['node'] == 'kinematics'
    assert seen['ament'] == env['AMENT_PREFIX_PATH']

    # Sourced again with nothing changed: no setup step.
    again = source_env_sh(repo, env)
    assert again.returncode == 0, again.stderr[-3000:]
    assert 'Setting up' not in again.stderr
