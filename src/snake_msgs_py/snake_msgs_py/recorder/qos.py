"""What the recorder subscribes with and stores: QoS in rosbag2's terms.

rosbag2's rule for a topic discovered at run time: reliable or transient-local only when
every publisher offers it, so the subscription matches them all.
"""

from __future__ import annotations

from typing import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from snake_msgs_py import qos
from snake_msgs_py.bag import metadata as meta


def offered_profile(profile: QoSProfile) -> meta.QosProfile:
    """An rclpy QoSProfile (as discovery reports a publisher's) in rosbag2's terms."""
    return meta.QosProfile(
        history=meta.policy_name('history', profile.history),
        depth=int(profile.depth),
        reliability=meta.policy_name('reliability', profile.reliability),
        durability=meta.policy_name('durability', profile.durability),
        deadline=meta.duration_from_ns(profile.deadline.nanoseconds),
        lifespan=meta.duration_from_ns(profile.lifespan.nanoseconds),
        liveliness=meta.policy_name('liveliness', profile.liveliness),
        liveliness_lease_duration=meta.duration_from_ns(
            profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def request_profile(offered: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """Subscription QoS matching every publisher: reliable/transient-local only if all offer it."""
    reliable = bool(offered) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def contract_profile(topic: str, depth: int) -> QoSProfile:
    """The contract's QoS for one of its topics, with the recorder's queue depth."""
    base = qos.for_topic(topic)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=base.reliability, durability=base.durability)
