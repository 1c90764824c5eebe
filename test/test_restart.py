"""Restarts mid-gait with real processes: a killed servo_driver holds the gait until gait/start
(resumed from the measured pose, no jump); killing kinematics or the recorder disturbs nothing.
"""

from __future__ import annotations

import math
import signal
import threading
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from graph import Graph
from snake_msgs_py import contract, qos
from snake_msgs_py.testing import GraphProbe, isolated_env, wait_until

NS = '/restart'
MAX_SPEED_DEG_S = 95.0
# Generous: the machine is shared; each wait ends as soon as its condition holds.
DEADLINE_S = 90.0
DRIVER_POLL_HZ = 30.0      # servo_driver poll_rate_hz default: every joint once per round


class Recorded:
    """joint_targets, joint_states and the planner's /diagnostics in arrival order (probe thread)."""

    def __init__(self, probe: GraphProbe) -> None:
        self._lock = threading.Lock()
        self.events: list[tuple[str, object]] = []
        node = probe.node
        node.create_subscription(JointState, f'{NS}/{contract.JOINT_TARGETS}',
                                 lambda m: self._add('target', m), qos.COMMANDS)
        node.create_subscription(JointState, f'{NS}/{contract.JOINT_STATES}',
                                 lambda m: self._add('state', m), qos.STATES)
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                 qos.DIAGNOSTICS)

    def _add(self, kind: str, msg: object) -> None:
        with self._lock:
            self.events.append((kind, msg))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith('gait_planner: gait planner'):
                level = status.level
                level = int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)
                values = {kv.key: kv.value for kv in status.values}
                self._add('planner', {'level': level, 'message': status.message, **values})

    def snapshot(self) -> list[tuple[str, object]]:
        """A copy of everything so far."""
        with self._lock:
            return list(self.events)

    def count(self, kind: str) -> int:
        """How many messages of one kind arrived so far."""
        return sum(1 for k, _ in self.snapshot() if k == kind)

    def of(self, kind: str, since: int = 0) -> list:
        """Messages of one kind, from event index ``since`` on."""
        return [m for k, m in self.snapshot()[since:] if k == kind]

    def last_planner(self, since: int = 0) -> dict | None:
        """The planner's latest status published after event index ``since``."""
        statuses = self.of('planner', since)
        return statuses[-1] if statuses else None


def start_graph(graph: Graph, bag: str) -> str:
    """board_sim, servo_driver, kinematics, recorder, gait_planner (forever); the board port."""
    port = graph.start_board_sim()
    graph.start('servo_driver', f'port:={port}')
    graph.start('kinematics')
    graph.start('recorder', f'output:={bag}')
    # Subscribers: driver, recorder and this probe, so the probe sees every row. Long move
    # timeouts: this test is about restarts, not about the timeout fault.
    graph.start('gait_planner', 'cycles:=0', 'min_subscribers:=3', 'diagnostics_period_s:=0.2',
                'timeout_factor:=20.0', 'min_timeout_s:=10.0')
    return port


def deg(values) -> list[float]:
    return [math.degrees(v) for v in values]


def stamp_s(msg: JointState) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def call_trigger(probe: GraphProbe, service: str) -> Trigger.Response:
    """Call a Trigger service of the graph (waiting for it with a deadline); the response."""
    client = probe.node.create_client(Trigger, service)
    try:
        wait_until(client.service_is_ready, DEADLINE_S, f'service {service}')
        future = client.call_async(Trigger.Request())
        wait_until(future.done, DEADLINE_S, f'reply of {service}')
        return future.result()
    finally:
        probe.node.destroy_client(client)


def move_times_s(target: JointState, pose_deg: list[float], min_move_deg: float) -> list[float]:
    """|target - pose| / speed (s) of every joint that moves at least min_move_deg."""
    out = []
    for goal, here, speed in zip(deg(target.position), pose_deg, deg(target.velocity)):
        if abs(goal - here) >= min_move_deg:
            assert speed > 0.0, f'joint to move {goal - here:.1f}° has speed 0: {target}'
            out.append(abs(goal - here) / speed)
    return out


