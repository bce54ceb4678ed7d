"""``rov view``: serve the running graph's topics live to Foxglove (the ``view`` node, see
:mod:`rov_control.ros.view_node`), until Ctrl-C.

``rov run --view`` and ``rov replay BAG --view`` start the same node next to their graph, with
:func:`view_parameters`.
"""

from __future__ import annotations

import argparse
from typing import Any, Sequence

DEFAULT_PORT = 8765
DEFAULT_HOST = '127.0.0.1'
DEFAULT_MAX_RATE = 200.0
# the design's topics and the kinematics work's paths (vehicle and reference), advertised
# before their publishers exist: a client can subscribe before a lockstep run starts, and the
# paths fill in once they are published
TOPIC_TYPES = ('odom=nav_msgs/msg/Odometry', 'cmd_wrench=geometry_msgs/msg/WrenchStamped',
               'reference=trajectory_msgs/msg/MultiDOFJointTrajectory',
               'controller/error=sensor_msgs/msg/JointState',
               'controller/estimates=std_msgs/msg/Float64MultiArray',
               '/clock=rosgraph_msgs/msg/Clock', 'path=nav_msgs/msg/Path',
               'reference/path=nav_msgs/msg/Path')
# the coupled vehicle's thrusters (config/foxglove/bluerov2.json plots them; its cmd_wrench has
# the same type with all six components): advertised before a vehicle run publishes them
VEHICLE_TOPIC_TYPES = ('thrusters/setpoint=sensor_msgs/msg/JointState',
                       'thrusters/thrust=sensor_msgs/msg/JointState')
# subscribed by `rov run --view` in lockstep from the start until their first message: the
# plant's first step waits for these subscribers too, so a client sees the run from t = 0
LOCKSTEP_SUBSCRIBE = ('odom', '/clock')


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('view', help='serve the running graph live to Foxglove (WebSocket)',
                       description='Serve the topics of the running graph on the Foxglove '
                       'WebSocket protocol (ros2msg schemas, CDR as published, /clock as '
                       'the time) until Ctrl-C. Open it in Foxglove or Lichtblick: "Open '
                       'connection", Foxglove WebSocket, ws://HOST:PORT.')
    add_arguments(p)
    p.add_argument('--namespace', default='', help='serve this namespace (and the root '
                   'topics such as /clock; default: every topic)')
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID to use')
    p.add_argument('--thrusters', action='store_true',
                   help="advertise the coupled vehicle's thrusters/setpoint and "
                   'thrusters/thrust from the start (rov run --vehicle-file --view does); '
                   'without it they are served once published')
    p.set_defaults(func=run)


def add_arguments(p: argparse.ArgumentParser, prefix: str = '') -> None:
    """``--port`` and ``--host`` (``--view-port`` ... with ``prefix='view-'``)."""
    p.add_argument(f'--{prefix}port', type=int, default=DEFAULT_PORT,
                   help=f'TCP port [{DEFAULT_PORT}] (0: any free one, logged)')
    p.add_argument(f'--{prefix}host', default=DEFAULT_HOST,
                   help=f'address to bind [{DEFAULT_HOST}: this machine only; 0.0.0.0 opens '
                   'it to the network]')
    p.add_argument(f'--{prefix}max-rate', type=float, default=DEFAULT_MAX_RATE, metavar='HZ',
                   help=f'messages per topic and second forwarded at most [{DEFAULT_MAX_RATE:g}]'
                   ' (a lockstep run is decimated for watching; 0: every message)')


def view_parameters(host: str, port: int, max_rate: float = DEFAULT_MAX_RATE, *,
                    lockstep: bool = False, vehicle: bool = False) -> dict[str, Any]:
    """The ``view`` node's parameters for ``rov run``/``rov replay``/``rov view``
    (``vehicle``: the coupled vehicle's thruster topics advertised too)."""
    types = list(TOPIC_TYPES) + (list(VEHICLE_TOPIC_TYPES) if vehicle else [])
    params: dict[str, Any] = {'host': host, 'port': int(port), 'max_rate': float(max_rate),
                              'topic_types': types}
    if lockstep:
        params['subscribe'] = list(LOCKSTEP_SUBSCRIBE)
    return params


def with_topic_types(topic_types: Sequence[str], extra: dict[str, str]) -> list[str]:
    """``topic_types`` (``NAME=pkg/msg/Type``) and the ``extra`` names (name -> type) not
    among them yet."""
    named = {entry.partition('=')[0] for entry in topic_types}
    return list(topic_types) + [f'{name}={msgtype}' for name, msgtype in extra.items()
                                if name not in named]


def node_arguments(namespace: str, params: dict[str, Any]) -> list[str]:
    """``--ros-args`` of the view node."""
    from rov_control.ros.bringup import yaml_value

    argv = ['--ros-args', '-r', '__node:=view']
    if namespace.strip('/'):
        argv += ['-r', f'__ns:=/{namespace.strip("/")}']
    for key, value in params.items():
        argv += ['-p', f'{key}:={yaml_value(value)}']
    return argv


def run(args: argparse.Namespace) -> int:
    import os

    from rov_control.cli.errors import CliError
    from rov_control.ros import bringup, process

    if not 0 <= args.port <= 65535:
        raise CliError('--port must be in 0..65535')
    env = bringup.ros_environment(domain_id=args.domain_id)
    os.environ.update({k: v for k, v in env.items() if k != 'PYTHONPATH'})
    process.install()       # SIGINT/SIGTERM request a stop for the rest of the process
    from rov_control.ros.view_node import main as view_main
    return view_main(['rov'] + node_arguments(args.namespace, view_parameters(
        args.host, args.port, args.max_rate, vehicle=args.thrusters)))
