"""Launch the simulated JHU ROV graph on a ROS 2 install: plant, controller, reference, recorder.

    ros2 launch rov_control sim.launch.py namespace:=rov1 mode:=lockstep record:=true

Arguments: ``namespace`` (default: none), ``mode`` (realtime | lockstep), ``plant_params``,
``controller_params``, ``reference_params`` (default: the YAML files in the package's share
dir), ``record`` (start the recorder, default false) and ``bag`` (its output directory). In
lockstep the controller waits for the reference (``wait_for_reference``), so the run starts on
it. With ``record:=true`` the recorder takes ``config/recorder.yaml`` (its topic types, so it
subscribes before the publishers exist); in lockstep it logs in simulated time and the plant
publishes step 0 only once the recorder's subscription to odom and /clock is matched, so the bag
starts at t = 0 whatever order the processes come up in. ``view:=true`` also starts the ``view``
node (the graph on the Foxglove WebSocket protocol, ``view_port`` default 8765, ``view_host``
default 127.0.0.1: this machine only); in lockstep it subscribes to odom and /clock at once and
the plant's first step waits for it too. Without a ROS install, ``rov run`` starts the same
graph (``rov run --view``).

``vehicle_file:=config/vehicles/bluerov2_heavy.yaml`` runs the coupled 6-DOF vehicle instead
(``rov run --vehicle-file``): plant, controller and reference get their parameters from the
vehicle scenario ``vehicle_scenario`` (default ``config/scenarios/bluerov2_heavy.yaml``) with
that vehicle (:func:`rov_control.cli.run_vehicle.scenario_parameters`), made when the launch
runs, in an OpaqueFunction; the recorder also records thrusters/setpoint and thrusters/thrust.
The controller's and the reference's files are not read then (they are the JHU ROV's four
DOFs); the plant's is, for what the scenario does not set (frames, timeouts).
"""

from __future__ import annotations

import os
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch import LaunchContext
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def _flag(text: str) -> bool:
    return text.strip().lower() in ('true', '1', 'yes')


