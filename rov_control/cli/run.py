"""``rov run``: start plant, controller, reference (and the recorder) as child processes.

The children run in one process group of their own with loopback-only DDS and the shipped
Fast DDS profile; Ctrl-C / SIGTERM are forwarded to them and every child is shut down cleanly
(SIGINT, then SIGTERM, then SIGKILL after timeouts). With ``--duration`` the plant stops after
that much simulated time and the run ends; otherwise it runs until interrupted. A child that
exits on its own ends the run with its status.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
import sys
from typing import Any

from rov_control import bringup
from rov_control.cli.errors import CliError
from rov_control.paths import config_file
from rov_control.scenario import ros_parameters
from rov_control.yaml_io import load_yaml_file


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser('run', help='run plant, controller and reference over ROS',
                                   description=__doc__.split('\n\n')[0])
    parser.add_argument('--mode', choices=('realtime', 'lockstep'), default=None,
                        help='plant mode (default: the one in the plant parameters)')
    parser.add_argument('--namespace', default='', help='namespace of the vehicle')
    parser.add_argument('--duration', type=float, default=None,
                        help='simulated seconds to run (default: until Ctrl-C)')
    parser.add_argument('--plant-params', type=Path, default=None)
    parser.add_argument('--controller-params', type=Path, default=None)
    parser.add_argument('--reference-params', type=Path, default=None)
    parser.add_argument('--record', nargs='?', const='', default=None, metavar='BAG_DIR',
                        help='also start the recorder (into BAG_DIR, default: a dated name)')
    parser.add_argument('--recorder-params', type=Path, default=None)
    parser.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID to use')
    parser.set_defaults(func=run)


def _plant_rate(path: Path) -> float:
    params = ros_parameters(load_yaml_file(path))
    rate = params.get('rate', 100.0) if isinstance(params, dict) else 100.0
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
        raise CliError(f'{path}: rate must be a positive number')
    return float(rate)


def _mode(path: Path, override: str | None) -> str:
    if override:
        return override
    params = ros_parameters(load_yaml_file(path))
    return str(params.get('mode', 'realtime')) if isinstance(params, dict) else 'realtime'


def run(args: argparse.Namespace) -> int:
    files = {
        'plant': args.plant_params or config_file('jhu_rov.yaml'),
        'controller': args.controller_params or config_file('controller.yaml'),
        'reference': args.reference_params or config_file('reference.yaml'),
    }
    for path in files.values():
        if not Path(path).is_file():
            raise CliError(f'no such parameter file: {path}')
    mode = _mode(files['plant'], args.mode)
    rate = _plant_rate(files['plant'])
    if args.duration is not None and not args.duration > 0:
        raise CliError('--duration must be > 0')
    plant_params: dict[str, object] = {'mode': mode}
    if args.duration is not None:
        plant_params['duration'] = float(args.duration)
    overrides = {
        'plant': plant_params,
        'controller': {'control_period': 1.0 / rate, 'wait_for_reference': mode == 'lockstep'},
        'reference': {},
    }
    modules = {'plant': 'rov_sim.plant_node', 'controller': 'rov_control.nodes.controller_node',
               'reference': 'rov_control.nodes.reference_node'}
    if args.record is not None:
        if importlib.util.find_spec('rov_control.nodes.recorder_node') is None:
            raise CliError('--record: the recorder node is not available in this version')
        modules['recorder'] = 'rov_control.nodes.recorder_node'
        files['recorder'] = args.recorder_params
        overrides['recorder'] = {'output': str(Path(args.record).resolve())} if args.record \
            else {}
    from rov_control.nodes.param_files import check_parameter_file
    for name in ('plant', 'controller', 'reference'):   # one line and status 2, not a dead node
        check_parameter_file(name, files[name], overrides[name])
    env = bringup.ros_environment(domain_id=args.domain_id)
    graph = bringup.NodeGraph(env=env, cwd=Path.cwd())
    graph.forward_signals()
    status = 0
    try:
        for name in ('reference', 'controller', 'recorder', 'plant'):   # plant last: it drives
            if name not in modules:
                continue
            argv = bringup.node_argv(modules[name], name=name, namespace=args.namespace or None,
                                     params_files=[files[name]] if files.get(name) else [],
                                     parameters=overrides[name])
            child = graph.start(name, argv)
            print(f'rov run: started {name} (pid {child.pid})', file=sys.stderr)
        plant = next(c for c in graph.children if c.name == 'plant')
        ended = graph.wait_any(None)
        code = ended.returncode() if ended is not None else 0
        if ended is plant and code == 0:
            print('rov run: the plant finished; stopping the others', file=sys.stderr)
        else:
            print(f'rov run: {ended.name if ended else "?"} exited with status {code}',
                  file=sys.stderr)
            status = 1
    except KeyboardInterrupt:
        print('rov run: interrupted; stopping every node', file=sys.stderr)
        status = 130
    finally:
        graph.restore_signals()
        codes = graph.shutdown(first=graph.received_signal or 2)
        print('rov run: exit status ' + ', '.join(f'{k}={v}' for k, v in codes.items()),
              file=sys.stderr)
    return status
