"""What gait_planner's services and cmd_vel do to the planner and cmd_vel control (no rclpy).

The node turns each request into one of these calls, publishes the targets they return and
logs their messages. With cmd_vel control gait/start hands control back to cmd_vel, and
gait/stop and gait/step make it ignore cmd_vel until the next gait/start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

from snake_msgs_py import contract

from snake_gait.drive import MAX_FRAME_ID_CHARS, Drive
from snake_gait.errors import DriveError, SnakeGaitError
from snake_gait.planner import GaitPlanner, Target
from snake_gait.tables import GaitTable

if TYPE_CHECKING:
    from snake_gait.steering import SteeringMap

_IGNORED = '; cmd_vel ignored until gait/start'


def start(planner: GaitPlanner, drive: Drive | None, now_s: float) -> tuple[bool, str]:
    """gait/start: (success, reply message)."""
    if drive is not None:
        # cmd_vel drives: gait/start hands control back to it (the next command resumes).
        ok, message = drive.service_start()
    else:
        ok, message = planner.start(now_s)
    return ok, f'gait/start: {message}'


def stop(planner: GaitPlanner, drive: Drive | None,
         now_s: float) -> tuple[bool, str, Target | None]:
    """gait/stop: (success, reply message, the hold target to publish if a move was under way)."""
    ok, message, hold = planner.stop(now_s)
    if drive is not None:
        drive.service_stop()
        message += _IGNORED
    return ok, f'gait/stop: {message}', hold


def step(planner: GaitPlanner, drive: Drive | None, now_s: float) -> tuple[bool, str]:
    """gait/step: (success, reply message)."""
    ok, message = planner.step(now_s)
    if ok and drive is not None:
        drive.service_stop()
        message += _IGNORED
    return ok, f'gait/step: {message}'


@dataclass(frozen=True)
class CmdVelResult:
    """What one cmd_vel did: targets to publish, or why it was refused or not applied."""

    targets: list[Target] = field(default_factory=list)
    rejected: str = ''   # a bad command (counted by cmd_vel control)
    error: str = ''      # a valid twist the planner could not take (capped)


def cmd_vel(drive: Drive, now_s: float, linear_xyz: Sequence[float],
            angular_xyz: Sequence[float], frame_id: str | None) -> CmdVelResult:
    """Apply one cmd_vel (m/s, rad/s; frame_id of a TwistStamped, None for a Twist)."""
    if frame_id is not None and len(frame_id) > MAX_FRAME_ID_CHARS:
        # Bounded before anything else: the frame is not used, its size is checked.
        reason = (f'cmd_vel header.frame_id of {len(frame_id)} characters, starting'
                  f' {contract.quote(frame_id[:20])}; expected at most {MAX_FRAME_ID_CHARS}')
        drive.reject(reason)
        return CmdVelResult(rejected=reason)
    try:
        return CmdVelResult(targets=drive.command(now_s, linear_xyz, angular_xyz))
    except DriveError as err:
        return CmdVelResult(rejected=str(err))
    except SnakeGaitError as err:
        # A valid twist the planner could not take (a steering or planner limit).
        return CmdVelResult(error=contract.cap_reason(f'cmd_vel not applied: {err}'))


def publishers_warning(topic: str, expected_type: str, publisher_types: Sequence[str]) -> str:
    """Why the cmd_vel topic's publishers look wrong ('' if they do not): more than one
    publisher (their commands interleave), or one of another type (DDS never matches it, so
    its commands never arrive; ``ros2 topic info -v`` shows it)."""
    types = sorted(set(publisher_types))
    clash = [t for t in types if t != expected_type]
    if clash:
        return contract.cap_reason(
            f'{topic}: {len(publisher_types)} publisher(s) of types {", ".join(types)}; this node'
            f' takes {expected_type} only, the others never arrive (type clash)')
    if len(publisher_types) > 1:
        return (f'{topic}: {len(publisher_types)} publishers of {expected_type}; their commands'
                ' interleave (one teleop or controller at a time)')
    return ''


def steering_map(gait: GaitTable) -> 'SteeringMap':
    """The shipped steering map of a gait; SnakeGaitError if it has none (cmd_vel needs one)."""
    from snake_gait.steering import steering_map_for
    steering = steering_map_for(gait)
    if steering is None:
        raise SnakeGaitError(
            f'gait {gait.name!r} has no steering map; control cmd_vel needs a gait that'
            ' has one (khan, serpenoid)')
    return steering
