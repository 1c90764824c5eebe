"""Shared fixtures of the integration tests (real node processes)."""

from __future__ import annotations

from pathlib import Path

import pytest

from snake_msgs_py.testing import isolated_env

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment of an isolated ROS graph (own domain, localhost discovery)."""
    return isolated_env()


@pytest.fixture
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope='session')
def tools_venv() -> Path:
    """The venv with the ros2 CLI, launch and tf2_msgs (test/tools_venv.py), made once per session; skips without ../shared/vendor."""
    import tools_venv as tools

    try:
        return tools.ensure(REPO)
    except tools.Unavailable as err:
        pytest.skip(str(err))
