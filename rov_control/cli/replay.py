"""``rov replay BAG_DIR``: publish a bag's topics again with their recorded timing (the
``replay`` node, see :mod:`rov_control.ros.replay_node`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('replay', help='re-publish a bag with its recorded timing (ROS)',
                       description='Publish the topics of BAG_DIR (raw CDR, in log-time order) '
                       'at their recorded times, scaled by --rate. Ends at the end of the bag '
                       '(unless --loop) or on Ctrl-C.')
    p.add_argument('bag', type=Path, help='rosbag2 MCAP bag directory (or .mcap file)')
    p.add_argument('--rate', type=float, default=1.0, help='playback rate [1.0]')
    p.add_argument('--start', type=float, default=0.0, metavar='S',
                   help='start S seconds into the bag [0]')
    p.add_argument('--loop', action='store_true', help='start again at the end')
    p.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                   help='replay only these topics (relative names in --namespace)')
    p.add_argument('--namespace', metavar='NS',
                   help='namespace of relative names in --topics/--remap (rov1, or / for the '
                   'root; default: the only namespace of the bag that has them)')
    p.add_argument('--remap', action='append', default=[], metavar='OLD:=NEW',
                   help='publish bag topic OLD as NEW (OLD ending in / renames a namespace)')
    p.add_argument('--clock', type=float, nargs='?', const=100.0, default=0.0, metavar='HZ',
                   help='publish /clock with the bag time (default 100 Hz) for use_sim_time')
    p.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                   help='first wait until every topic has N subscribers')
    p.add_argument('--delay', type=float, default=0.0, help='wait this long first [s]')
    p.add_argument('--node-name', default='replay')
    p.set_defaults(func=run)


def node_arguments(args: argparse.Namespace) -> list[str]:
    """The ``--ros-args`` of the replay node for the parsed options."""
    from rov_control.ros.bringup import yaml_value

    params = {'bag': str(args.bag), 'rate': float(args.rate), 'start': float(args.start),
              'loop': bool(args.loop), 'clock': float(args.clock),
              'wait_for_subscribers': int(args.wait_for_subscribers),
              'delay': float(args.delay)}
    if args.topics:
        params['topics'] = list(args.topics)
    if args.remap:
        params['remap'] = list(args.remap)
    if args.namespace is not None:
        params['namespace'] = args.namespace or '/'
    argv = ['--ros-args', '-r', f'__node:={args.node_name}']
    for key, value in params.items():
        argv += ['-p', f'{key}:={yaml_value(value)}']
    return argv


def run(args: argparse.Namespace) -> int:
    from rov_control.ros import recording as rec

    options = rec.ReplayOptions(rate=args.rate, start=args.start, clock=args.clock,
                                topics=tuple(args.topics), remap=rec.parse_remaps(args.remap),
                                namespace=args.namespace)  # one-line errors before ROS starts
    if not args.bag.exists():
        raise FileNotFoundError(f'{args.bag}: no such bag')
    from rov_control.bag import BagReader
    with BagReader(args.bag) as reader:
        options.plan(reader.topics)         # topic names resolved in the bag, before ROS too
    from rov_control.ros import process
    from rov_control.ros.replay_node import main as replay_main
    process.install()       # SIGINT/SIGTERM request a stop for the rest of the process
    return replay_main(['rov'] + node_arguments(args))
