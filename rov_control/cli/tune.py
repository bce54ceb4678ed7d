"""``rov tune``: search a law's gains by CMA-ES over Monte Carlo conditions (analysis/tune.py).

    rov tune SCENARIO --law LAW --out DIR [--dofs DOF ...] [--plant PLANT_YAML]
             [--config TUNE_YAML] [--seed N] [--quick] [--scheduler tcp://HOST:PORT]
             [--chunk-runs N]
    rov tune --vehicle-scenario VEHICLE_SCENARIO --law LAW --out DIR [--config TUNE_YAML]
             [--seed N] [--quick]

SCENARIO is a scenario file or the name of one in config/scenarios (``section4``). The coupled
vehicle (analysis/vehicle_tune.py): ``--vehicle-scenario bluerov2`` as ``rov robustness`` has
it, or a vehicle scenario as SCENARIO (``rov tune bluerov2``) as ``rov study`` has it; its tune
file is config/tune_vehicle.yaml.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import shlex
import sys
import time
from typing import Any

from rov_control.core.laws import LAW_KEYS
from rov_control.core.paths import config_dir

QUICK = {'duration': 20.0, 'runs': 2, 'held_out': 4, 'population': 6, 'generations': 4}
"""--quick: a smoke test of the whole pipeline in a few seconds."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'tune', help='search the gains of a law (CMA-ES) over Monte Carlo conditions',
        description='Search the gains of LAW (k_p, k_d; k_i for PID; Gamma, eps for the '
        "adaptive laws) around section4.yaml's design rule to minimise the cost of the tune "
        'file (tracking error + effort, no divergence, bounded saturation) over the '
        "robustness study's conditions, by CMA-ES, one kernel batch per generation. Writes "
        'OUT/controller.yaml (for --params-file), report.md (tuned vs design rule on held-out '
        'samples), convergence.png, tradeoff.png and candidates.csv.')
    p.add_argument('scenario', nargs='?', default=None,
                   help='scenario file, or a name in config/scenarios (section4; a vehicle '
                   'scenario, bluerov2, is --vehicle-scenario)')
    p.add_argument('--vehicle-scenario', metavar='SCENARIO', default=None,
                   help='tune on the coupled vehicle: a scenario with a vehicle file, or the '
                   'name of one in config/scenarios (bluerov2); the driven DOFs (surge, sway, '
                   'heave, yaw), roll and pitch as the scenario holds them; tune file '
                   'config/tune_vehicle.yaml; also writes OUT/scenario.yaml'),
    p.add_argument('--law', required=True, choices=LAW_KEYS, help='the law to tune')
    p.add_argument('--dofs', nargs='+', metavar='DOF', help='tune these DOFs only')
    p.add_argument('--out', type=Path, required=True, help='output directory')
    p.add_argument('--plant', type=Path, metavar='PLANT_YAML',
                   help="simulate this plant file instead of the scenario's (e.g. the "
                   'plant.yaml of rov identify --write-params)')
    p.add_argument('--config', type=Path, default=None,
                   help='tune file (default config/tune.yaml)')
    p.add_argument('--seed', type=int, default=None, help='override search.seed (>= 1)')
    p.add_argument('--generations', type=int, default=None, help='override search.generations')
    p.add_argument('--population', type=int, default=None, help='override search.population')
    p.add_argument('--quick', action='store_true',
                   help=f'{QUICK["population"]} candidates x {QUICK["generations"]} '
                   f'generations, {QUICK["runs"]} samples per case, {QUICK["duration"]:g} s '
                   'runs: a smoke test')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT', default=None,
                   help='run the batches on this Dask scheduler (default: here)')
    p.add_argument('--chunk-runs', type=int, default=None, metavar='N',
                   help='split each generation into pieces of N runs (for --scheduler)')
    p.add_argument('--overwrite', action='store_true', help='write into a non-empty --out')
    p.set_defaults(func=run)


