"""Bare rclpy baselines for bench/bench_nodes.py (no core, no parameters, no checks).

- ``responder``: answers each ``odom`` with a constant ``cmd_wrench`` stamped like it; with
  ``--outputs 3`` also with what the controller node publishes beside it each cycle, a
  ``controller/error`` (sensor_msgs/JointState) and a ``controller/estimates``
  (std_msgs/Float64MultiArray) of the controller's sizes for the four DOFs (the same messages
  at no cost of computing them: the floor of the controller's cycle).
- ``rtplant``: a bare realtime plant: every ``1 / --rate`` s it publishes ``odom`` stamped with
  the system clock and measures, like the plant node, the latency from that stamp to the
  receipt of the ``cmd_wrench`` stamped like it, dropped cycles (the command of the previous
  tick not back by the next tick) and overruns (whole periods a tick came late); after
  ``--warmup`` s it measures ``--seconds`` s and prints one JSON line of the figures.
- ``plant``: a bare lockstep plant: publishes ``odom`` for t_k, waits for the ``cmd_wrench``
  stamped t_k, publishes t_{k+1} (no physics); retransmits every 50 ms while waiting; after
  ``--steps`` steps prints one JSON line ``{"steps": N, "wall_s": ...}`` and exits.

The configuration (the same options on both sides):

- ``--executor events|single``: rclpy's EventsExecutor or the SingleThreadedExecutor, both
  driven by ``spin_once(timeout_sec=...)`` (the EventsExecutor's blocking ``spin()`` hangs);
- ``--qos reliable|best_effort`` and ``--depth N`` (keep last) on ``odom`` and ``cmd_wrench``;
- ``--callback raw|objects``: ``raw``: subscriptions with ``raw=True`` (the serialized CDR
  bytes, the stamp read with ``struct``) and publishing pre-serialized bytes (a template with
  the stamp spliced in); ``objects``: message objects (rclpy converts them both ways);
- ``--drive timer|loop`` (rtplant): a wall-clock ``create_timer`` or a loop that spins with
  the time left to the next deadline as timeout and publishes when it has passed.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import time
from typing import Any

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

STAMP = struct.Struct('<iI')        # header.stamp right after the 4-byte CDR encapsulation
NS_PER_S = 10 ** 9


def qos(args: argparse.Namespace) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.depth,
                      reliability=ReliabilityPolicy.RELIABLE if args.qos == 'reliable'
                      else ReliabilityPolicy.BEST_EFFORT)


def wrench() -> WrenchStamped:
    cmd = WrenchStamped()
    cmd.wrench.force.x = 1.0
    cmd.header.frame_id = 'base_link_fsd'   # the plant node checks the frame
    return cmd


def odometry() -> Odometry:
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'odom_ned', 'base_link_fsd'
    odom.pose.pose.orientation.w = 1.0      # the controller checks both
    return odom


class Responder(Node):
    def __init__(self, context: Context, args: argparse.Namespace) -> None:
        super().__init__('bare_responder', context=context)
        self._cmd = wrench()
        template = serialize_message(self._cmd)
        self._head, self._tail = template[:4], template[12:]
        self._pub = self.create_publisher(WrenchStamped, 'cmd_wrench', qos(args))
        self._extra: list[tuple[Any, Any]] = []
        if args.outputs == 3:
            error = JointState()
            error.name = ['surge', 'sway', 'heave', 'yaw']
            error.position = error.velocity = error.effort = [0.0] * 4
            estimates = Float64MultiArray()
            estimates.data = [0.0] * 16
            for kind, topic, msg in ((JointState, 'controller/error', error),
                                     (Float64MultiArray, 'controller/estimates', estimates)):
                self._extra.append((self.create_publisher(kind, topic, qos(args)),
                                    serialize_message(msg) if args.callback == 'raw' else msg))
        if args.callback == 'raw':
            self.create_subscription(Odometry, 'odom', self._on_odom_raw, qos(args), raw=True)
        else:
            self.create_subscription(Odometry, 'odom', self._on_odom, qos(args))

    def _on_odom(self, msg: Odometry) -> None:
        self._cmd.header.stamp = msg.header.stamp
        self._pub.publish(self._cmd)
        for pub, extra in self._extra:
            pub.publish(extra)

    def _on_odom_raw(self, data: bytes) -> None:
        self._pub.publish(self._head + data[4:12] + self._tail)
        for pub, extra in self._extra:
            pub.publish(extra)


class RealtimePlant(Node):
    def __init__(self, context: Context, args: argparse.Namespace) -> None:
        super().__init__('bare_rtplant', context=context)
        self.done = False
        self._raw = args.callback == 'raw'
        self._period_ns = int(round(NS_PER_S / args.rate))
        self._warmup_ns = int(args.warmup * NS_PER_S)
        self._window_ns = int(args.seconds * NS_PER_S)
        self._odom = odometry()
        self._odom_buf = bytearray(serialize_message(self._odom))
        self._pub = self.create_publisher(Odometry, 'odom', qos(args))
        if self._raw:
            self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_cmd_raw, qos(args),
                                     raw=True)
        else:
            self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_cmd, qos(args))
        self._latency = np.zeros(int(args.rate * (args.seconds + 1)) + 1000)
        self._n = 0
        self._wall0: int | None = None   # monotonic [ns] of the first tick
        self._ticks = 0                  # periods advanced (ticks + overruns)
        self._start: int | None = None   # monotonic [ns] of the measurement window
        self._sent_ns = self._answered_ns = -1
        self.dropped = self.overruns = self.steps = 0
        self.answers = 0
        if args.drive == 'timer':
            self.create_timer(self._period_ns / NS_PER_S, self._on_timer)

    def ready(self) -> bool:
        return self._pub.get_subscription_count() > 0 and self.count_publishers('cmd_wrench') > 0

    def _on_timer(self) -> None:
        self.tick(time.monotonic_ns())

    def tick(self, now: int) -> None:
        if self._wall0 is None:
            if not self.ready():
                return
            self._wall0 = now
        behind = (now - self._wall0) // self._period_ns + 1 - self._ticks
        steps = max(behind, 1)
        self._ticks += steps
        if self._start is None:
            if now - self._wall0 >= self._warmup_ns and self.answers > 0:
                self._start, self._t0 = now, time.monotonic()
                self._cpu0 = time.process_time()
        else:
            self.steps += steps
            self.overruns += steps - 1
            if self._sent_ns >= 0 and self._answered_ns != self._sent_ns:
                self.dropped += 1
            if now - self._start >= self._window_ns:
                self._t1, self._cpu1 = time.monotonic(), time.process_time()
                self.done = True
                return
        stamp = time.time_ns()
        if self._raw:
            STAMP.pack_into(self._odom_buf, 4, *divmod(stamp, NS_PER_S))
            self._pub.publish(bytes(self._odom_buf))
        else:
            self._odom.header.stamp.sec, self._odom.header.stamp.nanosec = divmod(stamp,
                                                                                  NS_PER_S)
            self._pub.publish(self._odom)
        self._sent_ns = stamp

    def _received(self, ns: int) -> None:
        if ns != self._sent_ns:
            return                       # a late answer to an earlier tick
        now = time.time_ns()
        self._answered_ns = ns
        self.answers += 1
        if self._start is not None and self._n < len(self._latency):
            self._latency[self._n] = (now - ns) * 1e-3
            self._n += 1

    def _on_cmd_raw(self, data: bytes) -> None:
        sec, nanosec = STAMP.unpack_from(data, 4)
        self._received(sec * NS_PER_S + nanosec)

    def _on_cmd(self, msg: WrenchStamped) -> None:
        self._received(msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec)

    def result(self) -> dict[str, Any]:
        lat = self._latency[:self._n]
        wall = self._t1 - self._t0
        return {'rate_hz': self.steps / wall, 'steps': self.steps, 'dropped': self.dropped,
                'overruns': self.overruns, 'answered': self._n,
                'latency_p50_us': float(np.percentile(lat, 50)),
                'latency_p99_us': float(np.percentile(lat, 99)),
                'latency_max_us': float(lat.max()),
                'cpu_plant_pct': 100.0 * (self._cpu1 - self._cpu0) / wall,
                'start_monotonic': self._t0, 'end_monotonic': self._t1}


class BarePlant(Node):
    def __init__(self, context: Context, args: argparse.Namespace) -> None:
        super().__init__('bare_plant', context=context)
        self.done = False
        self._steps, self._k = args.steps, 0
        self._period_ns = int(round(args.period * NS_PER_S))
        self._odom = odometry()
        self._raw = args.callback == 'raw'
        self._odom_buf = bytearray(serialize_message(self._odom))
        self._pub = self.create_publisher(Odometry, 'odom', qos(args))
        if self._raw:
            self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_cmd_raw, qos(args),
                                     raw=True)
        else:
            self.create_subscription(WrenchStamped, 'cmd_wrench', self._on_cmd, qos(args))
        self.create_timer(0.05, self._retry)
        self._t0: float | None = None
        self._publish()

    def _publish(self) -> None:
        ns = self._k * self._period_ns
        if self._raw:
            STAMP.pack_into(self._odom_buf, 4, *divmod(ns, NS_PER_S))
            self._out: bytes | Odometry = bytes(self._odom_buf)
        else:
            self._odom.header.stamp.sec, self._odom.header.stamp.nanosec = divmod(ns, NS_PER_S)
            self._out = self._odom
        self._pub.publish(self._out)
        self._sent = time.monotonic()

    def _retry(self) -> None:
        if not self.done and time.monotonic() - self._sent > 0.05:
            self._pub.publish(self._out)

    def _on_cmd_raw(self, data: bytes) -> None:
        sec, nanosec = STAMP.unpack_from(data, 4)
        self._step(sec * NS_PER_S + nanosec)

    def _on_cmd(self, msg: WrenchStamped) -> None:
        self._step(msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec)

    def _step(self, ns: int) -> None:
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


def make_executor(kind: str, context: Context) -> Executor:
    return (EventsExecutor(context=context) if kind == 'events'
            else SingleThreadedExecutor(context=context))


def spin(node: Node, executor: Executor, context: Context, args: argparse.Namespace) -> None:
    if isinstance(node, RealtimePlant) and args.drive == 'loop':
        period = node._period_ns
        deadline = time.monotonic_ns() + period
        while rclpy.ok(context=context) and not node.done:
            now = time.monotonic_ns()
            if now >= deadline:
                node.tick(now)
                deadline += period * ((now - deadline) // period + 1)
            else:
                executor.spin_once(timeout_sec=(deadline - now) / NS_PER_S)
        return
    while rclpy.ok(context=context) and not getattr(node, 'done', False):
        executor.spin_once(timeout_sec=0.1)


def arguments(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser()
    parser.add_argument('role', choices=('responder', 'plant', 'rtplant'))
    parser.add_argument('--outputs', type=int, choices=(1, 3), default=1)
    parser.add_argument('--steps', type=int, default=10000)
    parser.add_argument('--period', type=float, default=0.01)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--warmup', type=float, default=2.0)
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    parser.add_argument('--qos', choices=('reliable', 'best_effort'), default='reliable')
    parser.add_argument('--depth', type=int, default=10)
    parser.add_argument('--callback', choices=('raw', 'objects'), default='objects')
    parser.add_argument('--drive', choices=('timer', 'loop'), default='timer')
    return parser.parse_known_args(argv)


def main() -> int:
    args, ros_args = arguments()
    context = Context()
    rclpy.init(args=[sys.argv[0]] + ros_args, context=context)
    node: Node | None = None
    try:
        if args.role == 'responder':
            node = Responder(context, args)
        elif args.role == 'rtplant':
            node = RealtimePlant(context, args)
        else:
            node = BarePlant(context, args)
        executor = make_executor(args.executor, context)
        executor.add_node(node)
        spin(node, executor, context, args)
        if isinstance(node, RealtimePlant) and node.done:
            print(json.dumps(node.result()), flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    os.environ.setdefault('PYTHONUNBUFFERED', '1')
    sys.exit(main())
