"""The contract's QoS specs as rclpy QoSProfile objects."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from snake_msgs_py import contract


def profile(spec: contract.QosSpec) -> QoSProfile:
    """Build the rclpy QoSProfile for a contract QosSpec."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                    else DurabilityPolicy.VOLATILE),
    )


COMMANDS = profile(contract.QOS_COMMANDS)
STATES = profile(contract.QOS_STATES)
OUTPUTS = profile(contract.QOS_OUTPUTS)
CMD_VEL = profile(contract.QOS_CMD_VEL)
DIAGNOSTICS = profile(contract.QOS_DIAGNOSTICS)
LATCHED = profile(contract.QOS_LATCHED)
TF = profile(contract.QOS_TF)
TF_STATIC = profile(contract.QOS_TF_STATIC)
ROBOT_DESCRIPTION = profile(contract.QOS_ROBOT_DESCRIPTION)


def for_topic(topic: str) -> QoSProfile:
    """The contract's QoSProfile for one of its topics (or of the ROS conventions it follows)."""
    spec = contract.TOPIC_QOS.get(topic) or contract.CONVENTION_TOPIC_QOS[topic]
    return profile(spec)
