"""pytest hooks for every test of the repository: each test's ROS domains go back when it ends.

snake_msgs_py.testing.isolated_env claims a domain id machine-wide (so suites side by side
never share one); a test's own claims are released after its teardown, a module or session
fixture's when the process exits.
"""

from __future__ import annotations

from typing import Any, Iterator

import pytest

from snake_msgs_py import testing


@pytest.hookimpl(hookwrapper=True)
def pytest_fixture_setup(fixturedef: Any, request: Any) -> Iterator[None]:
    """Domains a module/session fixture claims outlive the test that set it up."""
    with testing.fixture_setup(outlives_test=fixturedef.scope != 'function'):
        yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: Any, nextitem: Any) -> Iterator[None]:
    """After the test's fixtures are torn down (its node processes stopped), give its domains back."""
    yield
    testing.release_test_domains()
