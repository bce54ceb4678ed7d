"""``rov robustness``: the Monte Carlo robustness study of the seven laws (robustness.py), or,
with ``--vehicle-scenario``, the laws on the coupled vehicle, one family off nominal at a time
(vehicle_robustness.py)."""

from __future__ import annotations

import argparse
from pathlib import Path
import time
from typing import Any, TYPE_CHECKING

from rov_control.core.paths import config_dir

if TYPE_CHECKING:
    from rov_control.batch.runners import Runner

FAMILIES = ('noise', 'saturation', 'model_error')


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'robustness', help='Monte Carlo study: noise, saturation, model error x the seven laws',
        description='Run N samples x the seven laws x the four DOFs x a grid of disturbance '
        'levels (sensor noise, thrust saturation, model error), with the adaptive safeguards '
        'off and on, as vectorised batches; write tables (CSV, JSON), plots (PNG) and '
        'summary.md to OUT.')
    p.add_argument('study', nargs='?', type=Path, default=None,
                   help='study file (default config/scenarios/robustness.yaml)')
    p.add_argument('--runs', type=int, default=None, help='Monte Carlo samples per level')
    p.add_argument('--levels', nargs='+', default=None, metavar='FAMILY[=L,...]',
                   help='disturbance families to run, optionally with their levels, e.g. '
                   '"noise=0,0.01,0.1 saturation" (default: all three with the study file\'s '
                   'levels); with --vehicle-scenario: model_error, failed_thruster (levels '
                   'thruster names, several joined by +), current [m/s]')
    p.add_argument('--vehicle-scenario', metavar='SCENARIO', default=None,
                   help='the coupled vehicle: a scenario with a vehicle file, or the name of '
                   'one in config/scenarios (bluerov2); deterministic, no --runs or --seed')
    p.add_argument('--duration', type=float, default=None,
                   help='with --vehicle-scenario: simulated seconds per run (default: the '
                   "scenario's)")
    p.add_argument('--out', type=Path, default=Path('robustness'), help='output directory')
    p.add_argument('--seed', type=int, default=None, help='override the study seed')
    p.add_argument('--quick', action='store_true',
                   help='4 samples, 60 s runs: a smoke test of the whole pipeline')
    p.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                   help='run the kernel batches on the Dask cluster of this scheduler (same '
                   'numbers as here, bit for bit; the workers need this package at the same '
                   'commit: see the README); default: run them on this machine')
    p.set_defaults(func=run)


def parse_levels(items: list[str], defaults) -> tuple[list[str], dict[str, tuple[float, ...]]]:
    """``['noise=0,0.01', 'saturation']`` -> (families, levels per family)."""
    from rov_control.cli.errors import CliError

    families, levels = [], dict(defaults)
    for item in items:
        name, _, values = item.partition('=')
        if name not in FAMILIES:
            raise CliError(f'--levels: unknown family {name!r} (expected one of {FAMILIES})')
        if values:
            try:
                parsed = tuple(float(v) for v in values.split(','))
            except ValueError:
                raise CliError(f'--levels {item}: levels must be numbers') from None
            if any(v < 0 or (name != 'noise' and v == 0) or v != v for v in parsed):
                raise CliError(f'--levels {item}: levels must be >= 0 (> 0 for {name})')
            levels[name] = parsed
        families.append(name)
    return families, levels


def parse_vehicle_levels(items: list[str]) -> tuple[list[str], dict[str, tuple[Any, ...]]]:
    """``['model_error=0.5,2', 'failed_thruster=thruster1+thruster2', 'current']`` ->
    (families, the levels given)."""
    from rov_control.analysis.vehicle_robustness import FAMILIES as VEHICLE_FAMILIES
    from rov_control.cli.errors import CliError

    families: list[str] = []
    levels: dict[str, tuple[Any, ...]] = {}
    for item in items:
        name, _, values = item.partition('=')
        if name not in VEHICLE_FAMILIES:
            raise CliError(f'--levels: unknown family {name!r} for the coupled vehicle '
                           f'(expected one of {VEHICLE_FAMILIES})')
        if values and name == 'failed_thruster':
            levels[name] = tuple(values.split(','))
        elif values:
            try:
                parsed = tuple(float(v) for v in values.split(','))
            except ValueError:
                raise CliError(f'--levels {item}: levels must be numbers') from None
            if any(not v >= 0 or (name == 'model_error' and v == 0) for v in parsed):
                raise CliError(f'--levels {item}: levels must be >= 0 (> 0 for {name})')
            levels[name] = parsed
        families.append(name)
    return families, levels


