"""Launch a fleet of simulated JHU ROVs on a ROS 2 install: N vehicles, one recorder for all.

    ros2 launch rov_control fleet.launch.py vehicles:=4 mode:=lockstep record:=true

The graph ``rov run --vehicles N`` starts (:mod:`rov_control.cli.fleet`, which also says why):
vehicle k is plant, controller and reference in the namespace ``/<namespace>k`` (``namespace``
default ``rov``: /rov1 .. /rovN), all with the same parameter files, and every node of vehicle k
has ``/clock`` remapped to ``/<namespace>k/clock`` (each lockstep plant owns its vehicle's time;
one shared /clock would jump between N unrelated clocks). ``record:=true`` adds one recorder in
the root namespace that records every vehicle's topics (``config/recorder.yaml``'s list per
vehicle, its clock instead of /clock) into ``bag`` and logs receipt (wall-clock) time.

Arguments: ``vehicles`` (N >= 1), ``namespace`` (the prefix), ``mode`` (realtime | lockstep),
``duration`` (simulated s; 0: until stopped), ``layout`` (``fleet``: every vehicle in one
``fleet_host`` process, one executor, the default in realtime; ``vehicle``: one ``fleet_host``
per vehicle, the default in lockstep; ``node``: one process per node, as sim.launch.py starts
them), ``plant_params``, ``controller_params``, ``reference_params``
(default: the package's config files), ``record`` and ``bag``. In lockstep each controller waits
for its reference and each plant's step 0 for its controller's and the recorder's
subscriptions; the ``fleet_host`` also starts its plants only once the recorder is matched with
the controllers. The number of vehicles decides how many nodes there are, so the nodes are made
when the launch runs, in an OpaqueFunction, from the arguments' values.
"""

from __future__ import annotations

import os
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _flag(text: str) -> bool:
    return text.strip().lower() in ('true', '1', 'yes')


def fleet_nodes(context: LaunchContext, *args: object, **kwargs: object) -> list[Node]:
    """The nodes of ``vehicles:=N`` (the launch arguments' values are known here)."""
    from rov_control.cli import fleet, run_support

    def value(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    try:
        count = int(value('vehicles'))
        duration = float(value('duration') or 0.0)
    except ValueError:
        raise RuntimeError('vehicles must be an integer and duration a number') from None
    if count < 1 or duration < 0:
        raise RuntimeError(f'vehicles must be >= 1 and duration >= 0 (got {count}, {duration})')
    mode, layout = value('mode'), value('layout')
    config = os.path.join(get_package_share_directory('rov_control'), 'config')
    files = {name: Path(value(f'{name}_params'))
             for name in ('plant', 'controller', 'reference')}
    names = fleet.namespaces(value('namespace'), count)
    nodes: list[Node] = []
    recorded: list[str] = []
    if _flag(value('record')):
        recorder_file = os.path.join(config, 'recorder.yaml')
        recorded, types, watched = fleet.recorder_plan(Path(recorder_file), names)
        nodes.append(Node(package='rov_control', executable='recorder', name='recorder',
                          output='screen', parameters=[
                              recorder_file, {'output': value('bag'), 'topics': recorded,
                                              'topic_types': types, 'nodes': watched,
                                              'use_sim_time': False,
                                              'qos_depth': fleet.RECORDED_DEPTH,
                                              'topic_types_reliability':
                                                  run_support.loop_reliability(mode)}]))
    plant = {**run_support.plant_parameters(mode), 'duration': duration}
    controller = run_support.controller_parameters(mode)
    per_vehicle = {ns: fleet.vehicle_parameters(ns, plant, recorded, mode) for ns in names}
    layout = layout or fleet.default_layout(mode)
    if layout != 'node':
        for group in fleet.groups(names, layout, None):
            spec = fleet.host_spec(group, files, controller, per_vehicle, recorded, 120.0)
            nodes.append(Node(package='rov_control', executable='fleet_host', output='screen',
                              arguments=['--spec', spec]))
        return nodes
    for ns in names:
        for name, overrides in (('reference', {}), ('controller', controller),
                                ('plant', per_vehicle[ns])):
            nodes.append(Node(package='rov_control', executable=name, name=name, namespace=ns,
                              output='screen', remappings=[('/clock', f'{ns}/clock')],
                              parameters=[str(files[name]), dict(overrides)]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory('rov_control'), 'config')
    arguments = [
        DeclareLaunchArgument('vehicles', default_value='2', description='number of vehicles'),
        DeclareLaunchArgument('namespace', default_value='rov',
                              description='namespace prefix: /<namespace>1 .. /<namespace>N'),
        DeclareLaunchArgument('mode', default_value='realtime',
                              choices=['realtime', 'lockstep'], description='plant mode'),
        DeclareLaunchArgument('duration', default_value='0',
                              description='simulated seconds to run (0: until stopped)'),
        DeclareLaunchArgument('layout', default_value='', choices=['', 'fleet', 'vehicle', 'node'],
                              description='one process for the fleet, one per vehicle or one '
                              'per node (default: fleet in realtime, vehicle in lockstep)'),
        DeclareLaunchArgument('plant_params', default_value=os.path.join(config, 'jhu_rov.yaml')),
        DeclareLaunchArgument('controller_params',
                              default_value=os.path.join(config, 'controller.yaml')),
        DeclareLaunchArgument('reference_params',
                              default_value=os.path.join(config, 'reference.yaml')),
        DeclareLaunchArgument('record', default_value='false',
                              description='start one recorder for the fleet'),
        DeclareLaunchArgument('bag', default_value='', description='recorder output directory'),
    ]
    return LaunchDescription(arguments + [OpaqueFunction(function=fleet_nodes)])