def vehicle_nodes(context: LaunchContext, *args: object, **kwargs: object) -> list[Node]:
    """The coupled vehicle's nodes of ``vehicle_file:=FILE`` (none without it)."""
    def value(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    if not value('vehicle_file'):
        return []
    from rov_control.batch.scenario import ros_parameters
    from rov_control.cli import run_support, run_vehicle
    from rov_control.core.yaml_io import load_yaml_file

    mode, namespace = value('mode'), value('namespace')
    lockstep, record, view = mode == 'lockstep', _flag(value('record')), _flag(value('view'))
    params = run_vehicle.scenario_parameters(value('vehicle_file'),
                                             value('vehicle_scenario') or None, mode)
    reliability = run_support.loop_reliability(mode)
    plant = {**params['plant'], **run_support.plant_parameters(mode),
             'lockstep_wait_odom': 1 + int(record) + int(view and lockstep),
             'lockstep_wait_clock': 2 * int(record) + int(view and lockstep)}
    controller = {**params['controller'], **run_support.controller_parameters(mode)}
    nodes = [
        Node(package='rov_control', executable='reference', name='reference',
             namespace=namespace, output='screen', parameters=[params['reference']]),
        Node(package='rov_control', executable='controller', name='controller',
             namespace=namespace, output='screen', parameters=[controller]),
    ]
    if record:
        recorder_file = os.path.join(get_package_share_directory('rov_control'), 'config',
                                     'recorder.yaml')
        topics = run_vehicle.recorder_overrides(
            ros_parameters(load_yaml_file(Path(recorder_file))) or {})
        nodes.append(Node(package='rov_control', executable='recorder', name='recorder',
                          namespace=namespace, output='screen',
                          parameters=[recorder_file, {
                              **topics, 'output': value('bag'), 'use_sim_time': lockstep,
                              'topic_types_reliability': reliability}]))
    nodes.append(Node(package='rov_control', executable='plant', name='plant',
                      namespace=namespace, output='screen',
                      parameters=[value('plant_params'), plant]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory('rov_control'), 'config')
    namespace = LaunchConfiguration('namespace')
    mode = LaunchConfiguration('mode')
    lockstep = PythonExpression(["'", mode, "' == 'lockstep'"])
    record = LaunchConfiguration('record')
    # the loop's publishers: reliable in lockstep, best effort in realtime (run_support)
    reliability = PythonExpression(["'reliable' if ", lockstep, " else 'best_effort'"])
    recording = PythonExpression(["'", record, "'.lower() in ('true', '1', 'yes')"])
    viewing = PythonExpression(["'", LaunchConfiguration('view'),
                                "'.lower() in ('true', '1', 'yes')"])
    # the JHU ROV's nodes, unless a vehicle file is given (then vehicle_nodes starts its own)
    jhu = PythonExpression(["'", LaunchConfiguration('vehicle_file'), "' == ''"])
    # lockstep: step 0 waits for the controller, and for the recorder when there is one
    # (and for the viewer's subscription in lockstep)
    odom_subscribers = PythonExpression(['(2 if ', recording, ' else 1) + (1 if ', viewing,
                                         ' and ', lockstep, ' else 0)'])
    # the recorder's recording subscription and its use_sim_time clock subscription
    clock_subscribers = PythonExpression(['(2 if ', recording, ' else 0) + (1 if ', viewing,
                                          ' and ', lockstep, ' else 0)'])
    arguments = [
        DeclareLaunchArgument('namespace', default_value='', description='vehicle namespace'),
        DeclareLaunchArgument('mode', default_value='realtime',
                              choices=['realtime', 'lockstep'], description='plant mode'),
        DeclareLaunchArgument('plant_params', default_value=os.path.join(config, 'jhu_rov.yaml')),
        DeclareLaunchArgument('controller_params',
                              default_value=os.path.join(config, 'controller.yaml')),
        DeclareLaunchArgument('reference_params',
                              default_value=os.path.join(config, 'reference.yaml')),
        DeclareLaunchArgument('record', default_value='false', description='start the recorder'),
        DeclareLaunchArgument('bag', default_value='', description='recorder output directory'),
        DeclareLaunchArgument('view', default_value='false',
                              description='serve the graph live to Foxglove (WebSocket)'),
        DeclareLaunchArgument('view_port', default_value='8765'),
        DeclareLaunchArgument('view_host', default_value='127.0.0.1',
                              description='address to bind (127.0.0.1: this machine only)'),
        DeclareLaunchArgument('vehicle_file', default_value='',
                              description='a 6-DOF vehicle file (config/vehicles/'
                              'bluerov2_heavy.yaml): the coupled vehicle instead of the JHU ROV'),
        DeclareLaunchArgument('vehicle_scenario',
                              default_value=os.path.join(config, 'scenarios',
                                                         'bluerov2_heavy.yaml'),
                              description='with vehicle_file: the vehicle scenario of the '
                              'controller, reference and initial state'),
    ]
    nodes = [
        Node(package='rov_control', executable='reference', name='reference',
             namespace=namespace, output='screen', condition=IfCondition(jhu),
             parameters=[LaunchConfiguration('reference_params')]),
        Node(package='rov_control', executable='controller', name='controller',
             namespace=namespace, output='screen', condition=IfCondition(jhu),
             parameters=[LaunchConfiguration('controller_params'),
                         {'wait_for_reference': lockstep, 'reliability': reliability}]),
        Node(package='rov_control', executable='recorder', name='recorder',
             namespace=namespace, output='screen',
             condition=IfCondition(PythonExpression([recording, ' and ', jhu])),
             parameters=[os.path.join(config, 'recorder.yaml'),
                         {'output': LaunchConfiguration('bag'), 'use_sim_time': lockstep,
                          'topic_types_reliability': reliability}]),
        Node(package='rov_control', executable='view', name='view', namespace=namespace,
             output='screen', condition=IfCondition(LaunchConfiguration('view')),
             parameters=[os.path.join(config, 'foxglove', 'view.yaml'),
                         {'host': LaunchConfiguration('view_host'),
                          'port': ParameterValue(LaunchConfiguration('view_port'), value_type=int),
                          'subscribe': PythonExpression([
                              "['odom', '/clock'] if ", lockstep, " else ['']"])}]),
        Node(package='rov_control', executable='plant', name='plant', namespace=namespace,
             output='screen', condition=IfCondition(jhu),
             parameters=[LaunchConfiguration('plant_params'),
                         {'mode': mode, 'reliability': reliability,
                          'lockstep_wait_odom': odom_subscribers,
                          'lockstep_wait_clock': clock_subscribers}]),
    ]
    return LaunchDescription(arguments + nodes + [OpaqueFunction(function=vehicle_nodes)])