def run_vehicle(args: argparse.Namespace) -> int:
    """``rov robustness --vehicle-scenario``: vehicle_robustness.py."""
    from rov_control.analysis.vehicle_robustness import (FAMILIES as VEHICLE_FAMILIES,
                                                         run_vehicle_robustness,
                                                         write_vehicle_robustness)
    from rov_control.batch.vehicle_scenario import is_vehicle_file
    from rov_control.cli.errors import CliError
    from rov_control.cli.study import ALIASES, scenario_path

    for flag, value in (('--runs', args.runs), ('--seed', args.seed),
                        ('--scheduler', args.scheduler), ('STUDY', args.study)):
        if value is not None:
            raise CliError(f'{flag} does not apply to --vehicle-scenario (its runs are '
                           'deterministic, one batch per level on this machine)')
    scenario = scenario_path(ALIASES.get(args.vehicle_scenario, args.vehicle_scenario))
    if not is_vehicle_file(scenario):
        raise CliError(f'{scenario}: not a scenario of the coupled vehicle (no vehicle: file)')
    families, levels = parse_vehicle_levels(args.levels or list(VEHICLE_FAMILIES))
    duration = 30.0 if args.quick and args.duration is None else args.duration
    if duration is not None and not duration > 0:
        raise CliError(f'--duration must be > 0, got {duration}')
    try:
        study = run_vehicle_robustness(scenario, families=families, levels=levels,
                                       duration=duration)
    except ValueError as error:
        raise CliError(str(error)) from None
    worst = max((r for r in study.rows if r['family'] != 'nominal'),
                key=lambda r: r['rms_dx_vs_nominal'], default=None)
    for path in write_vehicle_robustness(study, args.out).values():
        print(f'wrote {path}')
    diverged = sum(r['diverged'] for r in study.rows)
    print(f'{len(study.rows)} runs x {study.duration:g} s, {diverged} diverged'
          + (f'; the largest rms dx against nominal: {worst["rms_dx_vs_nominal"]:.3g}x '
             f'({worst["law"]}, {worst["family"]} {worst["level"]})' if worst else ''))
    return 0


def run(args: argparse.Namespace) -> int:
    from rov_control.batch.runners import open_runner

    if args.vehicle_scenario is not None:
        return run_vehicle(args)
    if args.duration is not None:
        from rov_control.cli.errors import CliError
        raise CliError('--duration applies to --vehicle-scenario (the study file sets the '
                       'duration of the four-DOF runs)')

    # Connect first: an unreachable scheduler fails in seconds, before any work. OUT is
    # written only once every result is in (write_outputs: complete, or not at all).
    runner = open_runner(args.scheduler)
    try:
        return _run(args, runner)
    finally:
        runner.close()


def _run(args: argparse.Namespace, runner: Runner) -> int:
    from rov_control.cli.errors import CliError
    from rov_control.analysis.robustness import load_robustness, Progress, run_robustness
    from rov_control.analysis.robustness_report import format_table, write_outputs

    path = args.study or config_dir() / 'scenarios' / 'robustness.yaml'
    cfg = load_robustness(path)
    changes: dict[str, Any] = {}
    if args.quick:
        changes.update(runs=4, duration=60.0)
    if args.runs is not None:
        if args.runs < 1:
            raise CliError('--runs must be >= 1')
        changes['runs'] = args.runs
    if args.seed is not None:
        if args.seed < 0:
            raise CliError('--seed must be >= 0')
        changes['seed'] = args.seed
    families, levels = parse_levels(args.levels or list(FAMILIES), cfg.levels)
    changes['levels'] = levels
    cfg = cfg.with_(**changes)
    n_batches = sum(2 * len(cfg.levels[f]) for f in families)
    bar = Progress(n_batches)
    started = time.perf_counter()
    result = run_robustness(cfg, families=families, progress=bar.step, runner=runner)
    elapsed = time.perf_counter() - started
    print(format_table(result.rows))
    paths = write_outputs(result, args.out)
    print(f'{result.total_runs} runs x {len(result.dof_names)} DOFs x {cfg.duration:g} s in '
          f'{elapsed:.1f} s (kernel {result.kernel_seconds:.1f} s wall, '
          f'{result.cpu_seconds:.1f} s CPU: {result.throughput:.3g} DOF-steps/s, '
          f'{result.cpu_throughput:.3g} per CPU second)')
    for path in paths.values():
        print(f'wrote {path}')
    return 0
