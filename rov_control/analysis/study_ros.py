"""The ROS part of ``rov study``: one lockstep graph per law, ``jobs`` graphs at a time.

Each graph is four processes started with :class:`rov_control.ros.bringup.NodeGraph` (their own
process group, loopback-only DDS with the shipped Fast DDS profile, ROS logs in a temporary
directory): ``recorder``, ``controller``, ``plant`` (``mode: lockstep``) and ``reference``, all in
the namespace ``/<law>`` and on a ROS_DOMAIN_ID of their own, so concurrent graphs never see
each other. Their parameters are generated from the scenario
(:func:`rov_control.ros.bringup.scenario_node_parameters`) and written as params files in
``<out>/params/<law>/``, next to the scenario the recorder stores in the bag; node output goes to
``<out>/logs/<law>/<node>.log``.

A small monitor node in this process (a private rclpy context on the graph's domain) watches
the graph: recorder, controller and reference start first, and the plant, whose first odometry
starts the lockstep loop, only once the monitor sees that the recorder and the controller have
discovered each other's topics (so nothing is published before the recorder listens, and the
long reference message is built and delivered while the plant starts); the plant itself
publishes step 0 only once its subscribers are matched (``lockstep_wait_odom``). The monitor
reads the simulated time from ``plant/status`` for the progress lines.

How the study knows a bag holds every step does not depend on any message arriving in time:
the recorder is told how many messages the run publishes (``stop_after``: one
``controller/error`` and one ``controller/estimates`` per step), closes the bag and exits 0 by
itself once it has written them all, and the study then reads the counts from the closed bag's
``metadata.yaml``. Only if the recorder never gets there (DDS dropped messages it could not
take in time; the publishers and the recorder keep a history of 10000 messages) is it stopped:
after its ``/diagnostics`` counts have not moved for SETTLED s, or DRAIN_TIMEOUT at the latest,
and that law runs again, once. The study's recorder logs receipt (wall-clock) time: its bags
are read by their stamps, and logging in simulated time would put ``/clock`` on the recorder,
which costs the lockstep loop about a tenth of its speed (``rov run --record`` and the launch
file, which record ``/clock`` anyway, log in simulated time).

A child that fails, a graph that makes no progress, and SIGINT/SIGTERM to this process (a
KeyboardInterrupt: :mod:`rov_control.core.stopping`) end every graph (SIGINT, SIGTERM, SIGKILL
by PID; a second signal meanwhile does not cut that short) and remove the Fast DDS
shared-memory files they leave. The nodes run in the study directory, and their parameter files
(``<out>/params/<law>/``) name its files relative to it (``bags/<law>``).
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import tempfile
import time
from typing import Any, Callable, Mapping, Sequence

import yaml

from rov_control.core import stopping
from rov_control.ros import bringup
from rov_control.ros.graph_watch import GraphWatch
from rov_control.sim.scenario import Scenario

# What the evaluation reads: dx, dv and tau per step (error), Psi^ per step (estimates) and the
# reference (x = x_d - dx, v = v_d - dv). odom and cmd_wrench repeat them (and a reader more on
# each costs the lockstep loop ~25% of its speed), so they are recorded on request only.
RECORDED = {'reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
            'controller/error': 'sensor_msgs/msg/JointState',
            'controller/estimates': 'std_msgs/msg/Float64MultiArray'}
ALSO_RECORDED = {'odom': 'nav_msgs/msg/Odometry',
                 'cmd_wrench': 'geometry_msgs/msg/WrenchStamped'}
MODULES = {'recorder': 'rov_control.ros.recorder_node',
           'controller': 'rov_control.ros.controller_node',
           'plant': 'rov_control.ros.plant_node', 'reference': 'rov_control.ros.reference_node'}
DISCOVERY_TIMEOUT = 60.0      # [s] wall, for the graph to come up (a loaded machine is slow)
STALL_TIMEOUT = 60.0          # [s] wall without simulated progress
DRAIN_TIMEOUT = 60.0          # [s] wall for the recorder to write the last steps
SETTLED = 3.0                 # [s] of recorder reports without a new message: count final
STATUS_PERIOD = 0.2           # [s] of the recorder's status on /diagnostics
ATTEMPTS = 2                  # runs of a law whose recording lost messages
COMPLETE = ('controller/error', 'controller/estimates')   # exactly one message per step
QOS_DEPTH = 10000             # recorder history per topic, as deep as the controller's
ENV_KEYS = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTRTPS_DEFAULT_PROFILES_FILE',
            'RMW_IMPLEMENTATION', 'ROS_LOG_DIR', 'ROS_HOME')


class GraphError(RuntimeError):
    """A graph failed; the message names the law, the node and the end of its log."""


class LostMessages(GraphError):
    """The recorder stopped short of every step: DDS dropped messages it could not take in
    time (the publishers keep a short history), e.g. on a heavily loaded machine."""


def nested(params: Mapping[str, object]) -> dict[str, Any]:
    """``{'model.mass': v}`` -> ``{'model': {'mass': v}}`` (params-file form)."""
    tree: dict[str, Any] = {}
    for key, value in params.items():
        node = tree
        *parents, leaf = key.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def write_params(path: Path, node: str, params: Mapping[str, object]) -> Path:
    """A ROS params file ``{node: {ros__parameters: params}}`` (``node`` fully qualified)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node: {'ros__parameters': nested(params)}},
                                   sort_keys=False), encoding='utf-8')
    return path


