"""A venv with the ROS 2 tools the wheels lack (ros2 CLI, launch, tf2_msgs), for tests only.

Made from the ROS wheels (the pins of requirements.txt) plus ``../shared/vendor/install.sh``,
cached under ``<repo>/.venv-tools`` with a stamp of its inputs, so a test run builds it once
(about 1-2 min on 2 cores) and later runs reuse it. The stack's five packages are installed
into it afresh once per test session (plain, not editable, so the launch files and the URDF
land in share/ as colcon would put them; the console scripts are linked into
lib/<package>/ where launch_ros looks for executables). A user's clone has no ../shared:
then, or without cmake / a C compiler / make, the tests that need it skip and say why.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Mapping

PACKAGES = ('snake_msgs_py', 'snake_gait', 'snake_kinematics', 'snake_servo_driver', 'snake_bringup')
# The requirements the nodes need at run time (the rest of requirements.txt is for tests).
RUNTIME_REQUIREMENTS = ('ros-jazzy-rclpy', 'ros-jazzy-common-interfaces', 'numpy', 'pyserial',
                        'mcap', 'dynamixel-sdk', 'PyYAML')
BUILD_TOOLS = ('cmake', 'cc', 'c++', 'make')
BUILD_TIMEOUT_S = 1800


class Unavailable(Exception):
    """The tools venv cannot be made here (the reason says why)."""


def vendor_dir(repo: Path) -> Path:
    """Where the vendored tools are: ../shared/vendor beside the repository."""
    return repo.parent / 'shared' / 'vendor'


def _requirements(repo: Path) -> list[str]:
    wanted = []
    for line in (repo / 'requirements.txt').read_text().splitlines():
        line = line.strip()
        name = line.split('==')[0].split('[')[0]
        if name in RUNTIME_REQUIREMENTS:
            wanted.append(line)
    return wanted


def _stamp(repo: Path, vendor: Path) -> str:
    digest = hashlib.sha256()
    digest.update('\n'.join(_requirements(repo)).encode())
    digest.update(sys.version.encode())
    for name in ('install.sh', 'ros2-jazzy-tools.tar.gz'):
        digest.update((vendor / name).read_bytes())
    return digest.hexdigest()


def clean_env(base: Mapping[str, str]) -> dict[str, str]:
    """``base`` without what the product's venv put there, so a tools-venv Python sets itself up.

    The ROS wheels' bootstrap marks a process tree as done (_ROS_WHEELS_BOOTSTRAP_COMPLETE)
    after putting its own lib/ on LD_LIBRARY_PATH; another venv's Python would skip its own.
    """
    env = dict(base)
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    env.pop('VIRTUAL_ENV', None)
    prefix = sys.prefix
    for key in ('LD_LIBRARY_PATH', 'PATH', 'AMENT_PREFIX_PATH'):
        parts = [p for p in env.get(key, '').split(os.pathsep) if p and not p.startswith(prefix)]
        if parts:
            env[key] = os.pathsep.join(parts)
        else:
            env.pop(key, None)
    return env


def tools_env(venv: Path, base: Mapping[str, str]) -> dict[str, str]:
    """Environment that runs the tools venv's ros2, launch and nodes (on ``base``'s ROS domain)."""
    env = clean_env(base)
    env['PATH'] = os.pathsep.join([str(venv / 'bin'), env.get('PATH', '/usr/bin:/bin')])
    env['VIRTUAL_ENV'] = str(venv)
    env['AMENT_PREFIX_PATH'] = str(venv)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _run(argv: list[str], env: Mapping[str, str], log: Path, what: str) -> None:
    with open(log, 'ab') as out:
        result = subprocess.run(argv, env=dict(env), stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, timeout=BUILD_TIMEOUT_S)
    if result.returncode != 0:
        tail = log.read_text(errors='replace')[-2000:]
        raise RuntimeError(f'{what} failed (exit {result.returncode}); end of {log}:\n{tail}')


def ensure(repo: Path) -> Path:
    """The tools venv, built if missing or stale, with the stack's packages installed now; Unavailable if it cannot be."""
    vendor = vendor_dir(repo)
    if not (vendor / 'install.sh').is_file():
        raise Unavailable(f'{vendor} is absent (a clone without ../shared/vendor): the ros2 CLI, '
                          'launch and tf2_msgs cannot be installed, so these tests do not run')
    missing = [tool for tool in BUILD_TOOLS if shutil.which(tool) is None]
    if missing:
        raise Unavailable(f'{", ".join(missing)} not found: {vendor}/install.sh builds tf2_msgs '
                          'with cmake, a C/C++ compiler and make')
    venv = repo / '.venv-tools'
    base = clean_env(os.environ)
    venv.parent.mkdir(exist_ok=True)
    with open(repo / '.venv-tools.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)   # one build at a time, other sessions wait for it
        stamp = _stamp(repo, vendor)
        stamp_file = venv / '.snake-tools-stamp'
        log = repo / '.venv-tools.log'
        if not stamp_file.is_file() or stamp_file.read_text() != stamp:
            shutil.rmtree(venv, ignore_errors=True)
            log.write_text('')
            python = shutil.which('python3', path=base.get('PATH')) or 'python3'
            _run([python, '-m', 'venv', str(venv)], base, log, 'python3 -m venv')
            py = str(venv / 'bin' / 'python')
            _run([py, '-m', 'pip', 'install', '--quiet', '--disable-pip-version-check',
                  *_requirements(repo)], base, log, 'pip install of the ROS wheels')
            _run(['bash', str(vendor / 'install.sh'), str(venv)], base, log, 'install.sh')
            stamp_file.write_text(stamp)
        _install_packages(repo, venv, base, log)
    return venv


def _install_packages(repo: Path, venv: Path, base: Mapping[str, str], log: Path) -> None:
    """The stack's packages as they are now, and their executables where launch_ros finds them."""
    py = str(venv / 'bin' / 'python')
    _run([py, '-m', 'pip', 'install', '--quiet', '--disable-pip-version-check', '--no-deps',
          '--no-build-isolation', '--force-reinstall', *(str(repo / 'src' / p) for p in PACKAGES)],
         base, log, 'pip install of the stack')
    listing = subprocess.run(
        [py, '-c', 'from importlib.metadata import entry_points\n'
                   'for ep in entry_points(group="console_scripts"):\n'
                   '    print(ep.name, ep.dist.name if ep.dist else "")'],
        env=base, capture_output=True, text=True, check=True, timeout=120).stdout
    for line in listing.splitlines():
        name, _, dist = line.partition(' ')
        if dist.replace('-', '_') in PACKAGES:
            target = venv / 'lib' / dist.replace('-', '_') / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.unlink(missing_ok=True)
            target.symlink_to(venv / 'bin' / name)
