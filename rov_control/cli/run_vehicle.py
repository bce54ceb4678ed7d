"""``rov run --vehicle-file FILE``: the coupled 6-DOF vehicle over ROS (issue 26).

The plant and the controller get ``vehicle_file`` (:mod:`rov_control.ros.vehicle_params`);
what else they need, and the reference, comes from a vehicle scenario
(``--vehicle-scenario``, default ``config/scenarios/bluerov2_heavy.yaml``) with its vehicle
replaced by FILE (so the laws' model, the vehicle's own diagonal terms, is FILE's): the six
DOFs' laws (the first run of its sweep) and gains, the allocation and the failed thrusters,
the initial state, and its reference track, which the reference node publishes as
:func:`rov_control.ros.bringup.vehicle_node_parameters` gives it (the same parameters make a
lockstep run equal the offline ``rov simulate``). ``--controller-params`` and
``--reference-params`` files, if given, are read after those and win; the plant's shared
settings (frames, timeouts) come from ``--plant-params`` (default ``config/jhu_rov.yaml``:
its per-DOF values are not used by the vehicle). The flag is not ``--vehicle``: argparse
would take that for an abbreviation of the fleet's ``--vehicles N``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rov_control.batch.scenario import ScenarioError
from rov_control.batch.vehicle_scenario import vehicle_scenarios_from_document
from rov_control.cli.errors import CliError
from rov_control.core.paths import config_file
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.config_values import ConfigError

THRUSTER_TOPICS = {'thrusters/setpoint': 'sensor_msgs/msg/JointState',
                   'thrusters/thrust': 'sensor_msgs/msg/JointState'}
"""What the vehicle adds to the recorded topics (one message per lockstep step each)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--vehicle-file', type=Path, default=None, metavar='FILE',
                        help='run the coupled 6-DOF vehicle of this vehicle file (config/'
                        'vehicles/bluerov2_heavy.yaml) instead of the JHU ROV')
    parser.add_argument('--vehicle-scenario', type=Path, default=None, metavar='SCENARIO',
                        help='with --vehicle-file: the vehicle scenario that gives the '
                        'controller, reference and initial state (default config/scenarios/'
                        'bluerov2_heavy.yaml)')


def check_arguments(args: argparse.Namespace) -> None:
    """The one-line errors (exit 2) of the vehicle options."""
    if args.vehicle_file is None:
        if args.vehicle_scenario is not None:
            raise CliError('--vehicle-scenario needs --vehicle-file FILE')
        return
    if args.vehicles is not None:
        raise CliError('--vehicle-file runs one coupled vehicle; it cannot be combined with '
                       'the fleet of --vehicles N')
    if not args.vehicle_file.is_file():
        raise CliError(f'--vehicle-file: no such file: {args.vehicle_file}')


def vehicle_parameters(args: argparse.Namespace, mode: str) -> dict[str, dict[str, Any]]:
    """The plant's, controller's and reference's parameters of the run (the scenario's, with
    the vehicle FILE); the plant runs until ``--duration`` or Ctrl-C, not the scenario's."""
    return scenario_parameters(args.vehicle_file, args.vehicle_scenario, mode)


def scenario_parameters(vehicle_file: str | Path, scenario: str | Path | None,
                        mode: str) -> dict[str, dict[str, Any]]:
    """:func:`vehicle_parameters` of a vehicle file and a vehicle scenario (None: the
    default); also what ``sim.launch.py vehicle_file:=...`` starts."""
    from rov_control.ros.bringup import vehicle_node_parameters
    path = Path(scenario or config_file('scenarios/bluerov2_heavy.yaml'))
    try:
        doc = load_yaml_file(path)
        if not isinstance(doc, dict):
            raise ConfigError('<root>', 'must be a mapping')
        doc = {**doc, 'vehicle': str(Path(vehicle_file).resolve())}
        run = vehicle_scenarios_from_document(doc, base_dir=path.parent, name=path.stem)[0]
    except (ConfigError, ScenarioError) as error:
        raise CliError(f'{path}: {error}') from None
    params = vehicle_node_parameters(run, mode=mode)
    params['plant'].pop('duration')
    return params


def yield_to_files(own: dict[str, dict[str, Any]], files: dict[str, Path | None]
                   ) -> dict[str, dict[str, Any]]:
    """``own`` (the scenario's parameters per node) without the keys that the controller's or
    the reference's parameter file given sets: the nodes get ``own`` as ``-p`` values, which
    outrank a params file, and those files are to win (the plant's file gives only shared
    settings: the vehicle's values stay)."""
    from rov_control.batch.scenario import ros_parameters
    out = dict(own)
    for node in ('controller', 'reference'):
        given = files.get(node)
        if given is not None and node in own:
            try:
                keys = ros_parameters(load_yaml_file(Path(given))) or {}
            except ConfigError as error:
                raise CliError(f'{given}: {error}') from None
            out[node] = {k: v for k, v in own[node].items() if k not in keys}
    return out


def recorder_overrides(params: dict[str, Any]) -> dict[str, list[str]]:
    """The recorder's ``topics`` and ``topic_types`` of its parameters ``params`` (its file's)
    with the thrusters' topics added (relative names)."""
    from rov_control.ros.recording import DEFAULT_TOPICS
    topics = [str(t) for t in params.get('topics', DEFAULT_TOPICS)]
    types = [str(t) for t in params.get('topic_types') or []]
    typed = {t.split('=', 1)[0] for t in types}
    return {'topics': topics + [t for t in THRUSTER_TOPICS if t not in topics],
            'topic_types': types + [f'{t}={kind}' for t, kind in THRUSTER_TOPICS.items()
                                    if t not in typed]}
