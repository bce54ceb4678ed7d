"""A watcher node in the calling process: what the graph has discovered, and status topics.

Used by ``rov run`` and ``rov study`` to start the plant (which drives a lockstep run) only once
the controller and the recorder are listening, with a bounded wait whose error names what did
not appear. It runs on a private ``rclpy.context.Context`` on the graph's domain and imports
rclpy only when it is created.

The wait follows progress instead of a fixed clock: a node that is still importing or
compiling its numba kernels (a cold cache takes a minute or more on a small machine) is busy,
and the wait goes on while it is (``busy``, e.g. :class:`rov_control.ros.bringup.CpuWatch`);
it ends with the names of what is missing once nothing has been busy for ``timeout`` s, or at
``limit`` s in all.
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Mapping, Sequence

WAIT_LIMIT = 900.0      # [s] the longest any start-up wait lasts, busy or not


class DiscoveryTimeout(RuntimeError):
    """What the graph still lacked when the wait for it ended."""


class GraphWatch:
    """A node in this process on the graph's domain: graph queries and the status topics.

    ``plant``: the latest ``<ns>/plant/status`` key/values; ``recorded``: the latest per-topic
    counts of ``<ns>/recorder`` on ``/diagnostics``; ``plants``: the status of the plants of the
    namespaces passed to :meth:`watch_plants`. All are for progress display only: nothing that
    decides a run's outcome waits on them.
    """

    def __init__(self, namespace: str, domain_id: int | None = None) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from diagnostic_msgs.msg import DiagnosticArray

        self.ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(f'rov_graph_watch_{os.getpid()}', namespace=self.ns or '/',
                         context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.plant: dict[str, str] = {}
        self.plants: dict[str, dict[str, str]] = {}
        self.recorded: dict[str, int] = {}
        self.reports = 0                 # recorder status messages received
        self.node.create_subscription(DiagnosticArray, f'{self.ns}/plant/status',
                                      self._on_plant, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def name(self, topic: str) -> str:
        """``topic`` resolved in the watched namespace (absolute names stay)."""
        return topic if topic.startswith('/') else f'{self.ns}/{topic}'

    def _on_plant(self, msg: Any) -> None:
        if msg.status:
            self.plant = {kv.key: kv.value for kv in msg.status[0].values}

    def watch_plants(self, namespaces: Sequence[str]) -> None:
        """Also keep the latest ``<ns>/plant/status`` of each of ``namespaces`` in
        ``plants[ns]`` (a fleet on one domain)."""
        from diagnostic_msgs.msg import DiagnosticArray

        for ns in namespaces:
            def store(msg: Any, ns: str = ns) -> None:
                if msg.status:
                    self.plants[ns] = {kv.key: kv.value for kv in msg.status[0].values}
            self.node.create_subscription(DiagnosticArray, f'/{ns.strip("/")}/plant/status',
                                          store, 10)

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name == f'{self.ns}/recorder':
                counts = {}
                for kv in status.values:
                    try:
                        counts[kv.key] = int(kv.value)
                    except ValueError:
                        pass
                self.recorded = counts
                self.reports += 1

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def missing(self, publishers: Mapping[str, int], subscribers: Mapping[str, int]
                ) -> list[str]:
        """What is not yet in the graph: ``'N subscriber(s) of /ns/odom (have k)'`` ..."""
        out = []
        for kind, wanted, count in (('publisher', publishers, self.node.count_publishers),
                                    ('subscriber', subscribers, self.node.count_subscribers)):
            for topic, n in wanted.items():
                have = count(self.name(topic))
                if have < n:
                    out.append(f'{n} {kind}(s) of {self.name(topic)} (have {have})')
        return out

    def wait_for(self, publishers: Mapping[str, int], subscribers: Mapping[str, int],
                 timeout: float, alive: Any = None, busy: Callable[[], str] | None = None,
                 limit: float = WAIT_LIMIT) -> None:
        """Spin until :meth:`missing` is empty; DiscoveryTimeout naming it once ``timeout`` [s]
        have passed since ``busy()`` last named a process that works (its name, '' for none),
        or after ``limit`` [s] in all. ``alive()`` (optional) is called meanwhile and may
        raise to abort the wait."""
        start = last = time.monotonic()
        while True:
            lacking = self.missing(publishers, subscribers)
            if not lacking:
                return
            now = time.monotonic()
            working = busy() if busy is not None else ''
            if working:
                last = now
            if now - last > timeout or now - start > limit:
                why = (f'not discovered within {now - start:.0f} s' if now - start > limit
                       else f'not discovered, and no process busy for {timeout:g} s')
                raise DiscoveryTimeout(f'{why}: ' + '; '.join(lacking))
            if alive is not None:
                alive()
            self.spin(0.05)

    def close(self) -> None:
        import rclpy
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)


__all__ = ['DiscoveryTimeout', 'GraphWatch']