def command_line(args: argparse.Namespace) -> str:
    """The command as typed (``rov tune ...``), else as the arguments state it."""
    if len(sys.argv) > 1 and sys.argv[1] == 'tune':
        return 'rov tune ' + ' '.join(shlex.quote(a) for a in sys.argv[2:])
    where = (f'--vehicle-scenario {args.vehicle_scenario}' if args.vehicle_scenario
             else args.scenario)
    return f'rov tune {where} --law {args.law} --out {args.out}'


def overrides(args: argparse.Namespace) -> dict[str, object]:
    """The tune config's changes of --quick, --seed, --generations, --population."""
    from rov_control.cli.errors import CliError

    changes: dict[str, object] = {}
    if args.quick:
        changes.update(QUICK)
    for name, minimum in (('seed', 1), ('generations', 1), ('population', 2)):
        value = getattr(args, name)
        if value is not None:
            if value < minimum:
                raise CliError(f'--{name} must be >= {minimum}')
            changes[name] = value
    return changes


def vehicle_scenario(args: argparse.Namespace) -> Path | None:
    """The vehicle scenario file of the run (None: the four-DOF tune)."""
    from rov_control.batch.vehicle_scenario import is_vehicle_file
    from rov_control.cli.errors import CliError
    from rov_control.cli.study import ALIASES, scenario_path

    if args.vehicle_scenario is None:
        if args.scenario is None:
            raise CliError('give a SCENARIO (section4) or --vehicle-scenario (bluerov2)')
        try:
            path = scenario_path(ALIASES.get(args.scenario, args.scenario))
        except CliError:             # the four-DOF tune names what is missing
            return None
        return path if is_vehicle_file(path) else None
    if args.scenario is not None:
        raise CliError(f'give SCENARIO ({args.scenario}) or --vehicle-scenario, not both')
    try:
        path = scenario_path(ALIASES.get(args.vehicle_scenario, args.vehicle_scenario))
    except CliError:
        raise CliError(f'--vehicle-scenario {args.vehicle_scenario}: no such scenario file '
                       f'(nor config/scenarios/{args.vehicle_scenario}.yaml)') from None
    if not is_vehicle_file(path):
        raise CliError(f'--vehicle-scenario {path}: not a scenario of the coupled vehicle (no '
                       'vehicle: file); a four-DOF scenario is SCENARIO')
    return path


def run(args: argparse.Namespace) -> int:
    from rov_control.cli.errors import CliError
    from rov_control.analysis.robustness import Progress
    from rov_control.analysis.tune import (budget, build_problem, load_tune, resolve_scenario,
                                           tune)
    from rov_control.analysis.tune_report import write_outputs
    from rov_control.batch.runners import open_runner

    vehicle = vehicle_scenario(args)
    if vehicle is not None:
        return run_vehicle(args, vehicle)
    cfg = load_tune(args.config or config_dir() / 'tune.yaml')
    changes = overrides(args)
    if args.chunk_runs is not None and args.chunk_runs < 1:
        raise CliError('--chunk-runs must be >= 1')
    cfg = cfg.with_(**changes)
    scenario = resolve_scenario(args.scenario)
    if not scenario.is_file():
        raise CliError(f'{args.scenario}: no such scenario file (nor config/scenarios/'
                       f'{args.scenario}.yaml)')
    if args.out.exists() and any(args.out.iterdir()) and not args.overwrite:
        raise CliError(f'{args.out} exists and is not empty (--overwrite writes into it)')
    if args.plant is not None and not args.plant.is_file():
        raise CliError(f'--plant {args.plant}: no such file')
    problem = build_problem(cfg, scenario, args.law, args.dofs, args.plant)
    steps = problem.scenario.n_steps
    n_dofs = len(problem.dof_names)
    print(f'rov tune {args.law} on {scenario.name}: {len(problem.dimensions)} gains, '
          f'{cfg.population} x {cfg.generations} candidates x {len(cfg.cases)} cases x '
          f'{cfg.runs} samples x {n_dofs} DOFs x {cfg.duration:g} s '
          f'({budget(cfg, n_dofs, steps) / 1e6:.0f} M DOF-steps)', file=sys.stderr)
    bar = Progress(cfg.generations + 2)
    command = command_line(args)
    started = time.perf_counter()
    try:
        runner = open_runner(args.scheduler)
    except ModuleNotFoundError as error:        # no rov_control.batch.dask_runner, or no dask
        raise CliError(f'--scheduler {args.scheduler}: the Dask runner is not available here '
                       f'({error}); run without --scheduler') from None
    try:
        result = tune(problem, runner, chunk_runs=args.chunk_runs, progress=bar.step)
    finally:
        runner.close()
        if bar.done < bar.total:          # pycma stopped early, or an error: end the line
            print(file=bar.stream)
    paths = write_outputs(result, args.out, command)
    print_held_out(cfg, result, problem.baseline, problem.baseline, started)
    for path in paths.values():
        print(f'wrote {path}')
    return 0