def graph_parameters(scenario: Scenario, bag: Path, scenario_file: Path,
                     topics: Mapping[str, str] = RECORDED) -> dict[str, dict[str, object]]:
    """Parameters of the four nodes of one law's graph; the recorder records ``topics``."""
    params = bringup.scenario_node_parameters(scenario, mode='lockstep')
    params['plant']['lockstep_on_timeout'] = 'wait'
    params['plant']['lockstep_wait_odom'] = 1 + ('odom' in topics)   # controller (+ recorder)
    params['recorder'] = {
        'output': str(bag), 'topics': list(topics),
        'topic_types': [f'{name}={msgtype}' for name, msgtype in topics.items()],
        'overwrite': True, 'scenario': str(scenario_file), 'status_period': STATUS_PERIOD,
        'compression': 'zstd', 'qos_depth': QOS_DEPTH,
        'stop_after': [f'{topic}={scenario.n_steps}' for topic in COMPLETE if topic in topics]}
    return params


class Monitor(GraphWatch):
    """The study's watcher of one law's graph (:class:`rov_control.ros.graph_watch.GraphWatch`)."""

    def __init__(self, namespace: str, domain_id: int,
                 recorded: Mapping[str, str] = RECORDED) -> None:
        super().__init__(namespace, domain_id)
        self.topics = list(recorded)

    def discovered(self) -> bool:
        """Recorder, controller and reference know each other's topics (the plant, which
        starts the lockstep loop, is started after this)."""
        return not self.missing(*expected_graph(self.topics))


def expected_graph(recorded: Sequence[str]) -> tuple[dict[str, int], dict[str, int]]:
    """(publishers, subscribers) per topic once reference, controller and a recorder of
    ``recorded`` are up, before the plant starts."""
    pubs = {'reference': 1, 'cmd_wrench': 1, 'controller/error': 1, 'controller/estimates': 1}
    subs = {topic: 1 for topic in recorded}                   # the recorder
    for topic in ('odom', 'reference'):                       # the controller
        subs[topic] = subs.get(topic, 0) + 1
    return pubs, subs


