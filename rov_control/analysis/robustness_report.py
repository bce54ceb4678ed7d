"""Outputs of the robustness study: tables (CSV, JSON, text), plots (PNG) and summary.md.

Errors in the per-law tables are normalised per DOF and pooled over samples and DOFs: RMS dx
by the amplitude A, RMS dv by the peak speed A w, mean |tau| by the peak feed-forward thrust;
the per-DOF tables keep SI units. Diverged loops are counted in ``diverged_share`` and left out
of the medians, percentiles and means.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rov_control.core.laws import Law, LAW_KEYS, LAW_TITLES
from rov_control.core.outputs import staged
from rov_control.analysis.robustness import FAMILIES, severity, RobustnessResult, TABLE_COLUMNS

ADAPTIVE_LAWS = frozenset(law.key for law in Law if law.is_adaptive)
BROKEN_SHARE = 0.05     # a law "breaks" at a level where more than 5% of its loops diverge


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> None:
    with open(path, 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction='ignore')
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v)
                             for k, v in row.items()})


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    head = (f'{"family":<12}{"level":>7} {"guard":<5} {"law":<5}{"div%":>6}'
            f'{"med dx/A":>10}{"p95 dx/A":>10}{"med dv/Aw":>10}{"p95 dv/Aw":>10}'
            f'{"|tau|/F":>9}')
    lines = [head, '-' * len(head)]
    for r in rows:
        lines.append(f'{r["family"]:<12}{r["level"]:>7g} {r["safeguards"]:<5} {r["law"]:<5}'
                     f'{100 * r["diverged_share"]:>6.1f}{r["median_rms_dx"]:>10.3g}'
                     f'{r["p95_rms_dx"]:>10.3g}{r["median_rms_dv"]:>10.3g}'
                     f'{r["p95_rms_dv"]:>10.3g}{r["mean_abs_tau"]:>9.3g}')
    return '\n'.join(lines)


def _select(rows, family, law, guard):
    chosen = [r for r in rows if r['family'] == family and r['law'] == law
              and r['safeguards'] == guard]
    return sorted(chosen, key=lambda r: severity(family, r['level']))


def plot(result: RobustnessResult, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    paths = []
    for family in FAMILIES:
        if not any(r['family'] == family for r in result.rows):
            continue
        fig, axes = plt.subplots(2, len(LAW_KEYS), figsize=(3.0 * len(LAW_KEYS), 6.0),
                                 sharex=True, sharey='row', constrained_layout=True)
        for col, law in enumerate(LAW_KEYS):
            for row_index, name in enumerate(('dx', 'dv')):
                ax = axes[row_index, col]
                for guard, style in (('off', '-'), ('on', '--')):
                    rows = _select(result.rows, family, law, guard)
                    levels = [r['level'] for r in rows]
                    x = np.arange(len(levels))
                    med = [r[f'median_rms_{name}'] for r in rows]
                    p95 = [r[f'p95_rms_{name}'] for r in rows]
                    line, = ax.plot(x, med, style, marker='o', ms=3,
                                    label=f'median, safeguards {guard}')
                    ax.plot(x, p95, style, color=line.get_color(), alpha=0.4, lw=0.8,
                            label=f'95th pct, safeguards {guard}')
                    for xi, r in zip(x, rows):
                        if r['diverged_share'] > 0:
                            ax.annotate(f'{100 * r["diverged_share"]:.2g}% div',
                                        (xi, ax.get_ylim()[1] if not np.isfinite(
                                            r[f'median_rms_{name}']) else
                                         r[f'median_rms_{name}']),
                                        fontsize=6, color=line.get_color(),
                                        textcoords='offset points',
                                        xytext=(0, 6 if guard == 'off' else -10))
                    ax.set_xticks(x, [f'{v:g}' for v in levels], fontsize=7)
                ax.set_yscale('log')
                ax.grid(True, which='both', alpha=0.3)
                if row_index == 0:
                    ax.set_title(LAW_TITLES[law], fontsize=9)
                if col == 0:
                    ax.set_ylabel('RMS dx / A' if name == 'dx' else 'RMS dv / (A w)')
                if row_index == 1:
                    ax.set_xlabel(f'{family} level')
        axes[0, 0].legend(fontsize=6, loc='upper left')
        fig.suptitle(f'{family}: error against level ({result.config.runs} samples x '
                     f'{len(result.dof_names)} DOFs, '
                     f'{result.config.duration:g} s; diverged loops excluded)', fontsize=10)
        path = out / f'{family}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def findings(result: RobustnessResult) -> list[str]:
    """What breaks which law, and where the safeguards help, read off the table."""
    lines = []
    nominal = {r['law']: r for r in result.rows if r['family'] == 'noise' and r['level'] == 0
               and r['safeguards'] == 'off'}
    for family in FAMILIES:
        if not any(r['family'] == family for r in result.rows):
            continue
        lines.append(f'\n### {family}\n')
        for law in LAW_KEYS:
            off = _select(result.rows, family, law, 'off')
            on = _select(result.rows, family, law, 'on')
            broken = [r for r in off if r['diverged_share'] > BROKEN_SHARE]
            worst = off[-1]
            base = nominal.get(law)
            growth = (worst['median_rms_dx'] / base['median_rms_dx']
                      if base and base['median_rms_dx'] > 0 else math.nan)
            text = f'- **{law}**: '
            if broken:
                b = broken[0]
                dofs = [r['dof'] for r in result.dof_rows if r['family'] == family
                        and r['level'] == b['level'] and r['law'] == law
                        and r['safeguards'] == 'off' and r['diverged_share'] > BROKEN_SHARE]
                text += (f'breaks at {family} {b["level"]:g} ({100 * b["diverged_share"]:.0f}% '
                         f'of loops diverge: {", ".join(dofs)}; '
                         f'{100 * worst["diverged_share"]:.0f}% at {worst["level"]:g}); ')
            else:
                text += (f'no divergence (max {100 * max(r["diverged_share"] for r in off):.1f}%)'
                         '; ')
            text += (f'median RMS dx/A {worst["median_rms_dx"]:.3g} at {worst["level"]:g} '
                     f'({growth:.3g}x nominal)')
            if law in ADAPTIVE_LAWS:
                pairs = [(a, b) for a, b in zip(off, on)]
                helped = [(a, b) for a, b in pairs if b['diverged_share'] < a['diverged_share']
                          - 0.01 or (b['median_rms_dx'] < 0.8 * a['median_rms_dx'])]
                hurt = [(a, b) for a, b in pairs if b['median_rms_dx'] > 1.25 * a['median_rms_dx']
                        and b['diverged_share'] <= a['diverged_share']]
                if helped:
                    desc = ', '.join(
                        f'{a["level"]:g} (div {100 * a["diverged_share"]:.0f}%->'
                        f'{100 * b["diverged_share"]:.0f}%, dx {a["median_rms_dx"]:.2g}->'
                        f'{b["median_rms_dx"]:.2g})' for a, b in helped)
                    text += f'; safeguards help at {desc}'
                if hurt:
                    desc = ', '.join(f'{a["level"]:g} (dx {a["median_rms_dx"]:.2g}->'
                                     f'{b["median_rms_dx"]:.2g})' for a, b in hurt)
                    text += f'; safeguards cost accuracy at {desc}'
            lines.append(text)
    return lines


def write_outputs(result: RobustnessResult, out: Path, *, notes: str = '') -> dict[str, Path]:
    """Write the tables, plots and summary.md of ``result`` to the directory ``out``.

    All or nothing (:func:`rov_control.core.outputs.staged`): the files are written into a
    partial directory next to ``out`` (removed on failure or interruption) and moved in at the
    end. A new ``out`` appears by one rename, complete; into an existing one the files move one
    by one, its summary.md (what says a run is complete) removed first and the new one moved
    last, and files of other names in it are left alone.
    """
    out = Path(out)
    with staged(out, last=('summary.md',)) as work:
        written = _write_files(result, work, notes=notes)
    return {key: out / path.name for key, path in written.items()}


def _write_files(result: RobustnessResult, out: Path, *, notes: str = '') -> dict[str, Path]:
    paths = {'table_csv': out / 'table.csv', 'per_dof_csv': out / 'table_per_dof.csv',
             'json': out / 'results.json', 'summary': out / 'summary.md'}
    write_csv(paths['table_csv'], result.rows, TABLE_COLUMNS)
    write_csv(paths['per_dof_csv'], result.dof_rows, TABLE_COLUMNS[:4] + ('dof',)
              + TABLE_COLUMNS[4:])
    cfg = result.config
    meta = {'runs_per_level': cfg.runs, 'total_runs': result.total_runs, 'seed': cfg.seed,
            'duration': cfg.duration, 'plant_substeps': cfg.plant_substeps,
            'levels': {k: list(v) for k, v in cfg.levels.items()},
            'safeguards': dict(cfg.guards), 'dof_names': list(result.dof_names),
            'kernel_seconds': result.kernel_seconds, 'cpu_seconds': result.cpu_seconds,
            'dof_steps': result.dof_steps, 'throughput_dof_steps_per_s': result.throughput,
            'cpu_throughput_dof_steps_per_cpu_s': result.cpu_throughput,
            'accuracy': result.accuracy}
    with open(paths['json'], 'w') as handle:
        json.dump({'meta': meta, 'table': result.rows, 'per_dof': result.dof_rows}, handle,
                  indent=1, default=float)
    for path in plot(result, out):
        paths[path.stem] = path
    text = [f'# Robustness of the {len(LAW_KEYS)} laws: {result.total_runs} runs\n',
            f'{cfg.runs} Monte Carlo samples x {len(LAW_KEYS)} laws '
            f'({", ".join(LAW_KEYS)}) x {len(result.dof_names)} DOFs x '
            f'{sum(len(v) for v in cfg.levels.values())} levels x safeguards off/on; '
            f'{cfg.duration:g} s at {1 / 0.01:g} Hz, {cfg.plant_substeps} RK4 sub-step(s) per '
            f'period, seed {cfg.seed}. Errors are true errors (x_d - x, v_d - v), RMS over the '
            f'run, normalised per DOF (dx by A, dv by A w) and pooled over samples and DOFs; '
            f'a loop whose |x_d - x| exceeds {cfg.divergence_factor:g} A is diverged: counted, '
            f'never in a median. Tables: table.csv (per law), table_per_dof.csv (SI units), '
            f'results.json; plots: noise.png, saturation.png, model_error.png.\n',
            f'Kernel throughput: {result.throughput:.3g} DOF-steps/s wall clock '
            f'({result.dof_steps:.3g} DOF-steps in {result.kernel_seconds:.1f} s), '
            f'{result.cpu_throughput:.3g} DOF-steps per CPU second '
            f'({result.cpu_seconds:.1f} CPU s over all threads).\n']
    if result.accuracy:
        a = result.accuracy
        text.append(f'Accuracy of {a["substeps"]} sub-step(s) against 10 (nominal level, '
                    f'sample of runs): largest relative difference of RMS dx '
                    f'{a["max_rel_diff_rms_dx"]:.2g}, of RMS dv {a["max_rel_diff_rms_dv"]:.2g}.\n')
    if notes:
        text.append(notes.strip() + '\n')
    text.append('## Findings (generated from table.csv)')
    text += findings(result)
    paths['summary'].write_text('\n'.join(text) + '\n')
    return paths