def print_held_out(cfg: Any, result: Any, baseline: str, label: str, started: float) -> None:
    """The tuned gains' cost J on the held-out samples beside the ``baseline``'s (printed as
    ``label``), and the search's size and time since ``started`` (perf_counter)."""
    def cost(entry: Any) -> str:
        return f'{entry.cost:.4g}' + ('' if entry.feasible else
                                      f' (infeasible: {entry.reason})')
    held = result.held_out
    print(f'held out ({cfg.held_out} samples x {len(cfg.cases)} cases): tuned J = '
          f'{cost(held["tuned"])}, {label} J = {cost(held[baseline])}; '
          f'{len(result.candidates)} candidates in {time.perf_counter() - started:.1f} s')


def run_vehicle(args: argparse.Namespace, scenario: Path) -> int:
    """``rov tune --vehicle-scenario``: analysis/vehicle_tune.py, one simulate_vehicle batch
    per generation on this machine."""
    from rov_control.analysis.robustness import Progress
    from rov_control.analysis.tune import tune
    from rov_control.analysis.tune_report import write_outputs
    from rov_control.analysis.vehicle_tune import (build_vehicle_problem, load_vehicle_tune,
                                                   vehicle_budget)
    from rov_control.analysis.vehicle_tune_report import (write_vehicle_controller,
                                                          write_vehicle_scenario)
    from rov_control.batch.runners import LocalRunner
    from rov_control.cli.errors import CliError

    for flag, value in (('--dofs', args.dofs), ('--plant', args.plant),
                        ('--scheduler', args.scheduler), ('--chunk-runs', args.chunk_runs)):
        if value is not None:
            raise CliError(f'{flag} does not apply to the coupled vehicle (the law drives '
                           'surge, sway, heave and yaw of its vehicle file; its batches run '
                           'here)')
    cfg = load_vehicle_tune(args.config or config_dir() / 'tune_vehicle.yaml')
    cfg = cfg.with_(**overrides(args))
    if args.out.exists() and any(args.out.iterdir()) and not args.overwrite:
        raise CliError(f'{args.out} exists and is not empty (--overwrite writes into it)')
    problem = build_vehicle_problem(cfg, scenario, args.law)
    steps = problem.scenario.n_steps
    print(f'rov tune {args.law} on the coupled vehicle of {scenario.name}: '
          f'{len(problem.dimensions)} gains, {cfg.population} x {cfg.generations} candidates x '
          f'{len(cfg.cases)} cases x {cfg.runs} samples x {cfg.duration:g} s '
          f'({vehicle_budget(cfg, steps) / 1e6:.0f} M DOF-steps)', file=sys.stderr)
    bar = Progress(cfg.generations + 2)
    started = time.perf_counter()
    try:
        result = tune(problem, LocalRunner(), progress=bar.step)
    finally:
        if bar.done < bar.total:
            print(file=bar.stream)
    paths = write_outputs(result, args.out, command_line(args), {
        'controller': ('controller.yaml', write_vehicle_controller),
        'scenario': ('scenario.yaml', write_vehicle_scenario)})
    print_held_out(cfg, result, problem.baseline, "scenario's gains", started)
    for path in paths.values():
        print(f'wrote {path}')
    print(f'use: rov run --vehicle-file {problem.scenario.vehicle_file.resolve()} '
          f'--vehicle-scenario {paths["scenario"]}')
    return 0
