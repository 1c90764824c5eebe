"""scripts/run.sh recovers the bag itself when the recorder is killed mid-run."""

from __future__ import annotations

import os
import signal
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from bag_contents import NS, decoded, recorded, topic_counts_rosbags
from graph import child_pid, children
from snake_msgs_py import contract, qos
from snake_msgs_py.testing import GraphProbe, NodeProcess, wait_until
from snake_servo_driver.sc16a import protocol
from snake_servo_driver.sim.pty import read_arrivals


def test_killed_recorder_is_recovered_by_run_sh(tmp_path, repo, ros_env):
    bag = tmp_path / 'killed'
    mcap = bag / f'{bag.name}_0.mcap'
    arrivals = tmp_path / 'arrivals.csv'
    run = NodeProcess(['bash', str(repo / 'scripts' / 'run.sh'), '--cycles', '0', '--bag', str(bag),
                       '--no-report', '--arrivals', str(arrivals)], ros_env, name='run_sh', workdir=tmp_path)
    try:
        with GraphProbe(ros_env) as probe:
            reports = probe.collect(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
            wait_until(lambda: 'until Ctrl-C' in run.stdout() or not run.alive(), 120, 'the graph to start')
            wait_until(lambda: (recorded(reports, f'{NS}/{contract.JOINT_TARGETS}') > 0
                                and recorded(reports, f'{NS}/{contract.JOINT_STATES}') > 0)
                       or not run.alive(), 120, 'the recorder to record joint_targets and joint_states')
        assert run.alive(), run.stdout() + run.stderr()
        pid = child_pid(run.proc.pid, 'recorder')
        assert pid is not None, children(run.proc.pid)
        # The recorder closes a chunk at least every second: let two more reach the disk, so
        # that targets, frames and states are in them, before killing it.
        for _ in range(2):
            size = mcap.stat().st_size if mcap.exists() else 0
            wait_until(lambda: mcap.exists() and mcap.stat().st_size > size or not run.alive(), 120,
                       'another chunk of the bag on disk')
        assert run.alive(), run.stdout() + run.stderr()
        os.kill(pid, signal.SIGKILL)
        code = run.proc.wait(120)
    finally:
        run.stop()
    out = run.stdout() + run.stderr()
    assert code == 1, out   # the run did not complete: the recording stopped
    assert 'The recorder was killed by signal 9 (SIGKILL)' in out
    recovered = Path(f'{bag}_recovered')
    assert f'Recovered bag: {recovered}' in out
    assert f'Bag:  {recovered}' in out
    # The recovered bag is finished and reads with an independent reader; the original stays.
    assert (recovered / 'metadata.yaml').is_file() and mcap.is_file()
    counts = topic_counts_rosbags(recovered)
    assert counts[f'{NS}/joint_states'][1] > 0, counts
    assert len(decoded(recovered, f'{NS}/joint_states')) == counts[f'{NS}/joint_states'][1]
    # board_sim's arrival truth is in the bag's clock: the first position frame in the bag's
    # servo_commands landed at the board within a second of the recorder logging it, where
    # another clock would be off by years.
    rows = read_arrivals(arrivals)
    assert rows, 'no arrival rows'
    decoder = protocol.CommandDecoder()
    with open(recovered / f'{recovered.name}_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        log_ns, first = next((m.log_time, item) for _, _, m, msg in
                             reader.iter_decoded_messages(topics=[f'{NS}/servo_commands'])
                             for b in bytes(msg.data)
                             if isinstance(item := decoder.feed_byte(b), protocol.PositionFrame))
    same = [r['command_time_ns'] for r in rows
            if (r['channel'], r['position'], r['speed']) == (first.channel, first.position, first.speed)]
    assert min(abs(t - log_ns) for t in same) < 1e9, (first, log_ns, same[:5])
    try:
        os.killpg(run.proc.pid, 0)
        raise AssertionError('a node of the run is still alive')
    except ProcessLookupError:
        pass   # no node left behind
