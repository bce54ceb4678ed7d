"""``rov identify``: the paper's Section 2, plant identification from a bag.

    rov identify BAG_DIR [--method adaptive|lsq|both] [--json] [--write-params DIR [--law LAW]]
    rov identify --experiment config/scenarios/identification.yaml --out BAG_DIR [--no-noise]

The first form fits m, d_Q, d_L, b per DOF from ``cmd_wrench`` and the ``odom`` twist with the
stable adaptive identifier and/or batch least squares, and prints both forms as in Table 3 with
the model error e_i = mean |v_model - v_p|. The second records the open-loop identification
experiment on the simulated vehicle (topics ``/odom`` and ``/cmd_wrench``, or ``/NS/...`` with
``--namespace NS``).

With ``--write-params DIR`` the first form also writes ``DIR/controller.yaml`` (the controller
node's model and Psi^(0) identified, gains by section4.yaml's design rule) and ``DIR/plant.yaml``
(the identified vehicle) from the method with the smaller mean e_i
(:mod:`rov_control.analysis.identification.deploy`).

A bag of the coupled 6-DOF vehicle (``rov simulate config/scenarios/
bluerov2_identification.yaml``) is fitted on surge, sway, heave and yaw from the produced wrench
T f of ``thrusters/thrust`` (``--wrench commanded``: ``cmd_wrench``), and the identified
parameters are compared with the vehicle file's diagonal terms (the bag's own, or
``--vehicle-file``); ``--tolerance REL`` makes it a check: exit status 1 when a parameter of the
method with the smaller mean e_i is off by more
(:mod:`rov_control.analysis.identification.vehicle`).

Topic names are resolved as ROS resolves them (:mod:`rov_control.bag.names`): relative names
in ``--namespace``, or, without it, in the only namespace of the bag that has both topics;
absolute names as given.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
from typing import Any, Sequence, TYPE_CHECKING

from rov_control.core.laws import LAW_KEYS

if TYPE_CHECKING:
    import numpy as np

    from rov_control.analysis.identification import IdentificationResult

UNIT_PHYSICAL = {'linear': ('kg', 'kg/m', 'kg/s', 'N'),
                 'yaw': ('kg m^2', 'kg m^2', 'kg m^2/s', 'N m')}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'identify', help='identify the plant (Section 2) from a bag, or record the experiment',
        description='Fit m, d_Q, d_L, b per DOF from commanded wrench and measured velocity '
        '(stable adaptive identifier and batch least squares), print Table 3 style results '
        'and e_i = mean |v_model - v_p|; or, with --experiment, simulate and record the '
        'open-loop sinusoidal-thrust experiment.')
    p.add_argument('bag', type=Path, nargs='?', metavar='BAG_DIR', help='bag to identify from')
    p.add_argument('--method', choices=('adaptive', 'lsq', 'both'), default='both')
    p.add_argument('--json', action='store_true', help='print JSON instead of the tables')
    p.add_argument('--namespace', metavar='NS',
                   help='namespace of the topics (rov1, or / for the root); reading: default '
                   'the only namespace of the bag with both topics; --experiment: default /')
    p.add_argument('--topic-odom', default='odom', metavar='NAME',
                   help='odometry topic, relative or absolute (default odom)')
    p.add_argument('--topic-cmd-wrench', default='cmd_wrench', metavar='NAME',
                   help='commanded wrench topic, relative or absolute (default cmd_wrench)')
    p.add_argument('--experiment', type=Path, metavar='YAML',
                   help='identification scenario to simulate and record (needs --out)')
    p.add_argument('--out', type=Path, metavar='BAG_DIR', help='bag to write (--experiment)')
    p.add_argument('--no-noise', action='store_true', help='record without velocity noise')
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out bag')
    p.add_argument('--write-params', type=Path, metavar='DIR',
                   help='write DIR/controller.yaml (identified model and Psi^(0), design-rule '
                   'gains) and DIR/plant.yaml (the identified vehicle), ROS parameter files')
    p.add_argument('--law', default='el', choices=LAW_KEYS,
                   help='the law written to --write-params controller.yaml (default el)')
    p.add_argument('--vehicle-file', type=Path, metavar='YAML',
                   help='coupled vehicle: the vehicle file whose diagonal terms are the truth '
                   "and whose thrusters give T (default: the bag's scenario's)")
    p.add_argument('--wrench', choices=('produced', 'commanded'), default='produced',
                   help='coupled vehicle: fit to T f of thrusters/thrust (default) or to '
                   'cmd_wrench')
    p.add_argument('--tolerance', type=float, metavar='REL',
                   help='coupled vehicle: fail (exit 1) when an error of the better method '
                   'exceeds REL (e.g. 0.15)')
    p.set_defaults(func=run)


def _fmt(value: float) -> str:
    return f' {value:>10.4g}' if math.isfinite(value) else f'{"nan":>11}'


def format_results(results: Sequence[IdentificationResult], truth: np.ndarray | None) -> str:
    """Table 3 layout per method: lumped (alpha, beta, mu, nu, e_i), physical, and the error
    against the plant stored in the bag (relative; d_L absolute, since Table 3 has d_L = 0)."""
    lines = []
    for r in results:
        lines.append(f'method: {r.method}')
        lines.append(f'{"DOF":<8}{"alpha":>11}{"beta":>11}{"mu":>11}{"nu":>11}'
                     f'{"error e_i":>16}')
        for j, name in enumerate(r.dof_names):
            err = (f'{math.degrees(r.error[j]):10.4g} deg/s' if name == 'yaw'
                   else f'{r.error[j]:10.4g} m/s  ')
            lines.append(f'{name:<8}' + ''.join(_fmt(x) for x in r.phi[j]) + f'  {err}')
        lines.append(f'{"DOF":<8}{"mass":>11}{"d_Q":>11}{"d_L":>11}{"buoyancy":>11}  units')
        for j, name in enumerate(r.dof_names):
            units = UNIT_PHYSICAL['yaw' if name == 'yaw' else 'linear']
            lines.append(f'{name:<8}' + ''.join(_fmt(x) for x in r.psi[j]) +
                         f'  [{", ".join(units)}]')
        if truth is not None:
            lines.append(f'{"vs plant":<8}{"m rel":>11}{"d_Q rel":>11}{"d_L abs":>11}'
                         f'{"b rel":>11}')
            for j, name in enumerate(r.dof_names):
                rel = [(r.psi[j, i] - truth[j, i]) / abs(truth[j, i]) if truth[j, i] else
                       math.nan for i in range(4)]
                lines.append(f'{name:<8}{rel[0]:>11.3%}{rel[1]:>11.3%}'
                             f'{r.psi[j, 2] - truth[j, 2]:>11.4g}{rel[3]:>11.3%}')
        lines.append('')
    return '\n'.join(lines).rstrip()


def run(args: argparse.Namespace) -> int:
    from rov_control.cli.errors import CliError
    from rov_control.analysis import identification as ident

    if args.experiment is not None:
        if args.out is None:
            raise CliError('--experiment needs --out BAG_DIR')
        experiment = ident.load_experiment(args.experiment)
        if args.no_noise:
            experiment = experiment.without_noise()
        recorded = ident.run_experiment(experiment)
        path = ident.write_experiment_bag(recorded, args.out, overwrite=args.overwrite,
                                          namespace=args.namespace or '/')
        print(f'wrote {path}: {recorded.t.size} samples x {len(experiment.dof_names)} DOFs, '
              f'{experiment.duration:g} s at {1.0 / experiment.sample_period:g} Hz')
        return 0
    if args.bag is None:
        raise CliError('give a BAG_DIR to identify from, or --experiment YAML --out BAG_DIR')
    from rov_control.analysis.identification import vehicle as vid
    if args.vehicle_file is not None or vid.is_vehicle_bag(args.bag):
        return run_vehicle(args)
    data = ident.read_identification_bag(args.bag, odom=args.topic_odom,
                                         cmd_wrench=args.topic_cmd_wrench,
                                         namespace=args.namespace)
    results = fits(args, data, 'thrust')
    if args.json:
        doc = {'bag': str(args.bag), 'samples': int(data.t.size), 'period_s': data.period,
               'results': [r.as_dict() for r in results]}
        if data.truth is not None:
            doc['plant'] = {n: dict(zip(('mass', 'quadratic_drag', 'linear_drag', 'buoyancy'),
                                        map(float, data.truth[j])))
                            for j, n in enumerate(data.dof_names)}
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write('\n')
    else:
        print(f'{args.bag}: {data.t.size} samples at {1.0 / data.period:g} Hz, '
              f'{data.t[-1]:g} s, DOFs {", ".join(data.dof_names)}')
        print(format_results(results, data.truth))
    if args.write_params is not None:
        from rov_control.analysis.identification.deploy import (best_result,
                                                                write_identified_params)
        best = best_result(results)
        paths = write_identified_params(best, args.write_params, source=str(args.bag),
                                        law=args.law,
                                        others=[r for r in results if r is not best])
        for path in paths.values():
            print(f'wrote {path} ({best.method})', file=sys.stderr if args.json else sys.stdout)
    return 0


def fits(args: argparse.Namespace, data: Any, wrench: str) -> list[IdentificationResult]:
    """The identification of ``data`` by each method of ``--method``; a regressor the recorded
    ``wrench`` (thrust, wrench) and velocity do not excite is a one-line error."""
    from numpy.linalg import LinAlgError

    from rov_control.analysis import identification as ident
    from rov_control.cli.errors import CliError

    methods = ('adaptive', 'lsq') if args.method == 'both' else (args.method,)
    results = []
    for method in methods:
        fit = ident.adaptive_identify if method == 'adaptive' else ident.least_squares_identify
        try:
            results.append(fit(data.tau, data.v, data.period, dof_names=data.dof_names))
        except LinAlgError as error:        # e.g. constant thrust: singular regressor
            raise CliError(f'{args.bag}: cannot identify ({method}): the recorded {wrench} and '
                           f'velocity do not excite the model ({error})') from None
    return results


def run_vehicle(args: argparse.Namespace) -> int:
    """``rov identify BAG`` on a bag of the coupled vehicle: the fits on the driven DOFs, the
    errors against the vehicle's diagonal terms, and the check of ``--tolerance``."""
    from rov_control.analysis.identification import vehicle as vid
    from rov_control.analysis.identification.deploy import best_result
    from rov_control.cli.errors import CliError
    from rov_sim.config_values import ConfigError

    if args.write_params is not None:
        raise CliError("--write-params writes the four-DOF nodes' files; for the coupled "
                       'vehicle, rov study bluerov2 runs the laws on the identified model')
    if args.tolerance is not None and not args.tolerance > 0:
        raise CliError(f'--tolerance must be > 0, got {args.tolerance}')
    try:
        vdata = vid.read_vehicle_bag(args.bag, wrench=args.wrench,
                                     vehicle_file=args.vehicle_file, namespace=args.namespace)
    except ConfigError as error:
        raise CliError(f'{args.vehicle_file}: {error}') from None
    data = vdata.data
    assert data.truth is not None
    results = fits(args, data, 'wrench')
    best = best_result(results)
    rows = vid.error_rows(best.psi, data, args.tolerance)
    passed = all(row.get('pass', True) for row in rows)
    if args.json:
        doc = {'bag': str(args.bag), 'samples': int(data.t.size), 'period_s': data.period,
               'vehicle': vdata.vehicle.source, 'wrench': vdata.wrench,
               'results': [r.as_dict() for r in results],
               'truth': {n: dict(zip(('mass', 'quadratic_drag', 'linear_drag', 'buoyancy'),
                                     map(float, data.truth[j])))
                         for j, n in enumerate(data.dof_names)},
               'errors': {r.method: vid.error_rows(r.psi, data, args.tolerance)
                          for r in results},
               'best': best.method}
        if args.tolerance is not None:
            doc['check'] = {'tolerance': args.tolerance, 'pass': passed}
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write('\n')
    else:
        print(f'{args.bag}: {data.t.size} samples at {1.0 / data.period:g} Hz, '
              f'{data.t[-1]:g} s, the coupled vehicle {vdata.vehicle.source}, DOFs '
              f'{", ".join(data.dof_names)}, wrench {vdata.wrench}')
        print(format_results(results, None))
        print(f'{"truth":<8}' + ''.join(f'{h:>11}' for h in ('mass', 'd_Q', 'd_L', 'buoyancy')))
        for j, name in enumerate(data.dof_names):
            print(f'{name:<8}' + ''.join(_fmt(x) for x in data.truth[j]))
        for r in results:
            print()
            print(vid.format_errors(r.method, r.psi, data,
                                    args.tolerance if r is best else None))
        if args.tolerance is not None:
            print(f'\ncheck ({best.method}, the smaller mean e_i): '
                  + ('PASS' if passed else 'FAIL'))
    return 0 if passed else 1
