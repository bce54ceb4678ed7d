"""The rclpy side of :class:`rov_control.ros.recording.QosChoice`: the QoS the recorder chooses
for a topic (from what its publishers offer) and the one the replay offers (from what the bag
stores), as a :class:`rclpy.qos.QoSProfile`.

The choice itself is made without ROS (:func:`rov_control.ros.recording.subscription_qos`,
:func:`rov_control.ros.recording.qos_from_profile_yaml`); the constant profiles of the
controller and reference topics are elsewhere.
"""

from __future__ import annotations

from typing import Iterable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from rov_control.ros.recording import QosChoice


def qos_profile(choice: QosChoice) -> QoSProfile:
    """Keep-last ``choice.depth`` (at least 1), reliable or best-effort, transient-local or
    volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(choice.depth, 1),
        reliability=ReliabilityPolicy.RELIABLE if choice.reliable
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if choice.transient_local
        else DurabilityPolicy.VOLATILE)


def offered(publishers: Iterable[TopicEndpointInfo]) -> list[tuple[bool, bool]]:
    """(reliable, transient_local) of each publisher, what
    :func:`rov_control.ros.recording.subscription_qos` matches."""
    return [(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
             p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL)
            for p in publishers]
