"""Bring-up of a ROS node graph as child processes in one process group (no rclpy import here).

Used by ``rov run`` and, later, ``rov study``; the node tests use it through
``test/ros/harness.py``. A :class:`NodeGraph` starts each node as
``python -m <module> --ros-args ...`` with an environment that keeps DDS on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, the shipped Fast DDS profile), puts every child
into one new process group, forwards SIGINT/SIGTERM to that group, and on shutdown sends SIGINT,
then SIGTERM, then SIGKILL after timeouts. The node modules (:data:`NODE_MODULES`) start with
SIGINT and SIGTERM blocked until their stop handler is in place (:mod:`rov_control.ros.process`),
so a signal at any moment stops them cleanly. Fast DDS shared-memory files in ``/dev/shm`` that
appeared while the graph ran and that no live process still uses are removed afterwards.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import IO, Callable, Iterable, Mapping, Sequence

import numpy as np

from rov_control.core import stopping
from rov_control.core.paths import config_file

SHM_DIR = Path('/dev/shm')
SHM_PREFIX = 'fastrtps_'
SOURCE_ROOT = Path(__file__).resolve().parents[2]
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# modules that install rov_control.ros.process's stop handler first and then unblock the
# STOP_SIGNALS, so NodeGraph may start them with those signals blocked
NODE_MODULES = frozenset({'rov_control.ros.plant_node', 'rov_control.ros.controller_node',
                          'rov_control.ros.reference_node', 'rov_control.ros.recorder_node',
                          'rov_control.ros.replay_node', 'rov_control.ros.view_node',
                          'rov_control.ros.fleet_host'})


def ros_environment(*, domain_id: int | None = None, base: Mapping[str, str] | None = None,
                    log_dir: str | Path | None = None) -> dict[str, str]:
    """The environment of a child node: the caller's, plus loopback-only discovery, the Fast DDS
    profile, the source root on PYTHONPATH and (optionally) a domain id and log directory."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    profile = config_file('fastdds_localhost.xml')
    if profile.is_file():
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    if log_dir is not None:
        env['ROS_LOG_DIR'] = str(log_dir)
        env['ROS_HOME'] = str(log_dir)
    paths = [str(SOURCE_ROOT)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    env['PYTHONPATH'] = os.pathsep.join(dict.fromkeys(paths))
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def node_argv(module: str, *, name: str | None = None, namespace: str | None = None,
              params_files: Sequence[str | Path] = (), parameters: Mapping[str, object] = {},
              remaps: Mapping[str, str] = {}, python: str = sys.executable) -> list[str]:
    """``python -m module --ros-args ...`` for a node with its name, namespace and parameters.

    ``parameters`` values are written in YAML syntax (lists as ``[a, b]``, strings quoted).
    """
    argv = [python, '-m', module, '--ros-args']
    if name:
        argv += ['-r', f'__node:={name}']
    if namespace:
        argv += ['-r', f'__ns:={namespace if namespace.startswith("/") else "/" + namespace}']
    for source, target in remaps.items():
        argv += ['-r', f'{source}:={target}']
    for file in params_files:
        argv += ['--params-file', str(file)]
    for key, value in parameters.items():
        argv += ['-p', f'{key}:={yaml_value(value)}']
    return argv


def installs_stop_handler(argv: Sequence[str]) -> bool:
    """Whether ``argv`` runs one of :data:`NODE_MODULES` (``... -m <module> ...``)."""
    argv = list(argv)
    return any(arg == '-m' and argv[i + 1:i + 2] and argv[i + 1] in NODE_MODULES
               for i, arg in enumerate(argv))


def yaml_value(value: object) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(yaml_value(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


def shm_files() -> set[str]:
    """Fast DDS files in /dev/shm: segments, port files and their ``sem.`` mutexes."""
    try:
        return {p.name for p in SHM_DIR.iterdir()
                if p.name.startswith(SHM_PREFIX) or p.name.startswith('sem.' + SHM_PREFIX)}
    except OSError:
        return set()


def shm_files_in_use(pids: Iterable[int] | None = None) -> set[str]:
    """Names of /dev/shm files opened or mapped by ``pids`` (default: every process we can
    inspect)."""
    used: set[str] = set()
    candidates = [int(p) for p in os.listdir('/proc') if p.isdigit()] if pids is None else pids
    for pid in candidates:
        try:
            for fd in os.listdir(f'/proc/{pid}/fd'):
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
                if target.startswith('/dev/shm/'):
                    used.add(target[9:].split(' ')[0])
            with open(f'/proc/{pid}/maps') as maps:
                for line in maps:
                    at = line.find('/dev/shm/')
                    if at >= 0:
                        used.add(line[at + 9:].split(' ')[0].strip())
        except OSError:
            continue
    return used


def shm_family(name: str) -> str:
    """The segment a Fast DDS file belongs to: ``fastrtps_X``, ``fastrtps_X_el`` (its liveness
    lock) and ``sem.fastrtps_X_mutex`` (a port's mutex) are one family ``fastrtps_X``."""
    if name.startswith('sem.'):
        name = name[4:]
    for suffix in ('_el', '_mutex'):
        if name.endswith(suffix):
            return name[:-len(suffix)]
    return name


def cleanup_shm(before: set[str]) -> list[str]:
    """Remove Fast DDS files created since ``before`` that no live process uses; return them.

    A live participant keeps only the ``_el`` lock file of each of its segments and ports
    open; the segment itself and the port's ``sem.*_mutex`` are mapped or opened on demand,
    so they are judged by their family: a family is kept whole while any process holds one of
    its files. (Judging each file on its own removed the live segments of graphs still
    running, which then silently lost every message sent to them: ``rov study``'s monitor saw
    no recorder status once another graph had finished.)
    """
    new = shm_files() - before
    if not new:
        return []
    live = {shm_family(name) for name in shm_files_in_use()}
    removed = []
    for name in sorted(new):
        if shm_family(name) in live:
            continue
        try:
            (SHM_DIR / name).unlink()
            removed.append(name)
        except OSError:
            pass
    return removed


@dataclass
class Child:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    log: IO[bytes] | None = None
    log_path: Path | None = None

    @property
    def pid(self) -> int:
        assert self.process is not None
        return self.process.pid

    def returncode(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def output(self) -> str:
        if self.log_path is None or not self.log_path.exists():
            return ''
        return self.log_path.read_text(errors='replace')


CLOCK_TICKS = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100


def cpu_seconds(pid: int) -> float | None:
    """CPU time [s] (user + system, every thread) process ``pid`` has used; None if gone."""
    try:
        with open(f'/proc/{pid}/stat', 'rb') as stat:
            fields = stat.read().rsplit(b')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS     # utime, stime


class CpuWatch:
    """Which of some child processes are working: each used at least ``share`` of a CPU over
    the last ``window`` s (a node importing or compiling uses all of one; a node that waits,
    for discovery or on a lock, a fraction of a percent for its DDS threads).

    A start-up wait that follows this instead of a fixed clock outlasts any cold numba
    compile, and still ends soon after every process stopped working.
    """

    def __init__(self, children: Callable[[], Sequence[Child]], *, share: float = 0.05,
                 window: float = 2.0) -> None:
        self.children = children
        self.share = share
        self.window = window
        self._samples: dict[int, list[tuple[float, float]]] = {}

    def __call__(self) -> str:
        """The names of the busy children, comma-separated ('' if none)."""
        now = time.monotonic()
        busy = []
        for child in self.children():
            if child.process is None or child.returncode() is not None:
                continue
            cpu = cpu_seconds(child.pid)
            if cpu is None:
                continue
            samples = self._samples.setdefault(child.pid, [(now, cpu)])
            samples.append((now, cpu))
            while len(samples) > 2 and samples[1][0] <= now - self.window:
                samples.pop(0)
            t0, cpu0 = samples[0]
            if now - t0 < self.window or cpu - cpu0 >= self.share * (now - t0):
                busy.append(child.name)     # just started (importing), or working
        return ', '.join(busy)


@dataclass
class NodeGraph:
    """Child processes sharing one process group; use as a context manager.

    ``log_dir``: each child's stdout+stderr go to ``<log_dir>/<name>.log`` (else inherited).
    """

    env: dict[str, str]
    log_dir: Path | None = None
    cwd: Path | None = None
    children: list[Child] = field(default_factory=list)
    pgid: int | None = None
    removed_shm: list[str] = field(default_factory=list)
    received_signal: int | None = None

    def __post_init__(self) -> None:
        self._shm_before = shm_files()
        self._stop_handling = contextlib.ExitStack()

    def start(self, name: str, argv: Sequence[str]) -> Child:
        child = Child(name, list(argv))
        out: int | IO[bytes] | None = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            child.log_path = self.log_dir / f'{name}.log'
            child.log = open(child.log_path, 'wb')
            out = child.log
        # A node module starts with SIGINT/SIGTERM blocked (the mask is inherited and survives
        # exec) and unblocks them once its stop handler is installed: a signal in the first
        # milliseconds (interpreter start-up) is then a clean stop, not a KeyboardInterrupt.
        # A stop signal of the rov command waits until the child is in self.children (which
        # shutdown() stops), instead of leaving it running unknown (stopping.deferred).
        with stopping.deferred(), (stopping.blocked() if installs_stop_handler(child.argv)
                                   else contextlib.nullcontext()):
            child.process = subprocess.Popen(
                child.argv, env=self.env, cwd=self.cwd or SOURCE_ROOT, stdin=subprocess.DEVNULL,
                stdout=out, stderr=subprocess.STDOUT if out is not None else None,
                process_group=0 if self.pgid is None else self.pgid)
            if self.pgid is None:
                self.pgid = child.process.pid
            self.children.append(child)
        return child

    def running(self) -> list[Child]:
        return [c for c in self.children if c.returncode() is None]

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to every child still running (by PID; the group is only ours)."""
        for child in self.running():
            try:
                os.kill(child.pid, signum)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float, children: Sequence[Child] | None = None) -> bool:
        """Wait until the children (default: all) have exited; False on timeout."""
        deadline = time.monotonic() + timeout
        for child in children or self.children:
            assert child.process is not None
            try:
                child.process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                return False
        return True

    def wait_any(self, timeout: float | None) -> Child | None:
        """Block until some child exits (None on timeout)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            for child in self.children:
                if child.returncode() is not None:
                    return child
            if deadline is not None and time.monotonic() >= deadline:
                return None
            time.sleep(0.05)

    def shutdown(self, *, timeout: float = 10.0, kill_timeout: float = 3.0,
                 first: int = signal.SIGINT, clean_shm: bool = True) -> dict[str, int]:
        """``first`` (SIGINT), then SIGTERM after ``timeout`` [s], then SIGKILL after
        ``kill_timeout``; close the logs, clean /dev/shm (unless ``clean_shm`` is False: a
        caller with other graphs starting meanwhile cleans once they are all down); return the
        exit codes by name. A stop signal of the rov command meanwhile takes effect after it."""
        with stopping.deferred():
            return self._shutdown(timeout, kill_timeout, first, clean_shm)

    def _shutdown(self, timeout: float, kill_timeout: float, first: int, clean_shm: bool
                  ) -> dict[str, int]:
        forwarded = self.received_signal       # the children have it already: do not repeat
        for signum, wait in ((first, timeout), (signal.SIGTERM, kill_timeout),
                             (signal.SIGKILL, kill_timeout)):
            if not self.running():
                break
            if signum != forwarded:
                self.send_signal(signum)
            forwarded = None
            self.wait(wait, self.running())
        for child in self.children:
            if child.log is not None:
                child.log.close()
        if clean_shm:
            self.removed_shm = cleanup_shm(self._shm_before)
        return {c.name: c.returncode() for c in self.children}  # type: ignore[misc]

    def forward_signals(self) -> None:
        """Until :meth:`restore_signals`: SIGINT/SIGTERM stop the caller as the rov command's
        signals do (:func:`rov_control.core.stopping.handling`: KeyboardInterrupt, once; the
        caller then calls :meth:`shutdown`, which escalates to SIGTERM and SIGKILL for children
        that do not stop), and each is forwarded to every child."""
        def forward(signum: int) -> None:
            if self.received_signal is None:
                self.received_signal = signum
            self.send_signal(signum)
        self._stop_handling.enter_context(stopping.handling())
        self._stop_handling.callback(stopping.on_signal(forward))

    def restore_signals(self) -> None:
        self._stop_handling.close()

    def __enter__(self) -> NodeGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.restore_signals()
        self.shutdown()


def scenario_node_parameters(scenario: object, *, mode: str = 'lockstep',
                             knot_spacing: float | None = None) -> dict[str, dict[str, object]]:
    """ROS parameters of plant, controller and reference that reproduce a Scenario.

    A sinusoid is sent as knots ``knot_spacing`` apart (default: the control period, so that
    every control sample falls on a knot and the controller gets the sinusoid's exact x_d, v_d
    and vd'; at 0.05 s spacing vd' is off by ~1e-10, i.e. m vd' by ~1e-8 N).

    The reference must be a sinusoid, setpoint, knots (waypoints/csv) or a track (circle,
    survey: its keys are passed on, and the node builds the same knots); the controller waits
    for the reference (the lockstep plant waits for the controller), so the trajectory starts
    at simulated time 0 exactly as in the offline simulator.
    """
    from rov_sim.params import PARAM_NAMES

    s = scenario
    options = getattr(s, 'options', None)
    names = list(s.dof_names)  # type: ignore[attr-defined]
    plant = s.plant  # type: ignore[attr-defined]
    ctl = s.controller  # type: ignore[attr-defined]
    lists = {name: [float(v) for v in col] for name, col in zip(PARAM_NAMES, plant.psi_columns())}
    plant_params: dict[str, object] = {
        'dof_names': names, **lists, 'mode': mode, 'rate': 1.0 / s.control_period,  # type: ignore
        'substeps': int(s.plant_substeps), 'duration': float(s.duration),  # type: ignore
        'kinematics': str(getattr(s, 'kinematics', 'body')),
        'initial_position': [float(v) for v in s.initial_position],  # type: ignore
        'initial_velocity': [float(v) for v in s.initial_velocity]}  # type: ignore
    controller: dict[str, object] = {
        'dof_names': names, 'law': ctl.laws[0].key,
        # per-DOF overrides only when the laws differ, so that setting `law` live switches all
        'law_per_dof': ([''] * len(names) if len(set(ctl.laws)) == 1
                        else [law.key for law in ctl.laws]),
        'kp': [float(v) for v in ctl.kp],
        'kd': [float(v) for v in ctl.kd], 'epsilon': [float(v) for v in ctl.epsilon],
        'ki': [float(v) for v in ctl.ki],
        'kinematics': ctl.kinematics or str(getattr(s, 'kinematics', 'body')),
        'control_period': float(s.control_period),  # type: ignore[attr-defined]
        'wait_for_reference': mode == 'lockstep',
        # lockstep: the plant waits for the controller, so odometry is never stale
        **({'odom_timeout': 0.0} if mode == 'lockstep' else {})}
    for p, name in enumerate(PARAM_NAMES):
        for key, table in (('model', ctl.model), ('gamma', ctl.gamma),
                           ('psi_hat0', ctl.psi_hat0)):
            controller[f'{key}.{name}'] = [float(v) for v in table[:, p]]
    if options is not None and options.active:   # thrusters, sensing, current, safeguards
        from rov_control.ros import controller_options
        from rov_sim import plant_options
        plant_params.update(plant_options.options_parameters(options))
        controller.update(controller_options.options_parameters(options))
    reference = reference_parameters(s, names, knot_spacing)
    return {'plant': plant_params, 'controller': controller, 'reference': reference}


def reference_parameters(scenario: object, names: Sequence[str],
                         knot_spacing: float | None = None) -> dict[str, object]:
    """The reference node's parameters of a scenario's reference on the DOFs ``names`` (as
    :func:`scenario_node_parameters` says)."""
    from rov_control.core.reference import Knots, Setpoint, Sinusoid

    s = scenario
    ref = s.reference  # type: ignore[attr-defined]
    reference: dict[str, object] = {'dof_names': list(names)}
    if isinstance(ref, Sinusoid):
        reference.update(type='sinusoid', amplitude=[float(v) for v in ref.amplitude],
                         period=[float(v) for v in ref.period],
                         phase=[float(v) for v in ref.phase],
                         offset=[float(v) for v in ref.offset],
                         duration=float(s.duration) + 1.0,  # type: ignore[attr-defined]
                         knot_spacing=float(knot_spacing or s.control_period))  # type: ignore
    elif isinstance(ref, Setpoint):
        reference.update(type='setpoint', position=[float(v) for v in ref.position])
    elif isinstance(ref, Knots) and _track_type(s) is not None:
        reference.update(track_parameters(s.document['reference']))  # type: ignore[attr-defined]
    elif isinstance(ref, Knots):
        if np.any(ref.velocities) or np.any(ref.accelerations):
            raise ValueError('only rest-to-rest knots (waypoints) can be sent as parameters')
        reference.update(type='waypoints', times=[float(t) for t in ref.times],
                         positions=[float(v) for v in ref.positions.ravel()])
    else:
        raise ValueError(f'reference {type(ref).__name__} cannot be sent to the reference node')
    return reference


def vehicle_node_parameters(scenario: object, *, mode: str = 'lockstep',
                            knot_spacing: float | None = None
                            ) -> dict[str, dict[str, object]]:
    """ROS parameters of plant, controller and reference that reproduce a VehicleScenario
    (:mod:`rov_control.batch.vehicle_scenario`) over ROS: the plant and the controller get
    its ``vehicle_file``, the controller its six DOFs' laws, gains and model, the allocation and
    the failed thrusters, the plant the initial state and the current; the reference (north,
    east, down, heading: the reference node's surge, sway, heave, yaw) is sent as
    :func:`scenario_node_parameters` sends a four-DOF one (knots one control period apart)."""
    from rov_control.batch.vehicle_scenario import VehicleScenario
    from rov_sim.params import DOF_NAMES, PARAM_NAMES

    if not isinstance(scenario, VehicleScenario):
        raise ValueError(f'not a vehicle scenario: {type(scenario).__name__}')
    s = scenario
    vehicle_file = str(s.vehicle_file.resolve())
    failed = [name for name, f in zip(s.vehicle.thruster_names, s.failed) if f]
    euler = _euler(s.initial_attitude)
    plant: dict[str, object] = {
        'vehicle_file': vehicle_file, 'mode': mode, 'rate': 1.0 / s.control_period,
        'substeps': int(s.plant_substeps), 'duration': float(s.duration),
        'initial_state.position': [float(v) for v in s.initial_position],
        'initial_state.attitude': euler,
        'initial_state.velocity': [float(v) for v in s.initial_velocity],
        'water_current': [float(v) for v in s.current]}
    if failed:
        plant['failed_thrusters'] = failed
    ctl = s.controller
    controller: dict[str, object] = {
        'vehicle_file': vehicle_file, 'allocation': s.allocation, 'law': ctl.laws[0].key,
        'law_per_dof': ([''] * 6 if len(set(ctl.laws)) == 1 else [law.key for law in ctl.laws]),
        'kp': [float(v) for v in ctl.kp], 'kd': [float(v) for v in ctl.kd],
        'ki': [float(v) for v in ctl.ki], 'epsilon': [float(v) for v in ctl.epsilon],
        'control_period': float(s.control_period), 'wait_for_reference': mode == 'lockstep',
        **({'odom_timeout': 0.0} if mode == 'lockstep' else {})}
    if failed:
        controller['failed_thrusters'] = failed
    for p, name in enumerate(PARAM_NAMES):
        for key, table in (('model', ctl.model), ('gamma', ctl.gamma),
                           ('psi_hat0', ctl.psi_hat0)):
            controller[f'{key}.{name}'] = [float(v) for v in table[:, p]]
    return {'plant': plant, 'controller': controller,
            'reference': reference_parameters(s, DOF_NAMES, knot_spacing)}


def _euler(q: Sequence[float] | np.ndarray) -> list[float]:
    """ZYX roll, pitch, yaw [rad] of q [w, x, y, z] (the inverse of the vehicle scenarios'
    quaternion_from_euler)."""
    import math
    w, x, y, z = (float(v) for v in q)
    return [math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))]


TRACK_TYPES = ('circle', 'survey')


def _track_type(scenario: object) -> str | None:
    mapping = getattr(scenario, 'document', {}).get('reference')
    kind = mapping.get('type') if isinstance(mapping, dict) else None
    return kind if kind in TRACK_TYPES else None


def track_parameters(mapping: dict[str, object]) -> dict[str, object]:
    """The reference node parameters of a circle or survey of a scenario: its keys, with the
    ROS types the node declares (``legs`` an integer, the points lists of floats, the words as
    they are, every other number a float)."""
    out: dict[str, object] = {}
    for key, value in mapping.items():
        if key in ('type', 'direction', 'first_turn'):
            out[key] = str(value)
        elif key == 'legs':
            out[key] = int(value)  # type: ignore[call-overload]
        elif key in ('start', 'center'):
            out[key] = [float(v) for v in value]  # type: ignore[attr-defined]
        else:
            out[key] = float(value)  # type: ignore[arg-type]
    return out
