"""``rov evaluate BAG_DIR...``: tracking metrics per bag and DOF, as a table, JSON, CSV, figures.

    rov evaluate study/bags/* [--json] [--csv FILE] [--plot DIR] [--final-window S]
                 [--tau-limit N ...] [--namespace NS] [--topic-odom NAME] ...

Topic names are resolved as ROS resolves them (:mod:`rov_control.bag.names`): a relative name
(the defaults: ``odom``, ``controller/error``, ...) in ``--namespace``, or, without it, in the
only namespace of each bag that has ``controller/error`` or ``odom`` + ``reference``; an
absolute name (``/rov1/odom``) as given.

Metrics (see :mod:`rov_control.analysis.evaluation.metrics`): RMS, max and final-window |dx| and
|dv|, mean |tau| and integral tau^2 dt, time share in saturation (with ``--tau-limit``), the final
adaptive estimates and their drift rate.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
import sys
from typing import Sequence, TYPE_CHECKING

if TYPE_CHECKING:
    from rov_control.analysis.evaluation.metrics import RunMetrics

UNITS = {'yaw': ('rad', 'rad/s', 'N m')}
LINEAR_UNITS = ('m', 'm/s', 'N')


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'evaluate', help="tracking metrics and the paper's figures from bags",
        description='Evaluate bags (from rov simulate, the recorder, or any rosbag2 MCAP bag '
        'with these message types): per bag and DOF, RMS / max / final-window |dx| and |dv|, '
        'mean |tau|, integral of tau^2, saturation share, final estimates and their drift.')
    p.add_argument('bags', type=Path, nargs='+', metavar='BAG_DIR', help='bag directories')
    p.add_argument('--json', action='store_true', help='print JSON instead of the table')
    p.add_argument('--csv', type=Path, metavar='FILE', help='also write one CSV row per DOF')
    p.add_argument('--plot', type=Path, metavar='DIR', help='write the figures (PNG) here')
    p.add_argument('--final-window', type=float, default=60.0, metavar='S',
                   help='length of the final window [s] (default 60)')
    p.add_argument('--tau-limit', type=float, nargs='+', metavar='N',
                   help='thrust limits per DOF [N | N m] for the saturation share')
    p.add_argument('--dofs', nargs='+', metavar='NAME',
                   help='DOF names when the bag does not say (default: from the bag)')
    p.add_argument('--namespace', metavar='NS',
                   help='namespace of the relative topic names (rov1, or / for the root; '
                   'default: the only namespace of each bag that has the topics needed)')
    for key, default in (('odom', 'odom'), ('cmd-wrench', 'cmd_wrench'),
                         ('error', 'controller/error'), ('estimates', 'controller/estimates'),
                         ('reference', 'reference')):
        p.add_argument(f'--topic-{key}', default=default, metavar='NAME',
                       help=f'topic name, relative or absolute (default {default})')
    p.set_defaults(func=run)


def format_table(metrics: Sequence[RunMetrics]) -> str:
    """A fixed-width table: one line per bag and DOF (units in the header per DOF kind)."""
    head = (f'{"bag":<14}{"law":<6}{"dof":<7}{"rms|dx|":>10}{"max|dx|":>10}{"fin|dx|":>10}'
            f'{"rms|dv|":>10}{"max|dv|":>10}{"fin|dv|":>10}{"mean|tau|":>11}'
            f'{"int tau2":>11}{"sat":>6} {"m^":>10}{"dQ^":>10}{"dL^":>10}{"b^":>10}'
            f'{"max drift":>10}')
    lines = [head, '-' * len(head)]
    for m in metrics:
        for j, name in enumerate(m.dof_names):
            sat = f'{m.saturation[j]:6.1%}' if m.saturation is not None else f'{"-":>6}'
            if m.final_psi is not None and m.psi_drift is not None and m.laws[j] in (
                    'ael', 'anl', 'eanl', ''):
                est = ''.join(f' {v:9.4g}' for v in m.final_psi[j])
                drift = f'{abs(m.psi_drift[j]).max():10.2e}'
            else:
                est, drift = f'{"":40}', f'{"":10}'
            lines.append(
                f'{m.label[:13]:<14}{m.laws[j][:5]:<6}{name:<7}{m.rms_dx[j]:10.3e}'
                f'{m.max_dx[j]:10.3e}{m.final_rms_dx[j]:10.3e}{m.rms_dv[j]:10.3e}'
                f'{m.max_dv[j]:10.3e}{m.final_rms_dv[j]:10.3e}{m.mean_abs_tau[j]:11.4g}'
                f'{m.int_tau2[j]:11.4g}{sat} {est}{drift}'.rstrip())
    lines.append('units: dx [m | rad], dv [m/s | rad/s], tau [N | N m], int tau2 [N^2 s | '
                 '(N m)^2 s]; fin = RMS over the final window; estimates [m, d_Q, d_L, b] in '
                 'Table 3 units, drift [unit/s] over the final window')
    return '\n'.join(lines)


def write_csv(metrics: Sequence[RunMetrics], path: Path) -> None:
    rows = [row for m in metrics for row in m.rows()]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='', encoding='utf-8') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: '' if v is None else v for k, v in row.items()})


def run(args: argparse.Namespace) -> int:
    from rov_control.cli.errors import CliError
    from rov_control.analysis.evaluation import evaluate_run, load_runs, TopicNames
    from rov_control.analysis.evaluation.loading import DOF_NAMES

    if not args.final_window > 0:
        raise CliError(f'--final-window must be > 0 s (got {args.final_window})')
    if args.dofs and any(d not in DOF_NAMES for d in args.dofs):
        raise CliError(f'--dofs: names must be drawn from {list(DOF_NAMES)}')
    topics = TopicNames(odom=args.topic_odom, cmd_wrench=args.topic_cmd_wrench,
                        error=args.topic_error, estimates=args.topic_estimates,
                        reference=args.topic_reference)
    runs = load_runs(args.bags, topics=topics, namespace=args.namespace,
                     dof_names=args.dofs)
    metrics = [evaluate_run(r, final_window=args.final_window, tau_limits=args.tau_limit)
               for r in runs]
    figures: list[Path] = []
    if args.plot:
        from rov_control.analysis.evaluation.plots import write_figures
        figures = write_figures(runs, args.plot)
    if args.csv:
        write_csv(metrics, args.csv)
    if args.json:
        doc = {'bags': [m.as_dict() for m in metrics],
               'figures': [str(f) for f in figures]}
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write('\n')
    else:
        print(format_table(metrics))
        if args.csv:
            print(f'wrote {args.csv}')
        if figures:
            print(f'wrote {len(figures)} figures to {args.plot}')
    return 0
