"""``rov study``: Section 4 (six laws and PID, four DOFs), or a track, over ROS or offline.

Writes ``<out>/report.md`` (scenario and gains, the claims of Section 4 and of the conclusion
with measured numbers and PASS/FAIL, ranking of the laws, ROS-vs-offline difference, figures),
``<out>/results.json``, ``<out>/figures/``, the bags (``<out>/bags/<law>`` from the ROS graphs,
``<out>/offline/<law>`` from the offline simulator), the per-law node parameter files and the
hosts' logs (``<out>/logs/host<k>.log``). Progress
goes to stderr. Ctrl-C or SIGTERM stops every process the study started, and leaves no ``<out>``
of this study: it is moved into place only once complete (:mod:`rov_control.core.outputs`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
from typing import Any

from rov_control.cli.errors import CliError
from rov_control.core.laws import LAW_KEYS
from rov_control.core.paths import config_file
from rov_sim.params import DOF_NAMES


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser('study', help='reproduce Section 4 over ROS (or offline) '
                                   'and write a report', description=__doc__.split('\n\n')[0])
    parser.add_argument('--offline', action='store_true',
                        help='use the offline simulator only (no ROS processes)')
    parser.add_argument('--out', type=Path, default=Path('study'),
                        help='output directory (default: ./study)')
    parser.add_argument('scenario_file', nargs='?', default=None, metavar='SCENARIO',
                        help='scenario file, or the name of one in config/scenarios (section4, '
                        'circle, survey, diagonal, bluerov2: the coupled BlueROV2 Heavy, '
                        'offline; default: section4)')
    parser.add_argument('--scenario', type=Path, default=None, help='the same, as an option')
    parser.add_argument('--duration', type=float, default=None,
                        help="simulated seconds per run (default: the scenario's)")
    parser.add_argument('--laws', nargs='+', choices=LAW_KEYS, default=None,
                        help="laws to run (default: the scenario's sweep)")
    parser.add_argument('--dofs', nargs='+', choices=DOF_NAMES, default=None,
                        help="DOFs to run (default: the scenario's)")
    parser.add_argument('--jobs', type=int, default=None,
                        help='processes that host the ROS vehicles, one law each, dealt out in '
                        'turn (default: min(2, CPUs))')
    parser.add_argument('--all-topics', action='store_true',
                        help='record odom and cmd_wrench too (the bags always hold '
                        'controller/error, controller/estimates and reference; ~25%% slower)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace the outputs of an earlier study in --out')
    parser.add_argument('--identification', type=Path, default=None, metavar='SCENARIO',
                        help='the coupled vehicle: the identification run of model (b) '
                        '(default config/scenarios/bluerov2_identification.yaml)')
    parser.add_argument('--models', nargs='+', choices=('a', 'b'), default=['a', 'b'],
                        help="the coupled vehicle: the laws' model (a) the vehicle's diagonal "
                        'terms, (b) identified from a bag of it (default: both)')
    parser.set_defaults(func=run)


def scenario_path(name: str | Path) -> Path:
    """A scenario file, or ``config/scenarios/NAME.yaml`` for a bare name."""
    path = Path(name)
    if path.is_file():
        return path
    shipped = config_file(f'scenarios/{path.name}') if path.suffix else config_file(
        f'scenarios/{path.name}.yaml')
    if len(path.parts) == 1 and Path(shipped).is_file():
        return Path(shipped)
    raise CliError(f'no such scenario file: {name}')


ALIASES = {'bluerov2': 'bluerov2_heavy'}
"""Names of the shipped scenarios a study may go by: ``rov study bluerov2``."""


def run(args: argparse.Namespace) -> int:
    from rov_control.analysis.study import default_jobs, run_study, StudyError, StudyOptions
    from rov_control.batch.vehicle_scenario import is_vehicle_file

    if args.scenario_file and args.scenario:
        raise CliError('give the scenario once: SCENARIO or --scenario')
    name = args.scenario_file or args.scenario or 'section4'
    scenario = scenario_path(ALIASES.get(str(name), name))
    if is_vehicle_file(scenario):
        return run_vehicle(args, scenario)
    options = StudyOptions(scenario=Path(scenario), out=args.out, duration=args.duration,
                           laws=tuple(dict.fromkeys(args.laws)) if args.laws else None,
                           dofs=tuple(dict.fromkeys(args.dofs)) if args.dofs else None,
                           offline=args.offline, overwrite=args.overwrite,
                           jobs=args.jobs or default_jobs(), all_topics=args.all_topics)
    try:
        result = run_study(options)
    except StudyError as error:
        raise CliError(str(error)) from None
    return 0 if all(c.verdict != 'FAIL' for c in result.claims) else 1


def run_vehicle(args: argparse.Namespace, scenario: Path) -> int:
    """The study of the coupled vehicle (:mod:`rov_control.analysis.vehicle_study`): offline
    only for now (the ROS graph of the 6-DOF vehicle is not written yet), every DOF."""
    from rov_control.analysis.claims import FAIL
    from rov_control.analysis.vehicle_study import run_vehicle_study, write_vehicle_study

    if args.dofs:
        raise CliError('the coupled vehicle runs all six DOFs together; --dofs does not apply')
    if not args.offline:
        print('rov study: the coupled vehicle is studied offline (its ROS graph is not '
              'written yet)', file=sys.stderr)
    models = tuple(dict.fromkeys(['a'] + list(args.models)))
    identification = (scenario_path(args.identification) if args.identification is not None
                      else None)
    try:
        study = run_vehicle_study(scenario, duration=args.duration,
                                  laws=tuple(dict.fromkeys(args.laws)) if args.laws else None,
                                  identification=identification, models=models)
        write_vehicle_study(study, args.out, overwrite=args.overwrite)
    except (FileExistsError, ValueError) as error:
        raise CliError(str(error)) from None
    print(f'wrote {args.out}/report.md')
    any_failed = False
    for run in study.models:
        failed = [c.key for c in run.claims if c.verdict == FAIL]
        any_failed = any_failed or bool(failed)
        print(f'model ({run.model}): {len(run.claims) - len(failed)} of {len(run.claims)} '
              'claims without a FAIL' + (f'; failed: {", ".join(failed)}' if failed else ''))
    if study.identified is not None:
        worst = max(study.identified.errors,
                    key=lambda row: max(row[k] for k in ('e_m', 'e_dQ', 'e_dL', 'e_b')))
        print(f'model (b) identified ({study.identified.best.method}); its largest error '
              f'against (a): {worst["dof"]} '
              + ', '.join(f'{k} {worst[k]:.1%}' for k in ('e_m', 'e_dQ', 'e_dL', 'e_b')))
    return 0 if not any_failed else 1
