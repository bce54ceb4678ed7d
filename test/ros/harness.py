"""Reusable harness for node tests over real DDS: processes, a probe node, bounded waits.

- :class:`Session`: one per pytest session; owns a ``ROS_DOMAIN_ID`` of its own, the child
  environment (LOCALHOST discovery, the shipped Fast DDS profile, logs in a temp dir) and the
  /dev/shm bookkeeping (files created by the session are removed at the end).
- :meth:`Session.graph` gives a :class:`rov_control.ros.bringup.NodeGraph` whose children are
  stopped (SIGINT -> SIGTERM -> SIGKILL, by PID) when the ``with`` block ends.
- :class:`Probe`: a node in the test process on a private ``rclpy.context.Context``: subscribe
  and collect, wait for a condition with a timeout (spinning, never sleeping), call services,
  set parameters. Always use it as a context manager so the context is shut down.
"""

from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import random
import socket
import sys
import time
from typing import Any, Callable, Iterator, Sequence, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rov_control.ros import bringup

REPO = Path(__file__).resolve().parents[2]
T = TypeVar('T')
# what a reader of a realtime loop needs: rov run --mode realtime publishes best effort
# (rov_control.ros.qos), which a reliable reader does not match
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)


@contextmanager
def running_session(tmp: Path) -> Iterator[Session]:
    """A Session applied to this process, cleaned up (its /dev/shm files) at the end."""
    session = Session(tmp)
    session.apply_to_this_process()
    try:
        yield session
    finally:
        session.cleanup()


def pick_domain_id() -> int:
    """A domain id for this session: ``ROV_TEST_DOMAIN_ID`` if set (a range of one's own on a
    shared machine), else 100 + pid % 100 (away from the default 0)."""
    chosen = os.environ.get('ROV_TEST_DOMAIN_ID', '')
    return int(chosen) if chosen else 100 + os.getpid() % 100


class Session:
    """Per-session ROS environment for child nodes and the probe."""

    def __init__(self, tmp: Path, domain_id: int | None = None) -> None:
        self.tmp = Path(tmp)
        self.domain_id = pick_domain_id() if domain_id is None else domain_id
        self.env = bringup.ros_environment(domain_id=self.domain_id, log_dir=self.tmp / 'ros')
        self.shm_before = bringup.shm_files()
        self._count = 0

    def apply_to_this_process(self) -> None:
        """The probe (in this process) must use the same domain and discovery settings."""
        for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR', 'ROS_HOME',
                    'FASTRTPS_DEFAULT_PROFILES_FILE', 'RMW_IMPLEMENTATION'):
            if key in self.env:
                os.environ[key] = self.env[key]

    @contextmanager
    def graph(self, label: str = 'graph') -> Iterator[bringup.NodeGraph]:
        self._count += 1
        graph = bringup.NodeGraph(env=self.env, log_dir=self.tmp / f'{self._count:02d}-{label}',
                                  cwd=REPO)
        try:
            yield graph
        finally:
            graph.shutdown(timeout=5.0, kill_timeout=2.0)

    def cleanup(self) -> list[str]:
        return bringup.cleanup_shm(self.shm_before)


def node(graph: bringup.NodeGraph, module: str, *, name: str, namespace: str | None = None,
         params_files: Sequence[str | Path] = (), parameters: dict[str, Any] | None = None
         ) -> bringup.Child:
    """Start ``python -m module`` as node ``name`` (in ``namespace``) in ``graph``."""
    argv = bringup.node_argv(module, name=name, namespace=namespace, params_files=params_files,
                             parameters=parameters or {}, python=sys.executable)
    label = f'{namespace.strip("/")}-{name}' if namespace else name
    return graph.start(label, argv)


