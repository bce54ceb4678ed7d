"""``rov run``: start plant, controller, reference (and the recorder) as child processes.

The children run in one process group of their own with loopback-only DDS and the shipped
Fast DDS profile; Ctrl-C / SIGTERM are forwarded to them and every child is shut down cleanly
(SIGINT, then SIGTERM, then SIGKILL after timeouts), then ``rov run`` exits 130 / 143 (a bag the
recorder closed on the signal is a valid, indexed bag). With ``--duration`` the plant stops after
that much simulated time and the run ends; otherwise it runs until interrupted. A child that
exits on its own ends the run with its status.

Start-up is ordered and bounded: reference, controller and recorder first; the plant, which
drives the run, only once a watcher in this process sees the controller's and the recorder's
subscriptions and publishers (``--discovery-timeout``; the error names what did not appear).

``--view`` also starts the ``view`` node (``rov view``: the graph on the Foxglove WebSocket
protocol, ``--view-port``, ``--view-host``) with the first group; in lockstep it subscribes to
odom and /clock at once and the plant's first step waits for it too, so a client connected
before the start sees the run from t = 0.

``--record`` in lockstep with ``--duration``: the recorder logs in simulated time (so the bag's
span is the simulated one), the plant publishes step 0 only once the recorder is matched, and
the recorder is told the run's step count (``stop_after``): it closes the bag by itself when it
has written every step, and the run then counts the steps in the closed bag. It ends with exit
0 only if every step of every recorded topic is there; otherwise it names each topic's missing
steps and exits 1. In realtime the publishers are stopped first and the recorder last, once
its bag has stopped growing.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
import sys
from typing import Any, Mapping

from rov_control.ros import bringup
from rov_control.ros import recording
from rov_control.cli import fleet, run_vehicle, view
from rov_control.cli.run_support import (alive as _alive, controller_parameters,
                                         finish_recording, lockstep_steps, loop_reliability,
                                         plant_mode as _mode, plant_parameters,
                                         plant_rate as _plant_rate, STEPPED,
                                         supervise as _supervise, watch_graph as _watch)
from rov_control.cli.errors import CliError
from rov_control.core import stopping
from rov_control.core.paths import config_file
from rov_control.batch.scenario import ros_parameters
from rov_control.core.yaml_io import load_yaml_file


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser('run', help='run plant, controller and reference over ROS',
                                   description=__doc__.split('\n\n')[0])
    parser.add_argument('--mode', choices=('realtime', 'lockstep'), default=None,
                        help='plant mode (default: the one in the plant parameters)')
    parser.add_argument('--namespace', default='', help='namespace of the vehicle (with '
                        "--vehicles: the prefix of the vehicles' namespaces, default rov)")
    parser.add_argument('--duration', type=float, default=None,
                        help='simulated seconds to run (default: until Ctrl-C)')
    parser.add_argument('--plant-params', type=Path, default=None)
    parser.add_argument('--controller-params', type=Path, default=None)
    parser.add_argument('--reference-params', type=Path, default=None)
    parser.add_argument('--record', nargs='?', const='', default=None, metavar='BAG_DIR',
                        help='also start the recorder (into BAG_DIR, default: a dated name)')
    parser.add_argument('--recorder-params', type=Path, default=None)
    parser.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID to use')
    parser.add_argument('--view', action='store_true',
                        help='also serve the graph live to Foxglove (the view node, rov view)')
    view.add_arguments(parser, prefix='view-')
    parser.add_argument('--discovery-timeout', type=float, default=DISCOVERY_TIMEOUT,
                        metavar='S', help='how long the nodes may go without discovering each '
                        'other while none of them is busy (importing or compiling) before the '
                        f'plant starts [s] (default {DISCOVERY_TIMEOUT:g})')
    parser.add_argument('--autopilot', default=None, metavar='URL',
                        help='drive an ArduSub autopilot over MAVLink (a pymavlink connection: '
                        'udpin:0.0.0.0:14550, tcp:127.0.0.1:5760, /dev/ttyACM0) instead of '
                        'the simulated plant (rov_control.cli.run_autopilot)')
    parser.add_argument('--autopilot-params', type=Path, default=None,
                        help="the bridge's parameters (default config/autopilot.yaml)")
    fleet.add_arguments(parser)
    run_vehicle.add_arguments(parser)
    parser.set_defaults(func=run)


DISCOVERY_TIMEOUT = 60.0   # [s] wall with no node busy (a cold numba compile keeps one busy)


def _recorder_topics(path: Path, namespace: str, vehicle: bool = False
                     ) -> tuple[list[str], set[str]]:
    """(recorded topics, those subscribed before a publisher exists), resolved names;
    ``vehicle``: with the thrusters' topics (:func:`rov_control.cli.run_vehicle.
    recorder_overrides`)."""
    params = ros_parameters(load_yaml_file(path))
    params = params if isinstance(params, dict) else {}
    if vehicle:
        params = {**params, **run_vehicle.recorder_overrides(params)}
    try:
        topics = [recording.resolve_name(t, namespace)
                  for t in params.get('topics', recording.DEFAULT_TOPICS)]
        early = {recording.resolve_name(t, namespace)
                 for t in recording.parse_topic_types(params.get('topic_types') or [])}
    except (recording.RecordingError, TypeError, AttributeError) as error:
        raise CliError(f'{path}: {error}') from None
    return topics, early & set(topics)


def run(args: argparse.Namespace) -> int:
    if args.autopilot is not None:      # the bridge instead of the plant
        from rov_control.cli import run_autopilot
        return run_autopilot.run(args)
    fleet.check_arguments(args)
    run_vehicle.check_arguments(args)
    if args.vehicles is not None:       # rov_control.cli.fleet: N vehicles, one recorder
        return fleet.run(args)
    vehicle = args.vehicle_file is not None     # rov_control.cli.run_vehicle
    files: dict[str, Path | None] = {
        'plant': args.plant_params or config_file('jhu_rov.yaml'),
        'controller': args.controller_params or (None if vehicle
                                                 else config_file('controller.yaml')),
        'reference': args.reference_params or (None if vehicle
                                               else config_file('reference.yaml')),
    }
    for path in files.values():
        if path is not None and not Path(path).is_file():
            raise CliError(f'no such parameter file: {path}')
    plant_file = Path(str(files['plant']))
    mode = _mode(plant_file, args.mode)
    rate = _plant_rate(plant_file)
    own: dict[str, dict[str, Any]] = {'plant': {}, 'controller': {}, 'reference': {}}
    if vehicle:     # the scenario's parameters first; the files given, then ours, win
        own = run_vehicle.vehicle_parameters(args, mode)
        rate = float(own['plant']['rate'])
        own = run_vehicle.yield_to_files(own, files)
    if args.duration is not None and not args.duration > 0:
        raise CliError('--duration must be > 0')
    plant_params = {**own['plant'], **plant_parameters(mode)}
    if args.duration is not None:
        plant_params['duration'] = float(args.duration)
    overrides: dict[str, dict[str, Any]] = {
        'plant': plant_params,
        'controller': {**own['controller'], **controller_parameters(mode, rate)},
        'reference': own['reference'],
    }
    modules = {'plant': 'rov_control.ros.plant_node',
               'controller': 'rov_control.ros.controller_node',
               'reference': 'rov_control.ros.reference_node'}
    bag = Path()
    if args.record is not None:
        if importlib.util.find_spec('rov_control.ros.recorder_node') is None:
            raise CliError('--record: the recorder node is not available in this version')
        modules['recorder'] = 'rov_control.ros.recorder_node'
        bag = Path(args.record or recording.default_output()).resolve()
        overrides['recorder'] = {'output': str(bag),
                                 'topic_types_reliability': loop_reliability(mode)}
    ns = args.namespace or ''
    recorded: list[str] = []
    expected: dict[str, int] = {}
    if 'recorder' in modules:
        files['recorder'] = args.recorder_params or config_file('recorder.yaml')
        if not Path(str(files['recorder'])).is_file():
            raise CliError(f'no such parameter file: {files["recorder"]}')
        recorded, early = _recorder_topics(Path(str(files['recorder'])), ns, vehicle)
        if vehicle:
            overrides['recorder'].update(run_vehicle.recorder_overrides(ros_parameters(
                load_yaml_file(Path(str(files['recorder'])))) or {}))
        if mode == 'lockstep':
            overrides['recorder']['use_sim_time'] = True
            plant_params['lockstep_wait_odom'] = 1 + (recording.resolve_name('odom', ns)
                                                      in early)
            # the recording subscription and the recorder's own sim-time clock subscription
            plant_params['lockstep_wait_clock'] = 2 if '/clock' in early else 1
            if args.duration is not None:
                n = lockstep_steps(args.duration, rate)
                stepped = STEPPED + (tuple(run_vehicle.THRUSTER_TOPICS) if vehicle else ())
                expected = {t: n for t in (recording.resolve_name(x, ns) for x in stepped)
                            if t in recorded}
                exact = [t for t in expected if t.endswith(('/controller/error',
                                                           '/controller/estimates'))]
                if exact:
                    overrides['recorder']['stop_after'] = [f'{t}={n}' for t in exact]
    if args.view:
        if not 0 <= args.view_port <= 65535:
            raise CliError('--view-port must be in 0..65535')
        modules['view'] = 'rov_control.ros.view_node'
        overrides['view'] = view.view_parameters(args.view_host, args.view_port,
                                                 args.view_max_rate, lockstep=mode == 'lockstep',
                                                 vehicle=vehicle)
        if mode == 'lockstep':      # the viewer's odom and /clock subscriptions, counted
            for key, alone in (('lockstep_wait_odom', 1), ('lockstep_wait_clock', 0)):
                wait = plant_params.get(key, alone)
                plant_params[key] = (wait if isinstance(wait, int) else alone) + 1
    from rov_control.ros.param_files import check_parameter_file
    for name in ('plant', 'controller', 'reference'):   # one line and status 2, not a dead node
        if not vehicle:         # the per-DOF checks: the vehicle's nodes check their own
            check_parameter_file(name, str(files[name]), overrides[name])
    env = bringup.ros_environment(domain_id=args.domain_id)
    graph = bringup.NodeGraph(env=env, cwd=Path.cwd())
    graph.forward_signals()

    def body(closing: list[Any]) -> int:
        for name in ('reference', 'controller', 'recorder', 'view'):
            if name in modules:
                _start(graph, name, modules[name], ns, files.get(name), overrides[name])
        with stopping.deferred():           # a watch made is a watch closed at the end
            watch = _watch(env, ns)
            closing.append(watch)
        pubs = {'reference': 1, 'cmd_wrench': 1, 'controller/error': 1,
                'controller/estimates': 1, **({'thrusters/setpoint': 1} if vehicle else {})}
        subs = {'odom': 1, 'reference': 1}
        for topic in early if 'recorder' in modules else ():
            subs[topic] = subs.get(topic, 0) + 1
        if 'view' in modules and mode == 'lockstep':
            for topic in view.LOCKSTEP_SUBSCRIBE:
                subs[topic] = subs.get(topic, 0) + 1
        watch.wait_for(pubs, subs, args.discovery_timeout, alive=lambda: _alive(graph),
                       busy=bringup.CpuWatch(graph.running))
        _start(graph, 'plant', modules['plant'], ns, files['plant'], overrides['plant'])
        plant = next(c for c in graph.children if c.name == 'plant')
        ended = graph.wait_any(None)
        code = ended.returncode() if ended is not None else 0
        if (ended is not None and ended is not plant and ended.name == 'recorder' and code == 0
                and expected):
            # it had every counted step before the plant process was done exiting
            graph.wait(30.0, [plant])
            ended, code = plant, plant.returncode()
        if ended is plant and code == 0:
            print('rov run: the plant finished; stopping the others', file=sys.stderr)
            if 'recorder' in modules:
                publishers = [c for c in graph.children if c.name in ('controller', 'reference')]
                return finish_recording(graph, bag, watch, bool(expected),
                                        publishers=publishers)
        else:
            print(f'rov run: {ended.name if ended else "?"} exited with status {code}',
                  file=sys.stderr)
            return 1
        return 0

    return _supervise(graph, body, bag, expected)


def _start(graph: bringup.NodeGraph, name: str, module: str, ns: str, file: Path | None,
           parameters: Mapping[str, object]) -> None:
    argv = bringup.node_argv(module, name=name, namespace=ns or None,
                             params_files=[file] if file else [], parameters=parameters)
    child = graph.start(name, argv)
    print(f'rov run: started {name} (pid {child.pid})', file=sys.stderr)
