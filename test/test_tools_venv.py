"""The tools venv's set-up says why it cannot run, instead of failing (no ROS graph needed)."""

from __future__ import annotations

import pytest

import tools_venv as tools


def test_a_clone_without_shared_vendor_is_unavailable_with_the_reason(tmp_path):
    clone = tmp_path / 'clone'
    clone.mkdir()
    with pytest.raises(tools.Unavailable, match=r'shared/vendor is absent .* these tests do not run'):
        tools.ensure(clone)


def test_missing_build_tools_are_named(tmp_path, monkeypatch):
    clone = tmp_path / 'clone'
    vendor = tmp_path / 'shared' / 'vendor'
    clone.mkdir()
    vendor.mkdir(parents=True)
    (vendor / 'install.sh').write_text('')
    monkeypatch.setenv('PATH', str(tmp_path / 'empty'))
    with pytest.raises(tools.Unavailable, match=r'cmake, cc, c\+\+, make not found'):
        tools.ensure(clone)


def test_crossing_venvs_drops_the_bootstrap_marker_and_this_venv(monkeypatch):
    import sys
    base = {'_ROS_WHEELS_BOOTSTRAP_COMPLETE': '1', 'LD_LIBRARY_PATH': f'{sys.prefix}/lib:/opt/x',
            'PATH': f'{sys.prefix}/bin:/usr/bin', 'VIRTUAL_ENV': sys.prefix}
    env = tools.tools_env(tools.Path('/tools'), base)
    assert '_ROS_WHEELS_BOOTSTRAP_COMPLETE' not in env
    assert env['LD_LIBRARY_PATH'] == '/opt/x'
    assert env['PATH'] == '/tools/bin:/usr/bin' and env['AMENT_PREFIX_PATH'] == '/tools'
