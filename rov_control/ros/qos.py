"""The nodes' QoS, in one place: the constant profiles of the control loop and the recorded ones.

Constant profiles, shared by the controller, reference and plant nodes:

- :data:`REFERENCE_QOS`: the ``reference`` trajectory, reliable and transient local (latched),
  depth 1: a controller started after the reference node still gets the last trajectory.
- :data:`LOOP_DEPTH`: history of the ``odom`` / ``cmd_wrench`` loop between plant and
  controller (reliable, keep last; the default profile with this depth).
- :data:`CONTROLLER_OUTPUT_DEPTH`: history of the controller's publishers (reliable, keep
  last). A reliable reader that falls this many messages behind loses the oldest. In lockstep
  the loop runs as fast as the CPU allows, so a recorder starved of CPU for a moment lags;
  10000 messages is ~3 s of a 1000 steps/s loop (a history of 10 lost messages in
  ``rov study`` on a loaded machine).

Recorded topics: :func:`qos_profile` is the rclpy side of
:class:`rov_control.ros.recording.QosChoice`, the QoS the recorder chooses for a topic (from
what its publishers offer, :func:`offered`) and the one the replay offers (from what the bag
stores). The choice itself is made without ROS (:func:`rov_control.ros.recording.subscription_qos`,
:func:`rov_control.ros.recording.qos_from_profile_yaml`).
"""

from __future__ import annotations

from typing import Iterable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from rov_control.ros.recording import QosChoice

REFERENCE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
LOOP_DEPTH = 10
CONTROLLER_OUTPUT_DEPTH = 10000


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
