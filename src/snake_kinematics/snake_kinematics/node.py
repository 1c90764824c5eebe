"""The kinematics node: joint_states in; body_poses, odom, markers, tf, robot_description and /diagnostics out.

odom reports base_link, the virtual chassis of chassis.py, in odom, with its body-frame twist
and covariances that grow with the distance travelled.

A thin adapter over body.py (shape) and world.py (world motion), of the ordinary shape: one
joint_states subscription of depth 1 (newest wins; through an intake, snake_msgs_py.intake, so
a flood from another node costs one take per ``process_rate_hz`` slot on either executor),
whose callback only keeps the newest message and processes it at once unless
``process_rate_hz`` holds it back: it validates it,
advances the world motion (world.WorldModel.track: a solve whenever the joints have moved
``world_step_rad``, a big jump walked in steps of that size) and publishes body_poses, odom
and markers, each rate-limited. What a limit held back goes out from a one-shot wake set
to the limit's next slot (wake.OneShot), so a node with nothing to do is not woken, and the
cost per second is bounded by the limits and the joint motion, not by the joint_states rate.

TF (robot_model.py has the tree): with each odom, odom → base_link (the same pose) and
base_link → link_1, and unless publish_link_tf is off the joints down the chain, all stamped
with the joint_states stamp, on the namespace's tf (contract.TF). tf2_msgs is not among the
ROS wheels: without it the node says so once and publishes no TF. robot_description (the
URDF of the current geometry, transient local) goes out at start and when l changes.
"""

from __future__ import annotations

import importlib
import math
import sys
import time
from types import SimpleNamespace
from typing import Any, Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from snake_msgs_py import contract, diagnostics, messages, parameters, qos
from snake_msgs_py.errors import ConfigurationError, ContractError
from snake_msgs_py.parameters import declare, descriptor
from snake_msgs_py.intake import Batch, Intake
from snake_msgs_py.runtime import spin
from snake_msgs_py.wake import OneShot, RateGate
from snake_kinematics import body, chassis, friction, robot_model, ros_output, world
from snake_kinematics.errors import KinematicsError
from snake_kinematics.settings import Settings, settings

# Measured joints may sit a little past eq. 12 (servo overshoot, calibration rounding):
# accept them up to this margin, reject anything further as a bad message.
DEFAULT_LIMIT_MARGIN_RAD = math.radians(5.0)
# The newest joint_states is processed at 100 Hz, the default body_poses rate: plenty for
# RViz and the planner, and a tenth of the work of processing every 1 kHz message.
DEFAULT_PROCESS_RATE_HZ = 100.0
# Markers are for a person watching RViz, for whom 10 Hz is enough; at the servo
# driver's 30 Hz joint_states they cost about three times as much (measured with scripts/benchmark.py).
DEFAULT_MARKERS_RATE_HZ = 10.0
# The path marker goes out when the path changed, and at least this often (s) for a
# subscriber that joins while the body stands still.
PATH_REFRESH_S = 1.0
# The executor parameter (snake_msgs_py.parameters.executor). events, rclpy's C++
# EventsExecutor, is the default because it dispatches each message for less: at 1 kHz
# joint_states the node took 29–35 % of a core on it against 40–42 % on the
# SingleThreadedExecutor (measured with scripts/benchmark.py).
DEFAULT_EXECUTOR = 'events'
EXECUTOR_DESCRIPTION = ("events: rclpy's C++ EventsExecutor (cheap per message); python: "
                        "rclpy's SingleThreadedExecutor")


def _tf_message_class() -> Any:
    """tf2_msgs/TFMessage, or None: part of every ROS 2 install, but not of the ROS wheels."""
    try:
        return importlib.import_module('tf2_msgs.msg').TFMessage
    except ImportError:
        return None


TFMessage = _tf_message_class()

