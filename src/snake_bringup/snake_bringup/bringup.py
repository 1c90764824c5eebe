"""Bring up the snake graph, run the gait, record a bag, and say truthfully how it ended.

    snake_bringup [--cycles N] [--bag DIR] [--board sc16a|dynamixel] [--port DEVICE] ...
    (scripts/run.sh is this command after setting up .venv; --help lists every option)

The run is ready when the graph says so (the recorder's /diagnostics report messages on
every topic the run needs); the gait then starts through gait/start, and the time limit
counts from there. It ends one of three ways:
- complete: the planner's /diagnostics say ``done``; the graph is stopped, the bag
  summarised and reported; exit 0;
- interrupted (SIGINT or SIGTERM, to this process or its whole process group): the nodes
  are stopped in order, ``Interrupted`` and the bag summary are printed; exit 130;
- failed (a node died, nothing became ready, the gait did not finish in time): the node is
  named with its exit code and last log lines, the bag is recovered if the recorder could not
  finish it; exit 1.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Callable, Sequence

from snake_msgs_py import contract
from snake_msgs_py.runtime.process import describe_exit, executable

from snake_bringup import options as opts
from snake_bringup import params_file, recovery
from snake_bringup.errors import OptionError, SnakeBringupError, StartError
from snake_bringup.graph import Graph

if TYPE_CHECKING:   # rclpy is imported once the graph starts (option errors need none)
    from snake_bringup.watch import GraphWatch

EXIT_OK, EXIT_FAILED, EXIT_BAD_OPTIONS, EXIT_INTERRUPTED = 0, 1, 2, 130
READY_TIMEOUT_S = 90.0         # start-up of every node, on a loaded machine
START_TIMEOUT_S = 30.0         # gait/start answered and accepted
# After the planner is done: joint_states the recorder must report more before the stop (a
# little over the review's MOVE_SETTLE_S at the 30 Hz poll rate: the last move has ended in
# the bag), and the longest wait.
SETTLE_STATES = 36
SETTLE_TIMEOUT_S = 10.0
# A gait cycle takes about 3 s at full speed; the limit counts from the gait's start.
FINISH_BASE_S, FINISH_PER_CYCLE_S = 60.0, 15.0
LOG_TAIL_LINES = 8
WAKE_S = 0.1                   # the supervising loop's longest sleep (signals set a flag)
# One-process mode: the node classes in the container (recorder first, so it is destroyed last).
RECORDER_NODE = 'snake_msgs_py.recorder.node:Recorder'
ROBOT_NODES = ('snake_servo_driver.node:ServoDriverNode', 'snake_kinematics.node:KinematicsNode',
               'snake_gait.node:GaitPlannerNode')
# The one process's executor unless --executor says otherwise: events, cheaper per callback
# (the recorder's publish times are the senders' stamps on either executor).
CONTAINER_EXECUTOR = 'events'


class Interrupted(SnakeBringupError):
    """SIGINT or SIGTERM arrived."""


class Failed(SnakeBringupError):
    """The run cannot go on; the message says why."""


def ready_topics(o: opts.RunOptions) -> list[str]:
    """The topics the recorder must be recording before the gait starts (full names)."""
    ns = o.namespace.rstrip('/')
    return [f'{ns}/{t}' for t in (contract.JOINT_STATES, contract.SERVO_COMMANDS,
                                 contract.BODY_POSES, contract.ODOM, contract.MARKERS)]


class Run:
    """One bring-up: the graph's processes, its watch, and how the run ends."""

    def __init__(self, o: opts.RunOptions, out: 'TextOut') -> None:
        self.o = o
        self.out = out
        self.signal: int | None = None
        self._wake = threading.Event()
        self.graph: Graph | None = None
        self.watch: GraphWatch | None = None
        self.bag = o.bag

    # -- signals --------------------------------------------------------------------------

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        # A flag only (no locks in a handler); the supervising loop looks every WAKE_S.
        if self.signal is None:
            self.signal = signum

    def install_signals(self) -> None:
        """SIGINT, SIGTERM and SIGHUP stop the run, even where SIGINT was ignored at start
        (a script's background job): Python, unlike a shell, may take an ignored signal back."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, self._on_signal)

    def _check(self) -> None:
        """Raise Interrupted or Failed when a signal came or a node died."""
        if self.signal is not None:
            raise Interrupted(signal.Signals(self.signal).name)
        dead = self.graph.died() if self.graph is not None else None
        if dead is not None:
            name, code = dead
            raise Failed(f'{name} {describe_exit(code)}')

    def _wait(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Wait for ``condition`` (checking signals and processes); Failed naming ``what``."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            self._check()
            if time.monotonic() > deadline:
                raise Failed(f'{what} not within {timeout_s:.0f} s')
            self._wake.wait(WAKE_S)
            self._wake.clear()

    # -- start ----------------------------------------------------------------------------

    def _ros_common(self) -> list[str]:
        return [f'executor:={self.o.executor}'] if self.o.executor else []

    def _driver_values(self, port: str) -> dict[str, object]:
        if self.o.board == 'dynamixel':
            return {'port': port, 'board': 'dynamixel', 'dynamixel.baudrate': self.o.baud}
        return {'port': port, 'sc16a.baudrate': self.o.baud}

    def _planner_values(self) -> dict[str, object]:
        # Held until the bring-up's gait/start; the first row waits for two joint_targets
        # subscribers (the driver and the recorder), so the bag holds the whole gait.
        values: dict[str, object] = {'cycles': self.o.cycles, 'autostart': False,
                                     'min_subscribers': 2}
        if self.o.drive:
            values['control'] = 'cmd_vel'
        return values

    @staticmethod
    def _as_params(values: dict[str, object]) -> list[str]:
        return [f'{k}:={str(v).lower() if isinstance(v, bool) else v}' for k, v in values.items()]

    def start(self) -> None:
        """Start the graph's processes (every start step checks signals and deaths)."""
        o = self.o
        env = dict(os.environ)
        self.graph = graph = Graph(env, o.namespace, o.log_dir)
        from snake_bringup.watch import GraphWatch as Watch
        self.watch = Watch(o.namespace, on_change=self._wake.set)
        if o.attach:
            self.out.say(f'Watching the snake graph under {o.namespace} (started elsewhere)')
            return
        self.out.say(f'Starting the snake graph under {o.namespace} (logs in {o.log_dir})')
        common = self._ros_common()
        if o.processes != 'one':
            graph.start('recorder', *common, f'output:={o.bag}')
        port = o.port
        if o.simulated:
            sim_args = ['--baud', str(o.baud), *o.sim_args]
            if o.arrivals is not None:
                o.arrivals.parent.mkdir(parents=True, exist_ok=True)
                sim_args += ['--arrivals', str(o.arrivals)]
            if o.board == 'dynamixel':
                sim_args += ['--ids', '1,2,3,4']
            port = graph.start_simulator(o.board, sim_args)
            what = ('simulated Dynamixel bus (XL430-W250, IDs 1-4)' if o.board == 'dynamixel'
                    else 'simulated SC16A board')
            sim = opts.SIMULATOR[o.board]
            self.out.say(f'  {sim:<14} {what} on {os.path.realpath(port)} at {o.baud} baud'
                         + (f' ({" ".join(o.sim_args)})' if o.sim_args else ''))
            if o.arrivals is not None:
                self.out.say(f'                 servo arrivals to {o.arrivals}')
        else:
            kind = 'Dynamixel bus' if o.board == 'dynamixel' else 'SC16A board'
            self.out.say(f'  hardware       {kind} on {port} at {o.baud} baud')
        self._check()
        if o.processes != 'separate':
            # Per node, from a file: in one process a -p reaches every node that declares the
            # name, and the planner and the driver both have 'autostart'.
            sections: dict[str, dict[str, object]] = {
                'servo_driver': self._driver_values(port), 'gait_planner': self._planner_values()}
            nodes: tuple[str, ...] = ROBOT_NODES
            if o.processes == 'one':
                sections['recorder'] = {'output': str(o.bag)}
                nodes = (RECORDER_NODE, *ROBOT_NODES)
            path = params_file.write(o.log_dir / 'params.yaml', sections)
            executor = o.executor or CONTAINER_EXECUTOR
            graph.start('snake_container', f'executor:={executor}', extra_args=nodes, key='robot',
                        ros_extra=['--params-file', str(path)])
            self.out.say(f'  {"recorder, " if o.processes == "one" else ""}servo_driver,'
                         f' kinematics, gait_planner in one process ({executor} executor)'
                         + ('' if o.processes == 'one' else '; recorder beside it'))
        else:
            graph.start('servo_driver', *common, *self._as_params(self._driver_values(port)))
            graph.start('kinematics', *common)
            graph.start('gait_planner', *common, *self._as_params(self._planner_values()))
            self.out.say('  servo_driver, kinematics, gait_planner, recorder started')

    def wait_ready(self) -> None:
        """Until the recorder records every topic the run needs (Failed naming what is missing)."""
        assert self.watch is not None
        watch = self.watch
        if not self.o.record:
            def driver_ok() -> bool:
                st = watch.status('servo_driver')
                return st is not None and st.level == 0 and watch.status('gait_planner') is not None
            try:
                self._wait(driver_ok, READY_TIMEOUT_S, 'the graph ready')
            except Failed as err:
                if 'not within' not in str(err):
                    raise
                st = watch.status('servo_driver')
                said = st.message if st is not None else 'no /diagnostics from it'
                raise Failed(f'servo_driver not OK within {READY_TIMEOUT_S:.0f} s: {said}') from None
            return
        topics = ready_topics(self.o)

        def missing() -> list[str]:
            return [t for t in topics if watch.recorded(t) <= 0]

        try:
            self._wait(lambda: not missing(), READY_TIMEOUT_S, 'the graph ready')
        except Failed as err:
            if 'not within' not in str(err):
                raise
            driver = watch.status('servo_driver')
            hint = f'; servo_driver says: {driver.message}' if driver is not None else ''
            if watch.status('recorder') is None:
                raise Failed(f'no /diagnostics from the recorder within {READY_TIMEOUT_S:.0f} s'
                             f'{hint}') from None
            raise Failed(f'the recorder has recorded nothing on {", ".join(missing())} within'
                         f' {READY_TIMEOUT_S:.0f} s{hint}') from None

    def begin(self) -> None:
        """Start the gait (table control) or the drive, and say what happens next."""
        o, ns = self.o, self.o.namespace
        assert self.watch is not None
        if not o.drive:
            deadline = time.monotonic() + START_TIMEOUT_S
            while True:
                ok, message = self.watch.start_gait(max(1.0, deadline - time.monotonic()))
                if ok:
                    break
                self._check()
                # Refused (e.g. the planner has no joint_states yet): ask again until the deadline.
                if time.monotonic() > deadline:
                    raise Failed(f'the gait did not start: {message}')
                self._wake.wait(0.5)
            cycles = self.cycles()
            self.out.say(f'Running {cycles} gait cycle(s) ...' if cycles
                         else 'Running the gait until Ctrl-C ...')
        elif o.demo:
            assert self.graph is not None
            proc = self.graph.start('drive_demo', extra_args=['--cycles', str(o.demo_cycles)])
            self.graph.expect_exit('drive_demo')
            self.out.say('Driving the scripted drive (drive_demo: straight, left, right, stop) ...')
            del proc
        else:
            self.out.say(f'Waiting for cmd_vel on {ns.rstrip("/")}/cmd_vel (geometry_msgs/Twist),'
                         ' e.g. from another terminal:')
            self.out.say(f'  drive_demo --ros-args -r __ns:={ns}')
            self.out.say(f'  ros2 run teleop_twist_keyboard teleop_twist_keyboard --ros-args -r __ns:={ns}')
            self.out.say('Recording until Ctrl-C ...' if o.cycles == 0
                         else f'Recording until {o.cycles} cycles are driven ...')

    def cycles(self) -> int:
        """The cycles the run lasts (0: until Ctrl-C); attached, the planner's own setting."""
        if not self.o.attach or self.watch is None:
            return self.o.cycles
        st = self.watch.status('gait_planner')
        try:
            return int(st.values.get('cycles', '0')) if st is not None else 0
        except ValueError:
            return 0

    def planner_done(self) -> str | None:
        """The planner's summary once its /diagnostics say the gait is done, else None."""
        assert self.watch is not None
        st = self.watch.status('gait_planner')
        if st is None or st.values.get('state') != 'done':
            return None
        return f'{st.values.get("cycles_done", "?")} cycles, {st.values.get("rows_published", "?")} rows'

    def supervise(self) -> str:
        """Until the run completes (its summary), a signal (Interrupted) or a failure (Failed)."""
        o = self.o
        if o.demo:
            assert self.graph is not None
            demo = self.graph.processes['drive_demo']
            self._wait(lambda: not demo.alive(), float('inf'), 'the scripted drive')
            code = demo.proc.wait()
            if code != 0:
                raise Failed(f'drive_demo {describe_exit(code)}')
            return 'the scripted drive'
        cycles = self.cycles()
        if cycles == 0:
            self._wait(lambda: False, float('inf'), 'Ctrl-C')
        limit = 0.0 if o.drive else FINISH_BASE_S + FINISH_PER_CYCLE_S * cycles
        summary: list[str] = []

        def done() -> bool:
            s = self.planner_done()
            if s:
                summary.append(s)
            return bool(s)

        try:
            self._wait(done, limit or float('inf'), 'the gait to finish')
        except Failed as err:
            if 'not within' in str(err):
                st = self.watch.status('gait_planner') if self.watch else None
                said = f' (the planner says: {st.message})' if st is not None else ''
                raise Failed(f'gait_planner did not finish {cycles} cycles within {limit:.0f} s'
                             f' of the gait\'s start{said}') from None
            raise
        self._settle()
        return summary[0]

    def _settle(self) -> None:
        """After the planner's done: until the recorder reports SETTLE_STATES more joint_states,
        so the bag shows the last move ending (the planner is done when every joint is within
        its tolerance, a few degrees before it arrives); at most SETTLE_TIMEOUT_S."""
        watch = self.watch
        if watch is None or not self.o.record:
            return
        topic = f'{self.o.namespace.rstrip("/")}/{contract.JOINT_STATES}'
        want = watch.recorded(topic) + SETTLE_STATES
        try:
            self._wait(lambda: watch.recorded(topic) >= want, SETTLE_TIMEOUT_S, 'the last move to settle')
        except Failed as err:
            if 'not within' not in str(err):
                raise   # a death or a signal meanwhile; a slow recorder only shortens the record

    # -- stop and report ----------------------------------------------------------------

    def stop(self) -> dict[str, int]:
        """Stop every process in order (planner, ..., recorder last) and leave the graph."""
        if self.watch is not None:
            self.watch.close()
            self.watch = None
        if self.graph is None:
            return {}
        return self.graph.stop_all()

    def recorder_key(self) -> str:
        """The process that writes the bag."""
        return 'robot' if self.o.processes == 'one' else 'recorder'

    def recover_if_needed(self, codes: dict[str, int]) -> bool:
        """Recover the bag when its recorder did not finish it; True if a copy was made."""
        key = self.recorder_key()
        code = codes.get(key)
        if code is None or code == 0:
            return False
        mcap = self.o.bag / f'{self.o.bag.name}_0.mcap'
        self.out.say('')
        self.out.say(f'The recorder {describe_exit(code)}, so its bag is unfinished;'
                     f' see {self.o.log_dir / (key + ".log")}.')
        if not mcap.is_file() or mcap.stat().st_size == 0:
            self.out.say(f'Nothing to recover: {mcap} is missing or empty.')
            return False
        target = recovery.recovery_target(self.o.bag)
        if target is None:
            where = ', '.join(str(f) for f in recovery.recovery_folders(self.o.bag))
            self.out.err(f'No room for a recovered copy ({recovery.recovery_needs(self.o.bag)} bytes'
                         f' with its margin) in {where}. Free some space, or recover onto another'
                         ' disk with:')
            self.out.err(f'  {recovery.command(self.o.bag, "<folder with room>/" + self.o.bag.name + "_recovered")}')
            return False
        if target.parent != self.o.bag.parent:
            self.out.say(f'No room beside the bag for the recovered copy; writing it to {target.parent}.')
        self.out.say(f'Recovering what it wrote (all but the last second or so) with:'
                     f' {recovery.command(self.o.bag, str(target))}')
        proc = subprocess.run([executable('snake_bag'), 'recover', str(self.o.bag), '--out',
                               str(target)], capture_output=True, text=True)
        if proc.returncode != 0:
            recovery.discard(target)
            self.out.err(f'run.sh: the recovery failed: {(proc.stderr or proc.stdout).strip()[-500:]}')
            self.out.err(f'The unfinished bag stays in {self.o.bag}.')
            return False
        self.out.say(f'Saved: {proc.stdout.strip()}')
        self.out.say(f'Recovered bag: {target}   (the unfinished original stays in {self.o.bag})')
        self.bag = target
        return True

    def bag_info(self) -> None:
        """Print snake_bag info of the bag (if it is there)."""
        if (self.bag / 'metadata.yaml').is_file():
            self.out.say('')
            self.out.flush()
            subprocess.run([executable('snake_bag'), 'info', str(self.bag)])

    def bag_report(self) -> None:
        """Write the bag's report (unless --no-report) and say where."""
        if not self.o.report or not (self.bag / 'metadata.yaml').is_file():
            return
        proc = subprocess.run([executable('snake_bag'), 'report', str(self.bag)],
                              capture_output=True, text=True)
        self.out.say('')
        if proc.returncode == 0:
            self.out.say(f'Report: {proc.stdout.strip()}   (figures and the run\'s numbers)')
        else:
            self.out.say(f'No report: {(proc.stderr or proc.stdout).strip()[-300:]}')

    def show_failure(self, reason: str, codes: dict[str, int]) -> None:
        """Name the failure, every process that ended badly and the last lines of its log."""
        self.out.err(f'run.sh: the run did not complete: {reason}')
        if self.graph is None:
            return
        for key, proc in self.graph.processes.items():
            code = codes.get(key, 0)
            bad = code not in (0, -signal.SIGINT) or key in reason
            if not bad:
                continue
            self.out.err(f'--- {key} {describe_exit(code)}; last lines of {proc.stderr_path}:')
            for line in proc.tail(LOG_TAIL_LINES):
                self.out.err(f'    {line}')

    def footer(self) -> None:
        """Where the bag and logs are, and what to do next."""
        self.out.say('')
        self.out.say(f'Bag:  {self.bag}')
        if self.o.arrivals is not None:
            self.out.say(f'Arrivals: {self.o.arrivals}   (the simulator\'s exact servo arrivals)')
        self.out.say(f'Logs: {self.o.log_dir}')

    def execute(self) -> int:
        """The whole run; its exit code."""
        if self.o.attach:
            return self.execute_attached()
        self.install_signals()
        self.o.log_dir.mkdir(parents=True, exist_ok=True)
        self.o.bag.parent.mkdir(parents=True, exist_ok=True)
        outcome, reason, summary = 'failed', '', ''
        try:
            self.start()
            self.wait_ready()
            self.begin()
            summary = self.supervise()
            outcome = 'complete'
        except Interrupted:
            outcome = 'interrupted'
        except (Failed, StartError) as err:
            reason = str(err)
        finally:
            # Signals from here on are the same request: the stop is already under way.
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                signal.signal(sig, signal.SIG_IGN)
            codes = self.stop()
        if outcome == 'interrupted':
            self.out.say('')
            recovered = self.recover_if_needed(codes)
            self.out.say('Interrupted: the graph is stopped; the bag was recovered.' if recovered
                         else 'Interrupted: the graph is stopped and the bag finalised.')
            self.bag_info()
            self.bag_report()
            self.footer()
            return EXIT_INTERRUPTED
        if outcome == 'failed':
            self.out.say('')
            self.show_failure(reason, codes)
            self.recover_if_needed(codes)
            self.bag_info()
            self.footer()
            return EXIT_FAILED
        self.out.say('')
        self.out.say(f'Run complete: {summary}')
        recovered = self.recover_if_needed(codes)
        if recovered:
            self.bag_info()
            self.footer()
            return EXIT_FAILED
        self.bag_info()
        self.bag_report()
        self.footer()
        self.out.say(f'Next: snake_bag info|export|plot|report {self.bag}   (in .venv/bin; source'
                     ' scripts/env.sh first)')
        self.out.say(f'      ros2 bag info {self.bag}                    (from a ROS 2 Jazzy install)')
        self.out.say(f'      or open {self.bag.name}_0.mcap in Foxglove.')
        return EXIT_OK


    def execute_attached(self) -> int:
        """Ready, gait/start, done, for a graph someone else started; the exit code."""
        self.install_signals()
        try:
            self.start()
            self.wait_ready()
            self.begin()
            summary = self.supervise()
        except Interrupted:
            self.out.say('Interrupted.')
            return EXIT_INTERRUPTED
        except (Failed, StartError) as err:
            self.out.err(f'snake_bringup: the run did not complete: {err}')
            return EXIT_FAILED
        finally:
            self.stop()
        self.out.say(f'Run complete: {summary}')
        return EXIT_OK


class TextOut:
    """Where the bring-up's messages go: stdout for the run's story, stderr for failures."""

    def say(self, line: str) -> None:
        """One line on stdout."""
        print(line, flush=True)

    def err(self, line: str) -> None:
        """One line on stderr."""
        print(line, file=sys.stderr, flush=True)

    def flush(self) -> None:
        """Flush both (before a child writes to the same terminal)."""
        sys.stdout.flush()
        sys.stderr.flush()



def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of snake_bringup (and scripts/run.sh); the run's exit code."""
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        options = opts.parse(args)
    except OptionError as err:
        print(f'run.sh: {err}', file=sys.stderr)
        return EXIT_BAD_OPTIONS
    code = Run(options, TextOut()).execute()
    if argv is None:
        sys.exit(code)
    return code


if __name__ == '__main__':
    main()