def synchronised_from_a_measured_pose(events: list, index: int, min_move_deg: float = 10.0):
    """For the target at events[index]: the move times if, from one of the poses measured
    around it, every joint that moves ≥ min_move_deg arrives at one common time (±4 %); None
    if it is no real move (fewer than two such joints)."""
    target = events[index][1]
    # The planner answers a joint_states message with the target, so the pose it used is
    # among the last three stamped before the target or the first two after it. By their
    # stamps, not by the order this probe received them in: on a busy machine one topic's
    # messages can reach it several joint_states later than the other's.
    at = stamp_s(target)
    states = sorted((m for k, m in events if k == 'state'), key=stamp_s)
    before = [deg(m.position) for m in states if stamp_s(m) <= at][-3:]
    after = [deg(m.position) for m in states if stamp_s(m) > at][:2]
    poses = before[::-1] + after
    assert before, 'no joint_states before the target'
    if len(move_times_s(target, before[-1], min_move_deg)) < 2:
        return None              # no real move from here: nothing to synchronise
    for pose in poses:
        times = move_times_s(target, pose, min_move_deg)
        if len(times) >= 2 and max(times) <= 1.04 * min(times):
            return times
    raise AssertionError(
        f'target {deg(target.position)} at {deg(target.velocity)} °/s is not synchronised from'
        f' any measured pose {poses}')


def test_killed_servo_driver_holds_and_gait_start_resumes_without_a_jump(tmp_path):
    env = isolated_env()
    with GraphProbe(env) as probe, Graph(env, NS, tmp_path) as graph:
        rec = Recorded(probe)
        port = start_graph(graph, str(tmp_path / 'bag'))
        wait_until(lambda: rec.count('target') >= 4, DEADLINE_S, 'four gait rows', 0.05)
        planner = graph.processes['gait_planner']

        assert graph.stop('servo_driver', signal.SIGKILL) == -signal.SIGKILL
        killed_at = len(rec.snapshot())

        def held():
            s = rec.last_planner(killed_at)
            return s if s and s['state'] == 'held' else None
        status = wait_until(held, DEADLINE_S, 'the planner to hold after the driver died', 0.05)
        assert 'feedback lost' in status['message'] and 'gait/start' in status['message'], status
        assert status['level'] in (1, 2), status          # WARN or ERROR, not OK
        targets_when_held = rec.count('target')
        interrupted = rec.of('target')[-1]

        graph.start('servo_driver', f'port:={port}')
        back_at = len(rec.snapshot())
        wait_until(lambda: len(rec.of('state', back_at)) >= 10, DEADLINE_S,
                   'joint_states from the restarted driver', 0.05)
        # The planner may discover the new driver later than this probe: wait until it
        # reports fresh feedback itself. Feedback is back, yet it stays held, sends nothing.
        def planner_has_feedback():
            s = rec.last_planner(back_at)
            return s if s and s['feedback_age_s'] and float(s['feedback_age_s']) < 0.5 else None
        still = wait_until(planner_has_feedback, DEADLINE_S,
                           'the planner to hear the restarted driver', 0.05)
        assert still['state'] == 'held' and 'feedback lost' in still['message'], still
        assert rec.count('target') == targets_when_held, 'a target was sent while held'
        assert planner.alive(), graph.logs()

        # Taken before the call: the resent row may arrive here before the service reply.
        resumed_at = len(rec.snapshot())
        reply = call_trigger(probe, f'{NS}/{contract.GAIT_START}')
        assert reply.success and 'again' in reply.message, reply.message
        wait_until(lambda: len(rec.of('target', resumed_at)) >= 4, DEADLINE_S,
                   'the gait to go on after gait/start', 0.05)
        running = wait_until(lambda: (rec.last_planner(resumed_at) or {}).get('state') == 'running'
                             and rec.last_planner(resumed_at), DEADLINE_S, 'running again', 0.05)
        assert running['hold_reason'] == '', running

        events = rec.snapshot()
        after = [i for i in range(resumed_at, len(events)) if events[i][0] == 'target']
        # The interrupted row goes out again, then the gait continues with the next rows.
        first = events[after[0]][1]
        assert list(first.position) == list(interrupted.position)
        assert rec.count('target') >= targets_when_held + 4
        # No jump: the resent row and the rows after it are synchronised from a pose measured
        # around them. The board finishes the interrupted move while the driver is down, so
        # the resent row is mostly a tiny move (then checked with a 1° threshold, if at all);
        # the next rows are real moves from the measured pose.
        synchronised = [synchronised_from_a_measured_pose(events, after[0], min_move_deg=1.0)]
        synchronised += [synchronised_from_a_measured_pose(events, i) for i in after[1:3]]
        assert any(t is not None for t in synchronised[1:]), synchronised
        for i in after:
            assert max(deg(events[i][1].velocity)) <= MAX_SPEED_DEG_S + 1e-6
        # The joints move no faster than the top speed: between consecutive joint_states at
        # most max speed × (Δt + one poll round of the driver, as one joint's samples are up
        # to a round apart while the stamp is the publish time) + 3° (quantisation).
        states = [m for k, m in events[resumed_at:] if k == 'state']
        assert len(states) >= 10
        for a, b in zip(states, states[1:]):
            dt = abs(stamp_s(b) - stamp_s(a)) + 1.0 / DRIVER_POLL_HZ
            for pa, pb in zip(deg(a.position), deg(b.position)):
                assert abs(pb - pa) <= MAX_SPEED_DEG_S * dt + 3.0, (deg(a.position),
                                                                    deg(b.position), dt)
        log = planner.stderr()
        assert log.count('feedback lost') == 1, log   # logged once, not per tick
        assert 'Traceback' not in graph.logs(), graph.logs()