# The parameters that make up settings.Settings.
_SETTINGS_PARAMS = ('l', 'joint_limit_rad', 'friction_forward', 'friction_backward',
                    'friction_lateral', 'friction_connector', 'odom_variance_per_m',
                    'odom_yaw_variance_per_m', 'odom_yaw_variance_per_rad',
                    'odom_twist_relative_error', 'world_step_rad', 'max_steps_per_message',
                    'twist_window_s', 'max_output_rate_hz', 'max_markers_rate_hz')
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


class KinematicsNode(Node):
    """Body shape and world motion from measured joint angles."""

    def __init__(self) -> None:
        super().__init__('kinematics')
        defaults = friction.Friction()
        declare(self, 'l', body.DEFAULT_HALF_LENGTH_M, descriptor(
            'Link half-length l in m: half the centre member and the transverse half-length '
            'of each cross (r = sqrt(2)*l)', float_range=(1e-3, 10.0)))
        declare(self, 'joint_count', contract.NUM_JOINTS, descriptor(
            'Number of joints (links = joints + 1); names joint_1..joint_N',
            int_range=(1, 64), read_only=True))
        declare(self, 'joint_limit_rad', contract.JOINT_LIMIT_RAD + DEFAULT_LIMIT_MARGIN_RAD,
                descriptor(
                    'Largest |joint angle| in rad accepted from joint_states (eq. 12 limit plus a '
                    'margin for measurement); beyond it a message is rejected',
                    float_range=(0.01, math.pi)))
        declare(self, 'friction_forward', defaults.forward, descriptor(
            'Friction coefficient of a scale tip sliding forwards (towards the head)',
            float_range=(1e-4, 1e4)))
        declare(self, 'friction_backward', defaults.backward, descriptor(
            'Friction coefficient of a scale tip sliding backwards', float_range=(1e-4, 1e4)))
        declare(self, 'friction_lateral', defaults.lateral, descriptor(
            'Friction coefficient of a scale tip sliding sideways', float_range=(1e-4, 1e4)))
        declare(self, 'friction_connector', defaults.connector, descriptor(
            'Isotropic friction coefficient of the tips of the plain links 2, 4, ...',
            float_range=(1e-4, 1e4)))
        declare(self, 'world_step_rad', math.radians(2.0), descriptor(
            'Joint change in rad that triggers a world-motion step (and the step size a big '
            'jump is walked in)', float_range=(math.radians(0.05), math.radians(20.0))))
        declare(self, 'max_steps_per_message', 100, descriptor(
            'Most world-motion steps for one joint_states message (a larger jump is walked in '
            'fewer, larger steps)', int_range=(1, 10000)))
        declare(self, 'path_length', 2000, descriptor(
            'Points kept of the body path drawn in markers', int_range=(2, 100000), read_only=True))
        declare(self, 'max_output_rate_hz', DEFAULT_PROCESS_RATE_HZ, descriptor(
            'Most body_poses/odom messages per second (0 = one per processed joint_states)',
            float_range=(0.0, 1e5)))
        declare(self, 'max_markers_rate_hz', DEFAULT_MARKERS_RATE_HZ, descriptor(
            'Most markers messages per second (0 = one per processed joint_states)',
            float_range=(0.0, 1e5)))
        declare(self, 'process_rate_hz', DEFAULT_PROCESS_RATE_HZ, descriptor(
            'Most joint_states processed per second, each when it arrives (one that comes '
            'sooner waits for the next slot, and a newer one supersedes it, which the world '
            'motion does not notice)', float_range=(1.0, 1e4), read_only=True))
        declare(self, 'odom_variance_per_m', DEFAULT_DRIFT.position_m2_per_m, descriptor(
            'Variance in m^2 added to odom x and y per m the body travels (a dead-reckoned '
            'model drifts)', float_range=(0.0, 100.0)))
        declare(self, 'odom_yaw_variance_per_m', DEFAULT_DRIFT.yaw_rad2_per_m, descriptor(
            'Variance in rad^2 added to odom yaw per m the body travels', float_range=(0.0, 100.0)))
        declare(self, 'odom_yaw_variance_per_rad', DEFAULT_DRIFT.yaw_rad2_per_rad, descriptor(
            'Variance in rad^2 added to odom yaw per rad the body turns', float_range=(0.0, 100.0)))
        declare(self, 'odom_twist_relative_error', DEFAULT_DRIFT.twist_relative_error, descriptor(
            'Standard deviation of the odom twist as a fraction of it (plus a small floor)',
            float_range=(0.0, 10.0)))
        declare(self, 'twist_window_s', DEFAULT_TWIST_WINDOW_S, descriptor(
            'The odom twist is the mean velocity of base_link over this window in s (0 = the '
            'difference to the previous odom)', float_range=(0.0, 5.0)))
        declare(self, 'diagnostics_period_s', 1.0, descriptor(
            'Period of the /diagnostics report in s', float_range=(0.05, 60.0), read_only=True))
        declare(self, 'odom_frame', contract.ODOM_FRAME, descriptor(
            'Frame id of the world-fixed odometry frame (REP 105): the parent of '
            'odom, body_poses, markers and the tf tree', read_only=True))
        declare(self, 'base_frame', contract.BASE_FRAME, descriptor(
            "Frame id of the body frame (the virtual chassis): odom's child frame",
            read_only=True))
        declare(self, 'publish_tf', True, descriptor(
            'Publish odom -> base_link -> link_1 on tf with each odom (needs tf2_msgs)',
            read_only=True))
        declare(self, 'publish_link_tf', True, descriptor(
            'Also publish the joints down the chain on tf (off when robot_state_publisher '
            'runs with the robot model and publishes them)', read_only=True))
        declare(self, 'publish_robot_description', True, descriptor(
            'Publish the URDF of the current geometry on robot_description (off when '
            'robot_state_publisher publishes it)', read_only=True))

        self.executor_kind = parameters.executor(self, DEFAULT_EXECUTOR,
                                                 description=EXECUTOR_DESCRIPTION)
        self._joint_names = contract.joint_names(self._value('joint_count'))
        self._odom_frame, self._base_frame = self._value('odom_frame'), self._value('base_frame')
        self._check_frames()
        try:
            self._settings = settings(self._batch(()))
        except KinematicsError as err:
            raise ConfigurationError(f'bad kinematics parameters: {err}') from err
        self._model = self._new_model(self._settings)

        self._received = 0
        self._published = 0
        self._rejected = 0
        self._rejected_since_report = 0
        self._resets = 0
        self._solve_s = 0.0
        self._solves = 0
        self._last_error = ''
        self._superseded = 0
        self._latest: SimpleNamespace | None = None   # a read joint_states (messages.read_serialised_joint_state)
        self._chassis = chassis.ChassisTracker()
        self._twist = chassis.TwistEstimator(self._settings.twist_window_s)
        self._drift = chassis.DriftModel(self._settings.drift)
        self._path = ros_output.PathPoints()
        self._process_gate = RateGate(1.0 / self._value('process_rate_hz'))
        self._output_gate = RateGate(self._settings.output_period_s)
        self._markers_gate = RateGate(self._settings.markers_period_s)
        self._path_sent_s = -math.inf
        self._pending: tuple[Time, Any] | None = None
        self._pending_markers: tuple[Time, Any] | None = None
        # The markers sent last, updated in place for the next (ros_output).
        self._markers_msg: MarkerArray | None = None

        self._poses_pub = self.create_publisher(PoseArray, contract.BODY_POSES,
                                                qos.for_topic(contract.BODY_POSES))
        self._odom_pub = self.create_publisher(Odometry, contract.ODOM, qos.for_topic(contract.ODOM))
        self._markers_pub = self.create_publisher(MarkerArray, contract.MARKERS,
                                                  qos.for_topic(contract.MARKERS))
        self._tf_pub = None
        self._link_tf = bool(self._value('publish_link_tf'))
        if self._value('publish_tf'):
            if TFMessage is None:
                self.get_logger().info('tf2_msgs is not installed (it is not among the ROS wheels): '
                                       'no tf published; odom and body_poses carry the pose')
            else:
                self._tf_pub = self.create_publisher(TFMessage, contract.TF, qos.TF)
        self._description_pub = None
        if self._value('publish_robot_description'):
            self._description_pub = self.create_publisher(String, contract.ROBOT_DESCRIPTION,
                                                          qos.ROBOT_DESCRIPTION)
            self._publish_description()
        self._intake = Intake(self)
        self._intake.subscribe(JointState, contract.JOINT_STATES, 1.0 / self._value('process_rate_hz'),
                               self._on_joint_states)
        self._wake = OneShot(self, self._service)
        self._updater = diagnostics.Updater(self, self._value('diagnostics_period_s'), 'snake_kinematics')
        self._updater.add('kinematics', self._diagnose)
        parameters.on_set(self, self._check_batch)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'kinematics: {len(self._joint_names)} joints, l = {self._settings.l_m:.4f} m, '
            f'joint limit ±{math.degrees(self._settings.limit_rad):.1f}°, friction {self._settings.friction}')

    # -- parameters -------------------------------------------------------------------------
    def _check_frames(self) -> None:
        """Frame ids must be valid, distinct, and not names of the body's own frames."""
        body_frames = (contract.link_frames(len(self._joint_names))
                       + robot_model.hinge_frames(len(self._joint_names)))
        for name in ('odom_frame', 'base_frame'):
            frame = self._value(name)
            if (not frame or len(frame) > contract.MAX_FRAME_ID_CHARS or frame.strip() != frame
                    or ' ' in frame or frame in body_frames):
                raise ConfigurationError(
                    f'parameter {name} = {contract.quote(frame)}; expected a frame id of 1 to '
                    f'{contract.MAX_FRAME_ID_CHARS} characters without spaces, not one of the '
                    f'body\'s frames link_*/hinge_*')
        if self._odom_frame == self._base_frame:
            raise ConfigurationError(f'odom_frame and base_frame are both '
                                     f'{contract.quote(self._odom_frame)}; expected two frames')

    def _publish_description(self) -> None:
        """robot_description: the URDF of the current geometry (transient local: late subscribers get it)."""
        if self._description_pub is not None:
            text = robot_model.urdf(self._model.geometry, len(self._joint_names))
            self._description_pub.publish(String(data=text))

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _new_model(self, s: Settings) -> world.WorldModel:
        return world.WorldModel(len(self._joint_names), body.CrossGeometry(s.l_m), s.friction,
                                max_step_rad=s.world_step_rad, max_steps_per_update=s.max_steps,
                                path_length=self._value('path_length'))

    def _batch(self, params: Sequence[Parameter]) -> dict[str, Any]:
        values = {name: self._value(name) for name in _SETTINGS_PARAMS}
        values.update({p.name: p.value for p in params})
        return values

    def _check_batch(self, params: Sequence[Parameter]) -> str:
        """On-set: the whole batch must make valid settings, else nothing of it applies (the reason)."""
        try:
            settings(self._batch(params))
        except (KinematicsError, TypeError, ValueError) as err:
            return str(err)
        return ''

    def _apply_parameters(self, params: Sequence[Parameter]) -> None:
        """Post-set: apply the accepted batch at once."""
        old, new = self._settings, settings(self._batch(params))
        self._settings = new
        # The drift rates apply from now on; the variance accrued so far stays what it was.
        self._drift.rates = new.drift
        self._twist.window_s = new.twist_window_s
        self._output_gate.period_s = new.output_period_s
        self._markers_gate.period_s = new.markers_period_s
        if new.l_m != old.l_m:
            # New geometry: keep link 1 where it is and restart the world motion from there.
            state = self._model.state
            self._model = self._new_model(new)
            if state is not None:
                self._model.reset(state.theta, state.poses[0])
            # The chassis moves with the new link lengths: no twist across that jump.
            self._twist.reset()
            self._publish_description()
            return
        if new.friction != old.friction:
            self._model.set_friction(new.friction)
        self._model.max_step_rad = new.world_step_rad
        self._model.max_steps_per_update = new.max_steps

    # -- data -------------------------------------------------------------------------------
    def destroy_node(self) -> None:
        """Stop the intake (its thread and node), then the node."""
        self._intake.close()
        super().destroy_node()

    def _on_joint_states(self, batch: Batch) -> None:
        """The intake's newest joint_states (serialised): sizes first, so a huge one is not read."""
        raw = batch[-1]
        self._received += 1
        try:
            msg = messages.read_serialised_joint_state(raw, 'joint_states', len(self._joint_names))
        except ContractError as err:
            self._reject(str(err))
            return
        self._keep_newest(msg)

    def _keep_newest(self, msg: SimpleNamespace) -> None:
        # Then the deserialised sizes (a message within the byte bound can still hold too
        # many short names or values).
        try:
            self._check_sizes(msg)
        except ContractError as err:
            self._reject(str(err))
            return
        if self._latest is not None:
            self._superseded += 1
        self._latest = msg
        gate_s = self._process_gate.next_s
        if (self._wake.due_s is not None and self._wake.due_s <= gate_s
                and time.monotonic() < gate_s):
            return   # held back: the wake already set for the limit's slot takes the newest
        self._service()

    def _service(self) -> None:
        """Process the newest joint_states and publish what is due, as the rate limits allow;
        then set the wake for the earliest slot of what they held back (none: wait for a message)."""
        now = time.monotonic()
        if self._latest is not None and self._process_gate.open(now):
            msg, self._latest = self._latest, None
            self._process(msg)
        self._emit_due(now)
        slots = [gate.next_s for gate, held in ((self._process_gate, self._latest),
                                                (self._output_gate, self._pending),
                                                (self._markers_gate, self._pending_markers))
                 if held is not None]
        if self._model.state is None and self._latest is None:
            slots = []   # markers wait for a state (never pending without one: no spinning)
        self._wake.set(min(slots) if slots else None)

    def _check_sizes(self, msg: SimpleNamespace) -> None:
        """Refuse a joint_states too big to be valid before validating any of it (work bounded by the joint count).

        The bounds of contract.max_joint_state_bytes: names of at most MAX_JOINT_NAME_CHARS,
        a frame_id of at most MAX_FRAME_ID_CHARS, no array longer than the joint count.
        """
        count = len(self._joint_names)
        sizes = (len(msg.name), len(msg.position), len(msg.velocity), len(msg.effort))
        frame = len(msg.header.frame_id)
        longest = max(map(len, msg.name), default=0) if sizes[0] <= count else 0
        if (max(sizes) > count or frame > contract.MAX_FRAME_ID_CHARS
                or longest > contract.MAX_JOINT_NAME_CHARS):
            raise ContractError(
                f'joint_states too big: {sizes[0]} names (longest {longest} characters), '
                f'{sizes[1]} positions, {sizes[2]} velocities, {sizes[3]} efforts, frame_id of '
                f'{frame} characters; expected at most {count} each, names ≤ '
                f'{contract.MAX_JOINT_NAME_CHARS}, frame_id ≤ {contract.MAX_FRAME_ID_CHARS}')

    def _process(self, msg: SimpleNamespace) -> None:
        """Validate one joint_states, advance the world motion and queue the outputs."""
        try:
            joints = messages.read_joint_state(msg, self._joint_names, limit_rad=self._settings.limit_rad)
        except ContractError as err:
            self._reject(str(err))
            return
        sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
        stamp = Time(sec=sec, nanosec=nanosec) if sec or nanosec else self.get_clock().now().to_msg()
        model = self._model
        try:
            steps = -1 if model.state is None else model.state.steps
            started = time.perf_counter()
            poses = model.track(joints.positions)
            if steps < 0:
                self._resets += 1
            elif model.state is not None and model.state.steps != steps:
                self._solve_s += time.perf_counter() - started
                self._solves += 1
        except KinematicsError as err:
            self._reject(f'kinematics failed: {err}')
            return
        # The newest state is always what goes out, and the last one of a stream is never lost.
        self._pending = self._pending_markers = (stamp, poses)

    def _reject(self, reason: str) -> None:
        reason = contract.cap_reason(reason)
        self._rejected += 1
        self._rejected_since_report += 1
        self._last_error = reason
        self.get_logger().warn(f'ignoring joint_states: {reason}', throttle_duration_sec=1.0)

    def _emit_due(self, now_s: float) -> None:
        """Publish what is pending and whose rate-limit slot has come (steady clock, whatever the stamps say)."""
        if self._pending is not None and self._output_gate.open(now_s):
            stamp, poses = self._pending
            self._pending = None
            self._emit(stamp, poses)
        state = self._model.state
        if self._pending_markers is not None and state is not None and self._markers_gate.open(now_s):
            stamp, poses = self._pending_markers
            self._pending_markers = None
            path = None
            if self._path.update(state.path) or now_s - self._path_sent_s >= PATH_REFRESH_S:
                path, self._path_sent_s = self._path.points, now_s
            self._markers_msg = ros_output.markers(stamp, self._odom_frame, poses, self._model.geometry,
                                                   state.gripping, path, self._markers_msg)
            self._markers_pub.publish(self._markers_msg)

    def _emit(self, stamp: Time, poses: Any) -> None:
        frame = self._odom_frame
        # body_poses, odom and tf go out as bytes (ros_output: most of a publish is converting
        # a message object).
        self._poses_pub.publish(ros_output.pose_array(stamp, frame, poses))
        now_s = stamp.sec + 1e-9 * stamp.nanosec
        # base_link: the virtual chassis, its twist the mean over twist_window_s in its own
        # frame (chassis.TwistEstimator); the covariances grow with the path it has travelled.
        pose = self._chassis.update(poses)
        velocity = self._twist.update(now_s, pose)
        self._drift.update(pose)
        self._odom_pub.publish(ros_output.odometry(
            stamp, frame, self._base_frame, pose, velocity,
            self._drift.pose_covariance(), self._drift.twist_covariance(velocity)))
        if self._tf_pub is not None:
            planar = [(frame, self._base_frame, *pose)] + robot_model.body_transforms(
                pose, poses, self._model.geometry.l, self._base_frame, self._link_tf)
            self._tf_pub.publish(ros_output.transforms(stamp, planar))
        self._published += 1

    def _diagnose(self, stat: diagnostics.StatusWrapper) -> None:
        if self._rejected_since_report:
            stat.summary(diagnostics.WARN,
                         f'rejected {self._rejected_since_report} joint_states: {self._last_error}')
        elif self._received == 0:
            stat.summary(diagnostics.WARN, 'no joint_states received yet')
        else:
            stat.summary(diagnostics.OK, 'tracking the body')
        self._rejected_since_report = 0
        state = self._model.state
        grips = ''
        if state is not None:
            grips = ' '.join(f'link_{i + 1}:{body.SIDE_NAMES[s]}'
                             for i, s in zip(*state.gripping.nonzero()))
        stat.update(self._intake.values())
        stat.update({'received': self._received, 'superseded': self._superseded,
                     'published': self._published,
                     'rejected': self._rejected, 'last_error': self._last_error,
                     'world_steps': 0 if state is None else state.steps,
                     'solves': self._solves,
                     'mean_solve_ms': 1e3 * self._solve_s / self._solves if self._solves else 0.0,
                     'gripping': grips, 'resets': self._resets,
                     'odom_distance_m': self._drift.distance_m,
                     'l_m': self._model.geometry.l, 'joint_count': len(self._joint_names)})


def main(args: list[str] | None = None) -> None:
    """Run the kinematics node until Ctrl-C / SIGTERM (exit 2 on bad configuration)."""
    sys.exit(spin.run(KinematicsNode, args))


if __name__ == '__main__':
    main()
