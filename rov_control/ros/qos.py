"""QoS profiles shared by the controller, reference and plant nodes (one copy).

- :data:`REFERENCE_QOS`: the ``reference`` trajectory, reliable and transient local (latched),
  depth 1: a controller started after the reference node still gets the last trajectory.
- :data:`LOOP_DEPTH`: history of the ``odom`` / ``cmd_wrench`` loop between plant and
  controller (reliable, keep last; the default profile with this depth).
- :data:`CONTROLLER_OUTPUT_DEPTH`: history of the controller's publishers (reliable, keep
  last). A reliable reader that falls this many messages behind loses the oldest. In lockstep
  the loop runs as fast as the CPU allows, so a recorder starved of CPU for a moment lags;
  10000 messages is ~3 s of a 1000 steps/s loop (a history of 10 lost messages in
  ``rov study`` on a loaded machine).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

REFERENCE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
LOOP_DEPTH = 10
CONTROLLER_OUTPUT_DEPTH = 10000
