"""``rov robustness``: the Monte Carlo robustness study of the six laws (rov_control.robustness)."""

from __future__ import annotations

import argparse
from pathlib import Path
import time

from rov_control.paths import config_dir

FAMILIES = ('noise', 'saturation', 'model_error')


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'robustness', help='Monte Carlo study: noise, saturation, model error x the six laws',
        description='Run N samples x the six laws x the four DOFs x a grid of disturbance '
        'levels (sensor noise, thrust saturation, model error), with the adaptive safeguards '
        'off and on, as vectorised batches; write tables (CSV, JSON), plots (PNG) and '
        'summary.md to OUT.')
    p.add_argument('study', nargs='?', type=Path, default=None,
                   help='study file (default config/scenarios/robustness.yaml)')
    p.add_argument('--runs', type=int, default=None, help='Monte Carlo samples per level')
    p.add_argument('--levels', nargs='+', choices=FAMILIES, default=list(FAMILIES),
                   help='disturbance families to run (default: all three)')
    p.add_argument('--out', type=Path, default=Path('robustness'), help='output directory')
    p.add_argument('--seed', type=int, default=None, help='override the study seed')
    p.add_argument('--quick', action='store_true',
                   help='4 samples, 60 s runs: a smoke test of the whole pipeline')
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rov_control.cli.main import CliError
    from rov_control.robustness import load_study, Progress, run_study
    from rov_control.robustness_report import format_table, write_outputs

    path = args.study or config_dir() / 'scenarios' / 'robustness.yaml'
    cfg = load_study(path)
    changes = {}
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
    cfg = cfg.with_(**changes)
    n_batches = sum(2 * len(cfg.levels[f]) for f in args.levels)
    bar = Progress(n_batches)
    started = time.perf_counter()
    result = run_study(cfg, families=args.levels, progress=bar.step)
    elapsed = time.perf_counter() - started
    print(format_table(result.rows))
    paths = write_outputs(result, args.out)
    print(f'{result.total_runs} runs x {len(result.dof_names)} DOFs x {cfg.duration:g} s in '
          f'{elapsed:.1f} s (kernel {result.kernel_seconds:.1f} s, '
          f'{result.throughput:.3g} DOF-steps/s)')
    for path in paths.values():
        print(f'wrote {path}')
    return 0