def run_lockstep(session: Session, probe: Probe, ns: str, params: dict[str, dict[str, Any]],
                 n: int, timeout: float, *, then: Callable[[], bool] | None = None
                 ) -> tuple[list[Any], list[Any]]:
    """Run plant, controller and reference of ``params`` (scenario_node_parameters, lockstep)
    in ``ns`` until the plant ends after ``n`` steps with no miss; (errors, estimates).
    ``then``: a condition waited for (10 s) after the plant ended, the graph still up."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    errors = probe.collect(JointState, f'/{ns}/controller/error', 5000)
    estimates = probe.collect(Float64MultiArray, f'/{ns}/controller/estimates', 5000)
    with session.graph(ns) as graph:
        plant = node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                     parameters=params['plant'])
        node(graph, 'rov_control.ros.controller_node', name='controller', namespace=ns,
             parameters=params['controller'])
        # The controller waits for the reference and the plant for the controller: start the
        # reference only once this probe sees the controller's publishers, so no step is missed.
        working = bringup.CpuWatch(lambda: graph.children)      # a cold cache compiles
        probe.wait_for_publishers(f'/{ns}/controller/error', busy=working)
        probe.wait_for_publishers(f'/{ns}/controller/estimates', busy=working)
        node(graph, 'rov_control.ros.reference_node', name='reference', namespace=ns,
             parameters=params['reference'])
        probe.wait_for(lambda: len(errors) >= n and len(estimates) >= n or
                       plant.returncode() not in (None, 0), timeout, f'{n} control cycles')
        assert probe.wait_exit(plant, 10.0) == 0, plant.output()
        assert 'misses=0' in plant.output()
        if then is not None:
            probe.wait_for(then, 10.0, 'the condition after the run')
    return errors, estimates


class Probe:
    """A test-process node on a private context; ``with Probe('probe') as probe: ...``."""

    def __init__(self, name: str = 'probe', namespace: str = '') -> None:
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.
                   SignalHandlerOptions.NO)
        suffix = f'{os.getpid()}_{random.randrange(1 << 30)}'
        self.node = Node(f'{name}_{suffix}', namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> Probe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def collect(self, msg_type: Any, topic: str, qos: QoSProfile | int = 100,
                callback: Callable[[Any], None] | None = None) -> list[Any]:
        """Subscribe to ``topic``; returns the list the messages are appended to."""
        received: list[Any] = []

        def on_message(msg: Any) -> None:
            received.append(msg)
            if callback is not None:
                callback(msg)
        self.node.create_subscription(msg_type, topic, on_message, qos)
        return received

    def wait_for(self, condition: Callable[[], bool], timeout: float,
                 what: str = 'condition', busy: Callable[[], str] | None = None) -> None:
        """Spin until ``condition()`` holds; AssertionError after ``timeout`` [s]. ``busy``
        (a :class:`rov_control.ros.bringup.CpuWatch` of the nodes it waits on): while one of
        them works (a cold numba compile) the timeout starts again, up to 20 times over."""
        start = time.monotonic()
        deadline = start + timeout
        while not condition():
            now = time.monotonic()
            if busy is not None and now < start + 20 * timeout and busy():
                deadline = max(deadline, now + timeout)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=min(0.05, remaining))

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 20.0,
                            busy: Callable[[], str] | None = None) -> None:
        """Wait until ``count`` publishers of ``topic`` are in the graph (so a subscription made
        before is matched before what they publish next; start the node that triggers the
        traffic only after this); ``busy`` as in :meth:`wait_for`."""
        self.wait_for(lambda: self.node.count_publishers(topic) >= count, timeout,
                      f'{count} publisher(s) of {topic}', busy)

    def wait_for_messages(self, received: list[Any], count: int, timeout: float,
                          what: str = 'messages') -> None:
        self.wait_for(lambda: len(received) >= count, timeout, f'{count} {what}')

    def wait_exit(self, child: bringup.Child, timeout: float) -> int:
        """Spin (so subscriptions keep receiving) until ``child`` exits; its exit status."""
        self.wait_for(lambda: child.returncode() is not None, timeout, f'{child.name} to exit')
        return int(child.returncode())  # type: ignore[arg-type]

    def call(self, srv_type: Any, service: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a service (waiting for it to appear) and return the response."""
        client = self.node.create_client(srv_type, service)
        try:
            deadline = time.monotonic() + timeout
            self.wait_for(client.service_is_ready, timeout, f'service {service}')
            future = client.call_async(request)
            self.wait_for(future.done, max(0.1, deadline - time.monotonic()),
                          f'response of {service}')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node_name: str, values: dict[str, Any],
                       timeout: float = 10.0) -> list[Any]:
        """SetParameters on ``node_name`` (fully qualified); the SetParametersResult list."""
        from rcl_interfaces.srv import SetParameters
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self.call(SetParameters, f'{node_name}/set_parameters', request,
                              timeout).results)

    def get_parameters(self, node_name: str, names: Sequence[str],
                       timeout: float = 10.0) -> list[Any]:
        from rcl_interfaces.srv import GetParameters
        request = GetParameters.Request(names=list(names))
        response = self.call(GetParameters, f'{node_name}/get_parameters', request, timeout)
        return [Parameter.from_parameter_msg(_named(n, v)).value
                for n, v in zip(names, response.values)]


def _named(name: str, value: Any) -> Any:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    return ParameterMsg(name=name, value=value)


def process_start_time(pid: int) -> str | None:
    """The start time of process ``pid`` (None: no such live process); tells a PID reused by
    another program apart from the process a test saw (compare the two)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            fields = stat.read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in ('Z', 'X') else fields[19]


def wait_exit_or_none(child: bringup.Child, timeout: float) -> int | None:
    """Wait up to ``timeout`` [s] for ``child`` to exit: its status, or None if it still runs."""
    assert child.process is not None
    try:
        return child.process.wait(timeout)
    except Exception:  # subprocess.TimeoutExpired
        return None


def wait_exit(child: bringup.Child, timeout: float) -> int:
    """The exit status of ``child`` once it has exited; AssertionError after ``timeout``."""
    assert child.process is not None
    try:
        return child.process.wait(timeout)
    except Exception as error:  # subprocess.TimeoutExpired
        raise AssertionError(f'{child.name} still running after {timeout} s') from error


def wait_output(probe: Probe, child: Any, text: str, timeout: float) -> None:
    """Until ``text`` is in the output of ``child`` (a bringup.Child), or it has exited."""
    probe.wait_for(lambda: text in child.output() or child.returncode() is not None, timeout,
                   f'{text!r} in the output of {child.name}')
    assert text in child.output(), child.output()


def read_bag(bag: Path) -> dict[str, Any]:
    """With rosbags (an independent reader): {topic: (msgtype, [(log_ns, msg), ...])}."""
    from rosbags.highlevel import AnyReader
    out: dict[str, Any] = {}
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, (conn.msgtype, []))
        for conn, log, raw in reader.messages():
            out[conn.topic][1].append((log, reader.deserialize(raw, conn.msgtype)))
    return out


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return int(sock.getsockname()[1])
