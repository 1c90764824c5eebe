"""Tests of the diagnostics helper shaped like diagnostic_updater."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from snake_msgs_py import contract, diagnostics, qos
from snake_msgs_py.testing import GraphProbe, isolated_env, wait_until


def test_levels_are_diagnostic_status_constants_from_ints_or_bytes():
    assert diagnostics.level_of(0) == DiagnosticStatus.OK
    assert diagnostics.level_of(2) == DiagnosticStatus.ERROR
    assert diagnostics.level_of(DiagnosticStatus.WARN) == DiagnosticStatus.WARN
    with pytest.raises(ValueError, match='expected 0..3'):
        diagnostics.level_of(7)
    with pytest.raises(ValueError, match='expected OK'):
        diagnostics.level_of(b'\x09')


def test_status_wrapper_summary_and_values_are_capped():
    stat = diagnostics.StatusWrapper('node: task', 'hw')
    stat.summary(1, 'x' * 10_000)
    stat.add('ratio', 1 / 3)
    stat.add('count', 7)
    for i in range(diagnostics.MAX_VALUES + 50):
        stat.add(f'k{i}', i)
    msg = stat.to_msg()
    assert msg.level == DiagnosticStatus.WARN and msg.hardware_id == 'hw'
    assert len(msg.message) <= contract.MAX_REASON_CHARS + 60 and '10000 characters' in msg.message
    values = {kv.key: kv.value for kv in msg.values}
    assert values['ratio'] == '0.333333' and values['count'] == '7'
    assert len(msg.values) == diagnostics.MAX_VALUES


def test_updater_publishes_named_tasks_periodically_and_on_force_update():
    env = isolated_env()
    with GraphProbe(env, 'diag_probe') as probe, GraphProbe(env, 'diag_node') as host:
        got = probe.collect(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
        calls = []

        def task(stat):
            calls.append(1)
            stat.summary(diagnostics.ERROR if len(calls) > 1 else diagnostics.OK, 'state')
            stat.add('calls', len(calls))
        with host.lock:
            updater = diagnostics.Updater(host.node, period_s=3600.0, hardware_id='/dev/x')
            updater.add('task one', task)
        wait_until(lambda: host.node.count_subscribers(contract.DIAGNOSTICS) > 0, 10.0,
                   'the probe to subscribe')
        # The period is an hour: what arrives is force_update's.
        updater.force_update()
        wait_until(lambda: got, 10.0, 'a forced /diagnostics')
        (status,) = got[0].status
        assert status.name == '/diag_node: task one' and status.hardware_id == '/dev/x'
        assert status.level == diagnostics.OK and status.values[0].value == '1'
        updater.setHardwareID('/dev/y')
        updater.force_update()
        wait_until(lambda: len(got) >= 2, 10.0, 'a second forced /diagnostics')
        assert got[1].status[0].level == diagnostics.ERROR
        assert got[1].status[0].hardware_id == '/dev/y'