class LawGraph:
    """One law's graph and its state: starting -> running -> draining -> done."""

    def __init__(self, scenario: Scenario, out: Path, domain_id: int, ros_tmp: Path,
                 progress: Callable[..., None], *, topics: Mapping[str, str] = RECORDED
                 ) -> None:
        self.scenario = scenario
        self.topics = dict(topics)
        self.law = scenario.label
        self.ns = scenario.label
        self.out = out
        self.domain_id = domain_id
        self.progress = progress
        self.bag = out / 'bags' / self.law
        env = bringup.ros_environment(domain_id=domain_id, log_dir=ros_tmp / self.law)
        # the nodes run in the study directory: their files name its files relative to it
        self.graph = bringup.NodeGraph(env=env, log_dir=out / 'logs' / self.law, cwd=out)
        self.monitor: Monitor | None = None
        self.state = 'new'
        self.since = time.monotonic()
        self.sim_time = 0.0
        self.stats: dict[str, float] = {}
        self.children: dict[str, bringup.Child] = {}
        self.last_counts: dict[str, int] = {}
        self.bag_size = 0
        self.counted = 0
        self.started_wall = time.monotonic()
        self.index = 0
        self.attempt = 1

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        params_dir = Path('params') / self.law
        (self.out / params_dir).mkdir(parents=True, exist_ok=True)
        scenario_file = params_dir / 'scenario.yaml'
        (self.out / scenario_file).write_text(self.scenario.to_yaml(), encoding='utf-8')
        self.bag.parent.mkdir(parents=True, exist_ok=True)
        params = graph_parameters(self.scenario, self.bag.relative_to(self.out), scenario_file,
                                  self.topics)
        self.files = {name: write_params(self.out / params_dir / f'{name}.yaml',
                                         f'/{self.ns}/{name}', values)
                      for name, values in params.items()}
        with stopping.deferred():           # a monitor made is a monitor close() shuts down
            self.monitor = Monitor(self.ns, self.domain_id, self.topics)
        for name in ('recorder', 'controller', 'reference'):
            self._start(name)
        self.state = 'discovering'
        self.since = time.monotonic()

    def _start(self, name: str) -> None:
        argv = bringup.node_argv(MODULES[name], name=name, namespace=self.ns,
                                 params_files=[self.files[name]])
        child = self.graph.start(name, argv)
        self.children[name] = child
        self.progress(f'ros {self.law}: started {name} (pid {child.pid}, domain '
                      f'{self.domain_id})')

    @property
    def holds_slot(self) -> bool:
        """Running the lockstep loop (or writing its last steps): counts against ``jobs``."""
        return self.state in ('running', 'draining')

    def poll(self, may_run: bool = True) -> bool:
        """Advance the state machine; True once every process has exited. Raises GraphError.

        new -> discovering -> ready -> (``may_run``) running -> draining -> closing ->
        stopping -> done: the plant starts once the rest is up and a slot is free; when it
        has finished and the recorder holds every step, the recorder is stopped (it closes the
        bag), then controller and reference.
        """
        assert self.monitor is not None
        self.monitor.spin(0.01)
        now = time.monotonic()
        for name, child in self.children.items():
            code = child.returncode()
            expected = (name == 'plant' and code == 0) or (
                name == 'recorder' and code == 0 and self.state in (
                    'running', 'draining', 'closing', 'stopping')) or (
                self.state == 'stopping')
            if code is not None and not expected:
                self._fail(f'{name} exited with status {code}', child)
        if self.state == 'discovering':
            if self.monitor.discovered():
                self.state = 'ready'
            elif now - self.since > DISCOVERY_TIMEOUT:
                self._fail(f'the graph did not come up within {DISCOVERY_TIMEOUT:g} s')
        if self.state == 'ready' and may_run:
            self._start('plant')
            self.state, self.since = 'running', now
            self.started_wall = now
        elif self.state == 'running':
            self._progress(now)
            if self.children['plant'].returncode() == 0:
                self.stats['wall_s'] = float(self.monitor.plant.get('wall_s', 'nan'))
                self.state, self.since = 'draining', now
                self.progress(f'ros {self.law} [{", ".join(self.scenario.dof_names)}]: t = '
                              f'{self.scenario.duration:6.1f} / {self.scenario.duration:g} s '
                              'simulated; recording the last steps', key=self.law)
            elif now - self.since > STALL_TIMEOUT:
                self._fail(f'no simulated progress for {STALL_TIMEOUT:g} s (t = '
                           f'{self.sim_time:g} s)')
        elif self.state == 'draining':
            recorder = self.children['recorder']
            counts = dict(self.monitor.recorded)
            if counts != self.last_counts:
                self.last_counts, self.counted = counts, self.monitor.reports
            # settled: the recorder kept reporting (it is not just starved of CPU), unchanged
            settled = counts and self.monitor.reports - self.counted > SETTLED / STATUS_PERIOD
            if recorder.returncode() == 0:          # it has every step and closed the bag
                self._check_bag()
                self.graph.send_signal(signal.SIGINT)
                self.state, self.since = 'stopping', now
            elif settled or now - self.since > DRAIN_TIMEOUT:
                os.kill(recorder.pid, signal.SIGINT)  # short of the counts: close what it has
                self.state, self.since = 'closing', now
        elif self.state == 'closing':
            if self.children['recorder'].returncode() == 0:
                self._check_bag()
                self.graph.send_signal(signal.SIGINT)
                self.state, self.since = 'stopping', now
            elif now - self.since > DRAIN_TIMEOUT:
                self._fail('the recorder did not close the bag', self.children['recorder'])
        elif self.state == 'stopping':
            if not self.graph.running() or now - self.since > 10.0:
                self.finish()
        return self.state == 'done'

    def _progress(self, now: float) -> None:
        assert self.monitor is not None
        text = self.monitor.plant.get('sim_time')
        sim = float(text) if text is not None else 0.0
        if sim > self.sim_time:
            self.sim_time, self.since = sim, now
        size = bag_bytes(self.bag)      # progress that no lost status message can hide
        if size > self.bag_size:
            self.bag_size, self.since = size, now
        dofs = ', '.join(self.scenario.dof_names)
        self.progress(f'ros {self.law} [{dofs}]: t = {self.sim_time:6.1f} / '
                      f'{self.scenario.duration:g} s simulated', key=self.law, force=False)

    def _check_bag(self) -> None:
        """The closed bag's counts (its metadata.yaml) hold every step, or LostMessages."""
        n = self.scenario.n_steps
        counts = bag_counts(self.bag)
        have = {t: counts.get(f'/{self.ns}/{t}', 0) for t in COMPLETE if t in self.topics}
        short = ', '.join(f'{t} {c}' for t, c in have.items() if c < n)
        if short:
            raise LostMessages(f'ros {self.law}: the recorder has {short} of {n} steps')

    def finish(self) -> None:
        """Statistics, then stop what still runs (SIGTERM, SIGKILL after timeouts)."""
        n = self.scenario.n_steps
        wall = self.stats.get('wall_s', float('nan'))
        self.stats.update(steps=float(n), steps_per_s=n / wall if wall == wall and wall > 0
                          else float('nan'),
                          total_wall_s=time.monotonic() - self.started_wall)
        self.close()
        self.state = 'done'
        self.progress(f'ros {self.law}: {n} steps in {wall:.1f} s '
                      f'({self.stats["steps_per_s"]:.0f} steps/s); bag {self.bag}')

    def close(self) -> dict[str, int]:
        """Stop every process still running (SIGINT, SIGTERM, SIGKILL) and the monitor."""
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None
        # /dev/shm is cleaned once every graph is down (run_graphs): other graphs are starting
        return self.graph.shutdown(timeout=10.0, kill_timeout=2.0, clean_shm=False)

    def _fail(self, reason: str, child: bringup.Child | None = None) -> None:
        tail = ''
        if child is not None:
            lines = child.output().strip().splitlines()[-8:]
            tail = ('; last lines of its log:\n  ' + '\n  '.join(lines)) if lines else ''
        raise GraphError(f'ros {self.law}: {reason}{tail}')


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic in a closed bag, from its ``metadata.yaml`` (empty if unreadable)."""
    try:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text(encoding='utf-8'))
        return {str(t['topic_metadata']['name']): int(t['message_count'])
                for t in info['rosbag2_bagfile_information']['topics_with_message_count']}
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return {}


def bag_bytes(bag: Path) -> int:
    """Bytes written to the bag's MCAP files so far (the recorder flushes a chunk every 0.5 s)."""
    try:
        return sum(f.stat().st_size for f in bag.glob('*.mcap'))
    except OSError:
        return 0


