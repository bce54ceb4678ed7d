"""Bare rclpy baselines for bench/bench_nodes.py (no core, no parameters, no checks).

- ``responder``: answers each ``odom`` with a constant ``cmd_wrench`` stamped like it.
- ``plant``: a bare lockstep plant: publishes ``odom`` for t_k, waits for the ``cmd_wrench``
  stamped t_k, publishes t_{k+1} (no physics); retransmits every 50 ms while waiting; after
  ``--steps`` steps prints one JSON line ``{"steps": N, "wall_s": ...}`` and exits.

Both use the EventsExecutor driven by spin_once, like the real nodes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node


class Responder(Node):
    def __init__(self, context: Context) -> None:
        super().__init__('bare_responder', context=context)
        self._cmd = WrenchStamped()
        self._cmd.wrench.force.x = 1.0
        self._cmd.header.frame_id = 'base_link_fsd'   # the plant checks the frame
        self._pub = self.create_publisher(WrenchStamped, 'cmd_wrench', 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)

    def _on_odom(self, msg: Odometry) -> None:
        self._cmd.header.stamp = msg.header.stamp
        self._pub.publish(self._cmd)


class BarePlant(Node):
    def __init__(self, context: Context, steps: int, period_ns: int) -> None:
        super().__init__('bare_plant', context=context)
        self.done = False
        self._steps, self._period_ns, self._k = steps, period_ns, 0
        self._odom = Odometry()
        self._odom.header.frame_id, self._odom.child_frame_id = 'odom_ned', 'base_link_fsd'
        self._odom.pose.pose.orientation.w = 1.0       # the controller checks both
        self._pub = self.create_publisher(Odometry, 'odom', 10)
        self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_cmd, 10)
        self.create_timer(0.05, self._retry)
        self._t0: float | None = None
        self._publish()

    def _publish(self) -> None:
        ns = self._k * self._period_ns
        self._odom.header.stamp.sec, self._odom.header.stamp.nanosec = divmod(ns, 10 ** 9)
        self._pub.publish(self._odom)
        self._sent = time.monotonic()

    def _retry(self) -> None:
        if not self.done and time.monotonic() - self._sent > 0.05:
            self._pub.publish(self._odom)

    def _on_cmd(self, msg: WrenchStamped) -> None:
        ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        if self.done or ns != self._k * self._period_ns:
            return
        if self._t0 is None:
            self._t0 = time.monotonic()
        self._k += 1
        if self._k >= self._steps:
            self.done = True
            end = time.monotonic()
            print(json.dumps({'steps': self._k - 1, 'wall_s': end - self._t0,
                              'end_monotonic': end}), flush=True)
            return
        self._publish()


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('role', choices=('responder', 'plant'))
    parser.add_argument('--steps', type=int, default=10000)
    parser.add_argument('--period', type=float, default=0.01)
    args, ros_args = parser.parse_known_args()
    context = Context()
    rclpy.init(args=[sys.argv[0]] + ros_args, context=context)
    node: Node | None = None
    try:
        node = (Responder(context) if args.role == 'responder'
                else BarePlant(context, args.steps, int(round(args.period * 1e9))))
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        while rclpy.ok(context=context) and not getattr(node, 'done', False):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
