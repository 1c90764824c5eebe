"""The kinematics node: joint_states in; body_poses, odom, markers and /diagnostics out.

odom reports base_link, the virtual chassis of chassis.py, in odom, with its body-frame twist
and covariances that grow with the distance travelled. A joint_states longer than any valid
one is refused by its size before it is deserialized.

A thin adapter over body.py (shape) and friction.py (world motion). The joint_states
subscription only keeps the newest message (raw bytes, not even deserialised); a timer at
``process_rate_hz`` takes the newest one, validates it, advances the world motion
(friction.WorldModel.track: a solve whenever the joints have moved ``world_step_rad``, a big
jump walked in steps of that size) and publishes body_poses, odom and markers, rate-limited.
So the cost per second is bounded by the timer and the joint motion, not by the joint_states
rate. ``process_rate_hz`` = 0 processes every message in the subscription callback instead.
By default the node spins on rclpy's C++ EventsExecutor (parameter ``executor``), whose
per-message cost is a fraction of the Python executor's.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from snake_msgs_py import contract, diagnostics, messages, qos, spin
from snake_msgs_py.errors import ContractError
from snake_kinematics import body, chassis, friction, ros_output
from snake_kinematics.errors import KinematicsError

# Measured joints may sit a little past eq. 12 (servo overshoot, calibration rounding):
# accept them up to this margin, reject anything further as a bad message.
DEFAULT_LIMIT_MARGIN_RAD = math.radians(5.0)
# The newest joint_states is processed at 100 Hz, the default body_poses rate: plenty for
# RViz and the planner, and a tenth of the timer work of processing every 1 kHz message.
DEFAULT_PROCESS_RATE_HZ = 100.0
# Markers follow the servo driver's default 30 Hz joint_states one for one; at 1 kHz input
# they cost about 0.5% of a core at this rate (BENCHMARKS.md).
DEFAULT_MARKERS_RATE_HZ = 30.0
# How soon after joint_states pause the held-back outputs are checked again (s).
FLUSH_PERIOD_S = 0.02
EXECUTORS = ('events', 'python')
INPUTS = ('poll', 'callback')


def _never_called(data: bytes) -> None:
    """Callback of the polled subscription, whose node no executor spins."""

_FRICTION_PARAMS = ('friction_forward', 'friction_backward', 'friction_lateral', 'friction_connector')
_POSITIVE_PARAMS = ('l', 'joint_limit_rad', 'world_step_rad') + _FRICTION_PARAMS
_DRIFT_PARAMS = ('odom_variance_per_m', 'odom_yaw_variance_per_m', 'odom_yaw_variance_per_rad',
                 'odom_twist_relative_error')
_NON_NEGATIVE_PARAMS = ('max_output_rate_hz', 'max_markers_rate_hz', 'twist_window_s') + _DRIFT_PARAMS
# Covariance defaults (README, scripts/odom_drift.py): the friction model with every
# coefficient off by up to ×2 is off by 1.7 cm rms along and 0.75 cm across the 9.9 cm a
# Table 1 cycle travels: 0.003 m²/m for x and y (the larger, for both); ±1° joint offsets
# turn it by 0.35° rms a cycle: 4e-4 rad²/m. Per radian turned, and the relative velocity
# error (1.7/9.9 rounded up), are engineering estimates until turns are measured.
DEFAULT_DRIFT = chassis.DriftRates(position_m2_per_m=0.003, yaw_rad2_per_m=4e-4,
                                   yaw_rad2_per_rad=0.01, twist_relative_error=0.2)
# The twist is the mean velocity over this window: a few joint_states at the servo driver's
# 30 Hz, and a few of the model's solved steps, so it does not jump between 0 and a step.
DEFAULT_TWIST_WINDOW_S = 0.1


def _next_slot(slot_s: float, now_s: float, period_s: float) -> float:
    """The earliest time (s) of the next output of a rate limit that just let one out at now_s.

    Slots advance by a whole period from the last one, so a process timer whose ticks jitter
    around the same period is not cut to every other tick; no two outputs come closer than
    half a period, and over any run there is at most one more than the period allows.
    """
    return max(slot_s + period_s, now_s + 0.5 * period_s)


def _float_param(description: str, low: float, high: float, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=[FloatingPointRange(from_value=low, to_value=high)])


class KinematicsNode(Node):
    """Body shape and world motion from measured joint angles."""

    def __init__(self) -> None:
        super().__init__('kinematics')
        defaults = friction.Friction()
        self.declare_parameter('l', body.DEFAULT_HALF_LENGTH_M, _float_param(
            'Link half-length l in m: half the centre member and the transverse half-length '
            'of each cross (r = sqrt(2)*l)', 1e-3, 10.0))
        self.declare_parameter('joint_count', contract.NUM_JOINTS, ParameterDescriptor(
            description='Number of joints (links = joints + 1); names joint_1..joint_N',
            read_only=True, integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))
        self.declare_parameter(
            'joint_limit_rad', contract.JOINT_LIMIT_RAD + DEFAULT_LIMIT_MARGIN_RAD, _float_param(
                'Largest |joint angle| in rad accepted from joint_states (eq. 12 limit plus a '
                'margin for measurement); beyond it a message is rejected', 0.01, math.pi))
        self.declare_parameter('friction_forward', defaults.forward, _float_param(
            'Friction coefficient of a scale tip sliding forwards (towards the head)', 1e-4, 1e4))
        self.declare_parameter('friction_backward', defaults.backward, _float_param(
            'Friction coefficient of a scale tip sliding backwards', 1e-4, 1e4))
        self.declare_parameter('friction_lateral', defaults.lateral, _float_param(
            'Friction coefficient of a scale tip sliding sideways', 1e-4, 1e4))
        self.declare_parameter('friction_connector', defaults.connector, _float_param(
            'Isotropic friction coefficient of the tips of the plain links 2, 4, ...', 1e-4, 1e4))
        self.declare_parameter('world_step_rad', math.radians(2.0), _float_param(
            'Joint change in rad that triggers a world-motion step (and the step size a big '
            'jump is walked in)', math.radians(0.05), math.radians(20.0)))
        self.declare_parameter('max_steps_per_message', 100, ParameterDescriptor(
            description='Most world-motion steps for one joint_states message (a larger jump '
                        'is walked in fewer, larger steps)',
            integer_range=[IntegerRange(from_value=1, to_value=10000, step=1)]))
        self.declare_parameter('path_length', 2000, ParameterDescriptor(
            description='Points kept of the body path drawn in markers', read_only=True,
            integer_range=[IntegerRange(from_value=2, to_value=100000, step=1)]))
        self.declare_parameter('max_output_rate_hz', DEFAULT_PROCESS_RATE_HZ, _float_param(
            'Most body_poses/odom messages per second (0 = one per joint_states); every '
            'joint_states is still processed, the newest state is published', 0.0, 1e5))
        self.declare_parameter('max_markers_rate_hz', DEFAULT_MARKERS_RATE_HZ, _float_param(
            'Most markers messages per second (0 = one per joint_states)', 0.0, 1e5))
        self.declare_parameter('process_rate_hz', DEFAULT_PROCESS_RATE_HZ, _float_param(
            'Rate in Hz of the timer that processes the newest joint_states (messages in '
            'between are superseded, which the world motion does not notice); 0 = process '
            'every message in the subscription callback', 0.0, 1e4, read_only=True))
        self.declare_parameter('joint_states_input', 'poll', ParameterDescriptor(
            description='poll: the process timer takes the queued joint_states itself (no '
                        'executor dispatch per message; needs process_rate_hz > 0); callback: '
                        'an ordinary subscription callback keeps the newest', read_only=True))
        self.declare_parameter('executor', 'events', ParameterDescriptor(
            description="events: rclpy's C++ EventsExecutor (cheap per message); python: "
                        "rclpy's SingleThreadedExecutor", read_only=True))
        self.declare_parameter('odom_variance_per_m', DEFAULT_DRIFT.position_m2_per_m, _float_param(
            'Variance in m^2 added to odom x and y per m the body travels (a dead-reckoned '
            'model drifts)', 0.0, 100.0))
        self.declare_parameter('odom_yaw_variance_per_m', DEFAULT_DRIFT.yaw_rad2_per_m, _float_param(
            'Variance in rad^2 added to odom yaw per m the body travels', 0.0, 100.0))
        self.declare_parameter('odom_yaw_variance_per_rad', DEFAULT_DRIFT.yaw_rad2_per_rad, _float_param(
            'Variance in rad^2 added to odom yaw per rad the body turns', 0.0, 100.0))
        self.declare_parameter('odom_twist_relative_error', DEFAULT_DRIFT.twist_relative_error,
                               _float_param('Standard deviation of the odom twist as a fraction '
                                            'of it (plus a small floor)', 0.0, 10.0))
        self.declare_parameter('twist_window_s', DEFAULT_TWIST_WINDOW_S, _float_param(
            'The odom twist is the mean velocity of base_link over this window in s (0 = the '
            'difference to the previous odom)', 0.0, 5.0))
        self.declare_parameter('diagnostics_period_s', 1.0, _float_param(
            'Period of the /diagnostics report in s', 0.05, 60.0, read_only=True))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._joint_names = contract.joint_names(self._int('joint_count'))
        self._limit = self._float('joint_limit_rad')
        self._model = self._build_model(self._float('l'), self._friction_from_params({}))

        self._received = 0
        self._published = 0
        self._rejected = 0
        self._rejected_since_report = 0
        self._resets = 0
        self._solve_s = 0.0
        self._solves = 0
        self._last_error = ''
        self._chassis = chassis.ChassisTracker()
        self._twist = chassis.TwistEstimator(self._float('twist_window_s'))
        self._drift = chassis.DriftModel(self._drift_from_params({}))
        self._next_output_s = -math.inf
        self._next_markers_s = -math.inf
        self._output_period_s = self._period('max_output_rate_hz')
        self._markers_period_s = self._period('max_markers_rate_hz')
        self._pending = None
        self._pending_markers = None
        self._latest: bytes | None = None
        self._superseded = 0
        self._last_sequence: int | None = None
        self.executor_kind = self.get_parameter('executor').get_parameter_value().string_value
        if self.executor_kind not in EXECUTORS:
            raise KinematicsError(
                f'parameter executor = {self.executor_kind!r}; expected one of {EXECUTORS}')
        # Publishes what the rate limits held back once joint_states pause (it is reset on
        # every message, so it does not fire while they stream).
        self._flush_timer = self.create_timer(FLUSH_PERIOD_S, self._flush)
        self._flush_timer.cancel()

        self._poses_pub = self.create_publisher(PoseArray, contract.BODY_POSES,
                                                qos.for_topic(contract.BODY_POSES))
        self._odom_pub = self.create_publisher(Odometry, contract.ODOM, qos.for_topic(contract.ODOM))
        self._markers_pub = self.create_publisher(MarkerArray, contract.MARKERS,
                                                  qos.for_topic(contract.MARKERS))
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, qos.DIAGNOSTICS)
        process_rate_hz = self._float('process_rate_hz')
        self._coalesce = process_rate_hz > 0.0
        input_kind = self.get_parameter('joint_states_input').get_parameter_value().string_value
        if input_kind not in INPUTS:
            raise KinematicsError(
                f'parameter joint_states_input = {input_kind!r}; expected one of {INPUTS}')
        self._input_node: Node | None = None
        self._input = None
        if self._coalesce and input_kind == 'poll':
            # The subscription lives on a helper node that no executor spins, so no executor
            # takes and dispatches each message; the process timer takes the newest. Its
            # reader keeps one sample (QOS_STATES_NEWEST), so the middleware drops the older
            # ones as they arrive and a poll is one take; how many were dropped comes from
            # the publication sequence numbers. The helper takes the already remapped, fully
            # qualified topic name and no global arguments (a __node remap would otherwise
            # give both nodes the same name).
            self._input_node = Node(f'{self.get_name()}_joint_states_input', context=self.context,
                                    namespace=self.get_namespace(),
                                    use_global_arguments=False, enable_rosout=False,
                                    start_parameter_services=False)
            self._input = self._input_node.create_subscription(
                JointState, self.resolve_topic_name(contract.JOINT_STATES), _never_called,
                qos.STATES_NEWEST, raw=True)
            self.create_timer(1.0 / process_rate_hz, self._poll_newest)
        else:
            self.create_subscription(JointState, contract.JOINT_STATES,
                                     self._keep_newest if self._coalesce else self._on_raw,
                                     qos.for_topic(contract.JOINT_STATES), raw=True)
            if self._coalesce:
                self.create_timer(1.0 / process_rate_hz, self._process_newest)
        self.create_timer(self._float('diagnostics_period_s'), self._report)
        self.get_logger().info(
            f'kinematics: {len(self._joint_names)} joints, l = {self._model.geometry.l:.4f} m, '
            f'joint limit ±{math.degrees(self._limit):.1f}°, friction {self._model.friction}')

    # -- parameters -------------------------------------------------------------------------
    def _float(self, name: str) -> float:
        return self.get_parameter(name).get_parameter_value().double_value

    def _int(self, name: str) -> int:
        return self.get_parameter(name).get_parameter_value().integer_value

    def _period(self, name: str, value: float | None = None) -> float:
        rate = self._float(name) if value is None else value
        return 0.0 if rate <= 0.0 else 1.0 / rate

    def _friction_from_params(self, override: dict[str, float]) -> friction.Friction:
        value = {n: override.get(n, self._float(n)) for n in _FRICTION_PARAMS}
        return friction.Friction(forward=value['friction_forward'], backward=value['friction_backward'],
                                 lateral=value['friction_lateral'], connector=value['friction_connector'])

    def _drift_from_params(self, override: dict[str, float]) -> chassis.DriftRates:
        value = {n: float(override.get(n, self._float(n))) for n in _DRIFT_PARAMS}
        return chassis.DriftRates(position_m2_per_m=value['odom_variance_per_m'],
                                  yaw_rad2_per_m=value['odom_yaw_variance_per_m'],
                                  yaw_rad2_per_rad=value['odom_yaw_variance_per_rad'],
                                  twist_relative_error=value['odom_twist_relative_error'])

    def _build_model(self, l: float, fr: friction.Friction) -> friction.WorldModel:
        return friction.WorldModel(len(self._joint_names), body.CrossGeometry(l), fr,
                                   max_step_rad=self._float('world_step_rad'),
                                   max_steps_per_update=self._int('max_steps_per_message'),
                                   path_length=self._int('path_length'))

    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        changes: dict[str, object] = {}
        for p in params:
            if p.name in _NON_NEGATIVE_PARAMS:
                if not isinstance(p.value, float) or not math.isfinite(p.value) or p.value < 0.0:
                    return SetParametersResult(
                        successful=False, reason=f'{p.name} = {p.value!r}; expected a finite float >= 0')
            if p.name in _POSITIVE_PARAMS:
                if not isinstance(p.value, float) or not math.isfinite(p.value) or p.value <= 0.0:
                    return SetParametersResult(
                        successful=False, reason=f'{p.name} = {p.value!r}; expected a finite float > 0')
            changes[p.name] = p.value
        try:
            fr = self._friction_from_params({k: v for k, v in changes.items() if k in _FRICTION_PARAMS})
            drift = self._drift_from_params({k: v for k, v in changes.items() if k in _DRIFT_PARAMS})
        except KinematicsError as err:
            return SetParametersResult(successful=False, reason=str(err))
        if any(k in changes for k in _DRIFT_PARAMS):
            # The rates apply from now on; the variance accrued so far stays what it was.
            self._drift.rates = drift
        if 'twist_window_s' in changes:
            self._twist.window_s = float(changes['twist_window_s'])
        if 'max_output_rate_hz' in changes:
            self._output_period_s = self._period('', float(changes['max_output_rate_hz']))
        if 'max_markers_rate_hz' in changes:
            self._markers_period_s = self._period('', float(changes['max_markers_rate_hz']))
        if 'joint_limit_rad' in changes:
            self._limit = float(changes['joint_limit_rad'])
        if any(k in changes for k in _FRICTION_PARAMS):
            self._model.set_friction(fr)
        if 'world_step_rad' in changes:
            self._model.max_step_rad = float(changes['world_step_rad'])
        if 'max_steps_per_message' in changes:
            self._model.max_steps_per_update = int(changes['max_steps_per_message'])
        if 'l' in changes:
            # New geometry: keep link 1 where it is and restart the world motion from there.
            old = self._model.state
            self._model = friction.WorldModel(
                len(self._joint_names), body.CrossGeometry(float(changes['l'])), fr,
                max_step_rad=self._model.max_step_rad,
                max_steps_per_update=self._model.max_steps_per_update,
                path_length=self._model.path_length)
            if old is not None:
                self._model.reset(old.theta, old.poses[0])
            # The chassis moves with the new link lengths: no twist across that jump.
            self._twist.reset()
        return SetParametersResult(successful=True)

    # -- data -------------------------------------------------------------------------------
    def _keep_newest(self, data: bytes) -> None:
        self._received += 1
        if self._latest is not None:
            self._superseded += 1
        self._latest = data

    def _poll_newest(self) -> None:
        sub = self._input
        # What an executor does for a ready subscription (rclpy's wait_for_message too).
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            return
        data, info = taken
        self._received += 1
        sequence = info.get('publication_sequence_number')
        if isinstance(sequence, int):
            if self._last_sequence is not None and sequence > self._last_sequence:
                # Samples the one-deep reader overwrote since the last take (one publisher;
                # a restarted or second publisher restarts the count).
                skipped = sequence - self._last_sequence - 1
                self._received += skipped
                self._superseded += skipped
            self._last_sequence = sequence
        self._process_bytes(data)

    def destroy_node(self) -> None:
        """Destroy the helper node of the polled input too."""
        if self._input_node is not None:
            self._input_node.destroy_node()
            self._input_node = None
        super().destroy_node()

    def _process_newest(self) -> None:
        data, self._latest = self._latest, None
        if data is not None:
            self._process_bytes(data)

    def _on_raw(self, data: bytes) -> None:
        self._received += 1
        self._process_bytes(data)

    def _process_bytes(self, data: bytes) -> None:
        # Size first: deserializing would copy every name and element of a huge message into
        # Python objects before validate_joint_vector could refuse it.
        try:
            contract.check_message_size(len(data), 'joint_states', len(self._joint_names))
        except ContractError as err:
            self._reject(str(err))
            return
        self._process(deserialize_message(data, JointState))

    def _on_joint_state(self, msg: JointState) -> None:
        """Process one joint_states message now (used without coalescing, and by benchmarks)."""
        self._received += 1
        self._process(msg)

    def _process(self, msg: JointState) -> None:
        try:
            joints = messages.read_joint_state(msg, self._joint_names, limit_rad=self._limit)
        except ContractError as err:
            self._reject(str(err))
            return
        stamp = msg.header.stamp
        if not (stamp.sec or stamp.nanosec):
            stamp = self.get_clock().now().to_msg()
        model = self._model
        try:
            if model.state is None:
                self._resets += 1
            steps = 0 if model.state is None else model.state.steps
            started = time.perf_counter()
            poses = model.track(joints.positions)
            if model.state.steps != steps:
                self._solve_s += time.perf_counter() - started
                self._solves += 1
        except KinematicsError as err:
            self._reject(f'kinematics failed: {err}')
            return
        self._publish(stamp, poses)

    def _reject(self, reason: str) -> None:
        reason = contract.cap_reason(reason)
        self._rejected += 1
        self._rejected_since_report += 1
        self._last_error = reason
        self.get_logger().warn(f'ignoring joint_states: {reason}', throttle_duration_sec=1.0)

    def _publish(self, stamp, poses) -> None:
        # The rate limits run on the steady clock (a throttle, whatever the stamps say); the
        # newest state is always what goes out, and the last one of a stream is never lost.
        self._pending = self._pending_markers = (stamp, poses)
        self._emit_due(time.monotonic())
        if self._pending is not None or self._pending_markers is not None:
            self._flush_timer.reset()

    def _flush(self) -> None:
        self._emit_due(time.monotonic())
        if self._pending is None and self._pending_markers is None:
            self._flush_timer.cancel()

    def _emit_due(self, now_s: float) -> None:
        if self._pending is not None and now_s >= self._next_output_s:
            stamp, poses = self._pending
            self._pending = None
            self._next_output_s = _next_slot(self._next_output_s, now_s, self._output_period_s)
            self._emit(stamp, poses)
        if self._pending_markers is not None and now_s >= self._next_markers_s:
            stamp, poses = self._pending_markers
            self._pending_markers = None
            self._next_markers_s = _next_slot(self._next_markers_s, now_s, self._markers_period_s)
            state = self._model.state
            self._markers_pub.publish(ros_output.markers(
                stamp, contract.ODOM_FRAME, poses, self._model.geometry, state.gripping, state.path))

    def _emit(self, stamp, poses) -> None:
        frame = contract.ODOM_FRAME
        self._poses_pub.publish(ros_output.pose_array(stamp, frame, poses))
        now_s = stamp.sec + 1e-9 * stamp.nanosec
        # base_link: the virtual chassis, its twist the mean over twist_window_s in its own
        # frame (chassis.TwistEstimator); the covariances grow with the path it has travelled.
        pose = self._chassis.update(poses)
        velocity = self._twist.update(now_s, pose)
        self._drift.update(pose)
        self._odom_pub.publish(ros_output.odometry(
            stamp, frame, contract.BASE_FRAME, pose, velocity,
            self._drift.pose_covariance(), self._drift.twist_covariance(velocity)))
        self._published += 1

    def _report(self) -> None:
        if self._rejected_since_report:
            level = diagnostics.WARN
            text = f'rejected {self._rejected_since_report} joint_states: {self._last_error}'
        elif self._received == 0:
            level, text = diagnostics.WARN, 'no joint_states received yet'
        else:
            level, text = diagnostics.OK, 'tracking the body'
        self._rejected_since_report = 0
        state = self._model.state
        grips = ''
        if state is not None:
            grips = ' '.join(f'link_{i + 1}:{body.SIDE_NAMES[s]}'
                             for i, s in zip(*state.gripping.nonzero()))
        status = diagnostics.status(
            f'{self.get_fully_qualified_name()}: kinematics', level, text, hardware_id='snake_kinematics',
            values={'received': self._received, 'superseded': self._superseded,
                    'published': self._published,
                    'rejected': self._rejected, 'last_error': self._last_error,
                    'world_steps': 0 if state is None else state.steps,
                    'solves': self._solves,
                    'mean_solve_ms': 1e3 * self._solve_s / self._solves if self._solves else 0.0,
                    'gripping': grips, 'resets': self._resets,
                    'odom_distance_m': self._drift.distance_m,
                    'l_m': self._model.geometry.l, 'joint_count': len(self._joint_names)})
        self._diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))


def main(args: list[str] | None = None) -> None:
    """Run the kinematics node until Ctrl-C / SIGTERM."""
    spin.run(KinematicsNode, args, executor_kind=lambda node: node.executor_kind)


if __name__ == '__main__':
    main()