def pick_domain_base(count: int) -> int:
    """A block of ``count`` domain ids in 2..101 (the range whose ports are safe on Linux)."""
    slots = max(1, 100 // max(count, 1))
    return 2 + (os.getpid() % slots) * count


def run_graphs(scenarios: Sequence[Scenario], out: Path, *, jobs: int = 2,
               progress: Callable[..., None], all_topics: bool = False,
               on_done: Callable[[str], None] | None = None) -> dict[str, dict[str, float]]:
    """Run every scenario's graph (``jobs`` at a time); bags in ``out/bags/<law>``.

    The bags hold RECORDED (with ``all_topics`` also ALSO_RECORDED); ``on_done(law)`` is
    called as soon as a law's bag is closed and its processes have exited.
    """
    topics = dict(RECORDED, **(ALSO_RECORDED if all_topics else {}))
    shm_before = bringup.shm_files()
    base = pick_domain_base(len(scenarios))
    saved = {k: os.environ.get(k) for k in ENV_KEYS}
    active: list[LawGraph] = []
    stats: dict[str, dict[str, float]] = {}
    with stopping.handling(), tempfile.TemporaryDirectory(prefix='rov_study_ros_') as tmp:
        env = bringup.ros_environment(log_dir=Path(tmp) / 'monitor')
        os.environ.update({k: env[k] for k in ENV_KEYS if k in env})
        try:
            pending = [(i, s, 1) for i, s in enumerate(scenarios)]
            while pending or active:
                # ``jobs`` graphs run the loop; one more starts its processes meanwhile, so
                # its start-up overlaps their run. A graph starts only once the ones before it
                # are up: on a cold numba cache the first compiles the nodes' kernels alone and
                # the others load them, instead of every controller compiling at once.
                while (pending and len(active) < jobs + 1
                       and not any(g.state == 'discovering' for g in active)):
                    i, scenario, attempt = pending.pop(0)
                    graph = LawGraph(scenario, out, base + i, Path(tmp), progress,
                                     topics=topics)
                    graph.index, graph.attempt = i, attempt
                    active.append(graph)
                    graph.start()
                for graph in list(active):
                    running = sum(g.holds_slot for g in active)
                    try:
                        done = graph.poll(may_run=running < jobs)
                    except LostMessages as error:
                        if graph.attempt >= ATTEMPTS:
                            raise
                        progress(f'{error}; running {graph.law} again')
                        graph.close()
                        active.remove(graph)
                        pending.insert(0, (graph.index, graph.scenario, graph.attempt + 1))
                        continue
                    if done:
                        graph.stats['attempts'] = float(graph.attempt)
                        stats[graph.law] = graph.stats
                        active.remove(graph)
                        if on_done is not None:
                            on_done(graph.law)
        except KeyboardInterrupt:
            progress('interrupted: stopping every node')
            raise
        finally:
            with stopping.deferred():       # every graph is stopped, whatever comes meanwhile
                _stop_graphs(active, progress, saved, shm_before)
    return stats


def _stop_graphs(active: Sequence[LawGraph], progress: Callable[..., None],
                 saved: Mapping[str, str | None], shm_before: set[str]) -> None:
    """Stop the graphs still running, restore the environment, clean /dev/shm."""
    for graph in active:
        codes = graph.close()
        progress(f'ros {graph.law}: stopped ' + ', '.join(f'{k}={v}' for k, v in codes.items()))
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
    removed = bringup.cleanup_shm(shm_before)
    if removed:
        progress(f'removed {len(removed)} shared-memory files left in /dev/shm')


__all__ = ['ALSO_RECORDED', 'GraphError', 'LawGraph', 'LostMessages', 'Monitor', 'RECORDED',
           'graph_parameters', 'nested', 'run_graphs', 'write_params']