def test_killed_kinematics_and_recorder_do_not_disturb_the_gait(tmp_path):
    env = isolated_env()
    with GraphProbe(env) as probe, Graph(env, NS, tmp_path) as graph:
        rec = Recorded(probe)
        poses = probe.collect(PoseArray, f'{NS}/{contract.BODY_POSES}', qos.OUTPUTS)
        start_graph(graph, str(tmp_path / 'bag1'))
        wait_until(lambda: rec.count('target') >= 3 and poses, DEADLINE_S,
                   'gait rows and body poses', 0.05)
        planner = graph.processes['gait_planner']
        since = len(rec.snapshot())

        assert graph.stop('kinematics', signal.SIGKILL) == -signal.SIGKILL
        n = rec.count('target')
        wait_until(lambda: rec.count('target') >= n + 2, DEADLINE_S,
                   'rows while kinematics is down', 0.05)
        kinematics = graph.start('kinematics')
        n_poses = len(poses)
        try:
            wait_until(lambda: len(poses) > n_poses + 5, DEADLINE_S,
                       'body poses from the restarted kinematics', 0.05)
        except TimeoutError as err:
            raise AssertionError(f'{err}; kinematics alive: {kinematics.alive()}\n'
                                 f'{graph.logs()}') from err

        assert graph.stop('recorder', signal.SIGKILL) == -signal.SIGKILL
        n = rec.count('target')
        try:
            wait_until(lambda: rec.count('target') >= n + 2, DEADLINE_S,
                       'rows while the recorder is down', 0.05)
        except TimeoutError as err:
            raise AssertionError(f'{err}; the planner says {rec.last_planner()}\n'
                                 f'{graph.logs()}') from err
        bag2 = tmp_path / 'bag2'
        recorder = graph.start('recorder', f'output:={bag2}')
        wait_until(lambda: 'recording' in recorder.stderr(), DEADLINE_S,
                   'the restarted recorder', 0.05)
        n = rec.count('target')
        wait_until(lambda: rec.count('target') >= n + 3, DEADLINE_S,
                   'rows after the restarts', 0.05)
        # A status after the last rows, so "never held" covers the whole time.
        last = len(rec.snapshot())
        wait_until(lambda: rec.last_planner(last), DEADLINE_S, 'a fresh planner status', 0.05)
        statuses = rec.of('planner', since)
        assert {s['state'] for s in statuses} == {'running'}, statuses
        assert not [s for s in statuses if s['level'] == 2 or s['hold_reason']], statuses
        assert planner.alive() and recorder.alive(), graph.logs()
        # The rows keep their order through the restarts: closed-loop rows 2..7 repeating.
        rows = [tuple(round(v, 1) for v in deg(m.position)) for m in rec.of('target')]
        assert len(rows) >= 10 and all(a != b for a, b in zip(rows, rows[1:])), rows
        assert recorder.stop() == 0, recorder.stderr()
        assert (bag2 / 'metadata.yaml').is_file()
        assert 'Traceback' not in graph.logs(), graph.logs()
