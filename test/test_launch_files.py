"""The launch files, run without a ROS install: ``launch`` and ``launch_ros`` are not on PyPI,
so this test puts small stand-ins of the parts of their API the files use into sys.modules
(with the real signatures' keyword names, so a misspelt argument fails), runs
``generate_launch_description()`` and, for fleet.launch.py, its OpaqueFunction with the
arguments' values, and checks the nodes it would start."""

from __future__ import annotations

import importlib.util
from pathlib import Path
import sys
import types
from typing import Any, Callable, Iterator

import pytest

from rov_control.ros.fleet_host import parse_spec

ROOT = Path(__file__).resolve().parents[1]


class Recorded:
    """An action or substitution as constructed: its class name and arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


class LaunchDescription(Recorded):
    def __init__(self, initial_entities: list[Any] | None = None) -> None:
        super().__init__(initial_entities)
        self.entities = list(initial_entities or [])


class DeclareLaunchArgument(Recorded):
    def __init__(self, name: str, *, default_value: Any = None, description: str | None = None,
                 choices: list[str] | None = None) -> None:
        super().__init__(name, default_value=default_value, description=description,
                         choices=choices)
        self.name, self.default_value = name, default_value


class OpaqueFunction(Recorded):
    def __init__(self, *, function: Callable[..., Any], args: Any = None,
                 kwargs: Any = None) -> None:
        super().__init__(function=function, args=args, kwargs=kwargs)
        self.function = function


class LaunchContext:
    def __init__(self, values: dict[str, str]) -> None:
        self.launch_configurations = values


class LaunchConfiguration(Recorded):
    def __init__(self, variable_name: str, *, default: Any = None) -> None:
        super().__init__(variable_name, default=default)
        self.name = variable_name

    def perform(self, context: LaunchContext) -> str:
        return context.launch_configurations[self.name]


class Node(Recorded):
    def __init__(self, *, executable: str, package: str | None = None, name: str | None = None,
                 namespace: Any = None, exec_name: str | None = None, parameters: Any = None,
                 remappings: Any = None, ros_arguments: Any = None, arguments: Any = None,
                 output: str | None = None, condition: Any = None, **more: Any) -> None:
        super().__init__(executable=executable, package=package, name=name,
                         namespace=namespace, parameters=parameters, remappings=remappings,
                         arguments=arguments, output=output, condition=condition)
        assert not more, f'not an argument of launch_ros Node here: {sorted(more)}'
        self.__dict__.update(self.kwargs)


@pytest.fixture
def launch_api(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    modules = {
        'launch': {'LaunchDescription': LaunchDescription, 'LaunchContext': LaunchContext},
        'launch.actions': {'DeclareLaunchArgument': DeclareLaunchArgument,
                           'OpaqueFunction': OpaqueFunction},
        'launch.conditions': {'IfCondition': Recorded},
        'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration,
                                 'PythonExpression': Recorded},
        'launch_ros': {}, 'launch_ros.actions': {'Node': Node},
        'launch_ros.parameter_descriptions': {'ParameterValue': Recorded},
        'ament_index_python': {},
        'ament_index_python.packages': {'get_package_share_directory': lambda name: str(ROOT)},
    }
    for name, attributes in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        monkeypatch.setitem(sys.modules, name, module)
    yield


def load(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name.replace('.', '_'), ROOT / 'launch' / name)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fleet_launch(**values: str) -> list[Node]:
    """The nodes fleet.launch.py starts with ``values`` over its declared defaults."""
    description = load('fleet.launch.py').generate_launch_description()
    declared = {e.name: e.default_value for e in description.entities
                if isinstance(e, DeclareLaunchArgument)}
    assert set(values) <= set(declared), set(values) - set(declared)
    opaque = [e for e in description.entities if isinstance(e, OpaqueFunction)]
    assert len(opaque) == 1
    return opaque[0].function(LaunchContext({**declared, **values}))


def test_sim_launch_builds(launch_api: None) -> None:
    description = load('sim.launch.py').generate_launch_description()
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert [n.executable for n in nodes] == ['reference', 'controller', 'recorder', 'view',
                                             'plant']


def sim_vehicle_launch(**values: str) -> tuple[list[Node], list[Node]]:
    """(the static nodes, the OpaqueFunction's nodes) of sim.launch.py with ``values`` over
    its declared defaults."""
    description = load('sim.launch.py').generate_launch_description()
    declared = {e.name: e.default_value for e in description.entities
                if isinstance(e, DeclareLaunchArgument)}
    assert set(values) <= set(declared), set(values) - set(declared)
    opaque = [e for e in description.entities if isinstance(e, OpaqueFunction)]
    assert len(opaque) == 1
    static = [e for e in description.entities if isinstance(e, Node)]
    return static, opaque[0].function(LaunchContext({**declared, **values}))


def test_sim_launch_without_a_vehicle_file_is_the_jhu_rov(launch_api: None) -> None:
    static, vehicle = sim_vehicle_launch(mode='lockstep', record='true')
    assert vehicle == []
    plant = next(n for n in static if n.executable == 'plant')
    assert plant.condition is not None         # the JHU nodes yield to a vehicle file
    assert plant.parameters[1]['mode'].name == 'mode'


def test_sim_launch_with_a_vehicle_file(launch_api: None) -> None:
    """``vehicle_file:=`` starts the coupled vehicle's reference, controller, recorder and
    plant with the scenario's parameters; the recorder takes the thrusters' topics."""
    vehicle_file = str(ROOT / 'config' / 'vehicles' / 'bluerov2_heavy.yaml')
    _, nodes = sim_vehicle_launch(vehicle_file=vehicle_file, mode='lockstep', record='true',
                                  namespace='rov1')
    assert [n.executable for n in nodes] == ['reference', 'controller', 'recorder', 'plant']
    assert all(n.namespace == 'rov1' for n in nodes)
    reference, controller, recorder, plant = (n.parameters[-1] for n in nodes)
    assert reference['type'] == 'sinusoid' and len(reference['amplitude']) == 4
    assert controller['vehicle_file'] == vehicle_file and len(controller['kp']) == 6
    assert controller['wait_for_reference'] is True and controller['odom_timeout'] == 0.0
    assert plant['vehicle_file'] == vehicle_file and plant['mode'] == 'lockstep'
    assert plant['lockstep_wait_odom'] == 2 and plant['lockstep_wait_clock'] == 2
    assert 'duration' not in plant
    assert Path(nodes[3].parameters[0]).is_file()       # the plant's shared settings
    assert {'thrusters/setpoint', 'thrusters/thrust'} <= set(recorder['topics'])
    assert 'thrusters/thrust=sensor_msgs/msg/JointState' in recorder['topic_types']
    assert 'odom=nav_msgs/msg/Odometry' in recorder['topic_types']
    _, realtime = sim_vehicle_launch(vehicle_file=vehicle_file)
    assert [n.executable for n in realtime] == ['reference', 'controller', 'plant']
    assert realtime[2].parameters[-1]['reliability'] == 'best_effort'


def test_fleet_launch_one_process_per_node(launch_api: None) -> None:
    nodes = fleet_launch(vehicles='3', layout='node', mode='lockstep', record='true',
                         duration='5')
    recorder, vehicles = nodes[0], nodes[1:]
    assert recorder.executable == 'recorder' and recorder.namespace is None
    params = recorder.parameters[1]
    assert params['use_sim_time'] is False
    assert '/rov3/clock' in params['topics'] and '/clock' not in params['topics']
    assert '/rov2/plant' in params['nodes']
    assert [(n.namespace, n.executable) for n in vehicles] == [
        (f'/rov{k}', name) for k in (1, 2, 3) for name in ('reference', 'controller', 'plant')]
    for node in vehicles:
        assert node.remappings == [('/clock', f'{node.namespace}/clock')]
        assert Path(node.parameters[0]).is_file()
    plant = vehicles[2].parameters[1]
    assert plant == {'mode': 'lockstep', 'duration': 5.0, 'lockstep_wait_odom': 2,
                     'lockstep_wait_clock': 1, 'history_depth': 10000,
                     'reliability': 'reliable'}
    assert params['qos_depth'] == 10000
    assert vehicles[1].parameters[1]['wait_for_reference'] is True
    assert vehicles[1].parameters[1]['reliability'] == 'reliable'


def test_fleet_launch_one_fleet_host(launch_api: None) -> None:
    nodes = fleet_launch(vehicles='4', namespace='auv')
    assert len(nodes) == 1 and nodes[0].executable == 'fleet_host'
    assert nodes[0].arguments[0] == '--spec'
    hosted, wait, _ = parse_spec(nodes[0].arguments[1])
    assert [(e['namespace'], e['kind']) for e in hosted] == [
        (f'/auv{k}', kind) for k in range(1, 5) for kind in ('reference', 'controller', 'plant')]
    assert all(f'/clock:={e["namespace"]}/clock' in e['args'] for e in hosted)
    assert wait == {f'/auv{k}/reference': 1 for k in range(1, 5)}     # no recorder


def test_a_realtime_fleet_of_eight_is_split_over_two_hosts(launch_api: None) -> None:
    """One fleet_host per four vehicles (at most one per CPU), each vehicle in one of them."""
    import os

    nodes = fleet_launch(vehicles='8')
    hosts = min(2, os.cpu_count() or 1)
    assert [n.executable for n in nodes] == ['fleet_host'] * hosts
    hosted = [e['namespace'] for n in nodes for e in parse_spec(n.arguments[1])[0]
              if e['kind'] == 'plant']
    assert sorted(hosted) == sorted(f'/rov{k}' for k in range(1, 9))


def test_fleet_launch_lockstep_one_process_per_vehicle(launch_api: None) -> None:
    nodes = fleet_launch(vehicles='3', mode='lockstep')
    assert [n.executable for n in nodes] == ['fleet_host'] * 3
    for k, node in enumerate(nodes, 1):
        hosted, _, _ = parse_spec(node.arguments[1])
        assert {e['namespace'] for e in hosted} == {f'/rov{k}'}


@pytest.mark.parametrize('vehicles', ['0', 'two'])
def test_fleet_launch_refuses_a_bad_count(launch_api: None, vehicles: str) -> None:
    with pytest.raises(RuntimeError, match='vehicles must be'):
        fleet_launch(vehicles=vehicles)


def test_ardusub_launch_starts_the_bridge_instead_of_the_plant(launch_api: None) -> None:
    description = load('ardusub.launch.py').generate_launch_description()
    declared = {e.name: e.default_value for e in description.entities
                if isinstance(e, DeclareLaunchArgument)}
    assert declared['connection'] == 'udpin:0.0.0.0:14550'
    for key in ('controller_params', 'reference_params', 'autopilot_params'):
        assert Path(declared[key]).is_file(), declared[key]
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert [n.executable for n in nodes] == ['reference', 'controller', 'autopilot']
    bridge = nodes[2].parameters[1]
    assert bridge['connection'].name == 'connection'
    assert nodes[1].parameters[1] == {'wait_for_reference': False, 'reliability': 'best_effort'}
